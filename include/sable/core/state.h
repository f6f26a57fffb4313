#ifndef sable_core_state_h
#define sable_core_state_h

#include <deal.II/base/tensor.h>

#include <vector>

namespace Sable
{
  /**
   * The fields of the granular phase, cell-wise (DG0), indexed by the local
   * cell index of FiniteVolumeGeometry (owned cells and one ghost layer; the
   * ghost entries are valid after each exchange).
   */
  template <int dim>
  struct State
  {
    /** Solid volume fraction phi_s. */
    std::vector<double> phi;
    /** Grain velocity v_s, in m/s. */
    std::vector<dealii::Tensor<1, dim>> velocity;
    /** Solid pressure p_s of the last step, in Pa. */
    std::vector<double> pressure;
    /**
     * d(phi_s)/dt of the last step, in 1/s (owned cells): the source of the
     * fluid's continuity equation div(phi v) = d(phi_s)/dt.
     */
    std::vector<double> solid_rate;

    double       time = 0;
    double       dt   = 0;
    unsigned int step = 0;

    /** Resize every field to @p n cells (new entries are zero). */
    void
    resize(const unsigned int n)
    {
      phi.resize(n);
      velocity.resize(n);
      pressure.resize(n);
      solid_rate.resize(n);
    }
  };
} // namespace Sable

#endif
