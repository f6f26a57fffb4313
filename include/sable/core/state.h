#ifndef sable_core_state_h
#define sable_core_state_h

#include <deal.II/base/tensor.h>

#include <vector>

namespace Sable
{
  /**
   * The cell-wise (DG0) fields of the run: those of the granular phase and
   * the turbulence model's, indexed by the local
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
    /**
     * Friction's change of the corrected grain velocity in the last step,
     * divided by that step's dt (m/s^2). With Transport/Friction coupling =
     * impulse in predictor the next step's predictor carries dt times it,
     * the friction impulse J (zero otherwise). Kept as a rate so that J
     * follows a change of dt (a retry, the CFL bound, the last step).
     */
    std::vector<dealii::Tensor<1, dim>> friction_acceleration;
    /** Solid pressure p_s of the last step, in Pa. */
    std::vector<double> pressure;
    /**
     * d(phi_s)/dt of the last step, in 1/s (owned cells): the source of the
     * fluid's continuity equation div(phi v) = d(phi_s)/dt.
     */
    std::vector<double> solid_rate;
    /** Turbulent kinetic energy k of the fluid, in m^2/s^2 (zero when the
     * fluid is laminar). */
    std::vector<double> turbulent_energy;
    /** Its dissipation rate epsilon, in m^2/s^3. */
    std::vector<double> dissipation;

    double       time = 0;
    double       dt   = 0;
    unsigned int step = 0;

    /** Resize every field to @p n cells (new entries are zero). */
    void
    resize(const unsigned int n)
    {
      phi.resize(n);
      velocity.resize(n);
      friction_acceleration.resize(n);
      pressure.resize(n);
      solid_rate.resize(n);
      turbulent_energy.resize(n);
      dissipation.resize(n);
    }
  };
} // namespace Sable

#endif
