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

    /**
     * How many cell fields write_cell_fields() writes: phi, v (dim), p,
     * d(phi)/dt, k, epsilon and the friction acceleration (dim).
     */
    static constexpr unsigned int n_cell_fields = 2 * dim + 5;

    /**
     * Local cell @p i's fields into entry @p a of fields[0],
     * ..., fields[n_cell_fields - 1] (the layout that mesh refinement and
     * checkpoints move between meshes). With @p mass_weighted the velocity
     * and the friction acceleration go in times phi, so that a
     * volume-weighted mean over cells conserves their momentum.
     */
    template <class Fields>
    void
    write_cell_fields(const unsigned int i,
                      Fields            &fields,
                      const unsigned int a,
                      const bool         mass_weighted) const
    {
      const double w = mass_weighted ? phi[i] : 1.;
      fields[0][a]   = phi[i];
      for (unsigned int d = 0; d < dim; ++d)
        fields[1 + d][a] = w * velocity[i][d];
      fields[dim + 1][a] = pressure[i];
      fields[dim + 2][a] = solid_rate[i];
      fields[dim + 3][a] = turbulent_energy[i];
      fields[dim + 4][a] = dissipation[i];
      for (unsigned int d = 0; d < dim; ++d)
        fields[dim + 5 + d][a] = w * friction_acceleration[i][d];
    }

    /**
     * The inverse of write_cell_fields(): a mass-weighted velocity and
     * friction acceleration are divided by phi (zero where phi <= 0).
     */
    template <class Fields>
    void
    read_cell_fields(const unsigned int i,
                     const Fields      &fields,
                     const unsigned int a,
                     const bool         mass_weighted)
    {
      const double p        = fields[0][a];
      phi[i]                = p;
      const auto unweighted = [&](const double value) {
        return mass_weighted ? (p > 0 ? value / p : 0.) : value;
      };
      for (unsigned int d = 0; d < dim; ++d)
        velocity[i][d] = unweighted(fields[1 + d][a]);
      pressure[i]         = fields[dim + 1][a];
      solid_rate[i]       = fields[dim + 2][a];
      turbulent_energy[i] = fields[dim + 3][a];
      dissipation[i]      = fields[dim + 4][a];
      for (unsigned int d = 0; d < dim; ++d)
        friction_acceleration[i][d] = unweighted(fields[dim + 5 + d][a]);
    }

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
