#ifndef sable_granular_granular_solver_h
#define sable_granular_granular_solver_h

#include <deal.II/base/parameter_handler.h>
#include <deal.II/base/tensor.h>

#include <sable/core/parameters.h>
#include <sable/core/state.h>
#include <sable/granular/friction_solver.h>
#include <sable/mesh/finite_volume_geometry.h>
#include <sable/mesh/geometry.h>
#include <sable/mesh/ghost_exchange.h>

#include <vector>

namespace Sable
{
  /**
   * The linear complementarity data of one step, on the owned cells:
   * V phi^{n+1} = V phi~ - A p with A = sum over faces of T_f (e_a - e_b)
   * (e_a - e_b)^T (plus T_f e_a e_a^T on open faces), and
   * b = V (phi~ - phi_max).
   */
  template <int dim>
  struct PressureSystem
  {
    /** T_f of every interior face, in m^3/Pa. */
    std::vector<double> interior_transmissibility;
    /** T_f of every boundary face (non-zero on open faces only). */
    std::vector<double> boundary_transmissibility;
    /** b for every local cell (valid on owned cells), in m^3. */
    std::vector<double> rhs;
    /** Predicted phi~ for every local cell (valid on owned cells). */
    std::vector<double> predicted_phi;
  };

  /**
   * The granular phase: phi_s and the grain momentum cell-wise (DG0), the
   * projection on face-normal velocities. One step is
   *  1. predict(): face velocities u~ from the cell velocities plus gravity as
   *     the difference of g.x between the centroids (the same operator as the
   *     pressure difference, so a packed bed at rest is an exact equilibrium),
   *     the upwind predictor fluxes, phi~ and the QP data (A, b);
   *  2. the solid-pressure QP (elsewhere);
   *  3. correct(): the corrected fluxes F = F~ - (T/dt) (p_b - p_a), the
   *     transport of phi_s with exactly these fluxes (so the constraint holds
   *     for the transported field), the pressure impulse moved back into the
   *     cell velocities, and the momentum transport with the same fluxes.
   * See doc/theory.md.
   */
  template <int dim>
  class GranularSolver
  {
  public:
    /** Set the run parameters and boundary conditions. */
    void
    initialize(const RunParameters           &run,
               const BoundaryConditions<dim> &boundary_conditions);

    /**
     * The largest stable time step for @p state on @p geometry (MPI minimum),
     * at most the maximum time step.
     */
    double
    stable_time_step(const FiniteVolumeGeometry<dim> &geometry,
                     const State<dim>                &state,
                     const MPI_Comm                   comm) const;

    /** Step 1: the predictor and the pressure system, for time step dt. */
    void
    predict(const FiniteVolumeGeometry<dim> &geometry,
            GhostExchange<dim>              &exchange,
            const State<dim>                &state,
            const double                     dt,
            PressureSystem<dim>             &system);

    /**
     * Step 3: correct with the solid pressure in @p state (ghosts valid),
     * transport, and update phi and velocity in @p state (ghosts updated).
     */
    void
    correct(const FiniteVolumeGeometry<dim> &geometry,
            GhostExchange<dim>              &exchange,
            const double                     dt,
            State<dim>                      &state);

    /**
     * Apply @p friction (not owned; may be null) to the corrected velocities
     * before the momentum is transported.
     */
    void
    set_friction(FrictionSolver<dim> *friction_)
    {
      friction = friction_;
    }

    /** What the friction step of the last correction did. */
    const FrictionResult &
    last_friction() const
    {
      return friction_result;
    }

    /** Solid volume that left through open boundaries in the last step, m^3. */
    double
    last_outflow() const
    {
      return outflow;
    }

    /** Solid volume that entered through inflow boundaries, last step, m^3. */
    double
    last_inflow() const
    {
      return inflow;
    }

    /** A cell with less solid than this fraction of phi_max counts as empty. */
    static constexpr double empty_fraction = 1e-8;

    /**
     * Below this fraction of phi_max the upwind cell of a face counts as
     * the void above a free surface (the weight of the pressure correction
     * blends to the other side).
     */
    static constexpr double surface_fraction = 1e-3;

    /**
     * Cells with more than this fraction of phi_max hold grains; below it a
     * cell holds at most traces (round-off pushed across a free surface),
     * whose velocity is not a property of any material and is left out of
     * the speed diagnostics.
     */
    static constexpr double holding_fraction = 1e-6;

    /**
     * A cell bears load when its p_s exceeds this fraction of the weight of
     * one packed cell layer, rho_s phi_max |g| h.
     */
    static constexpr double load_fraction = 1e-6;

    /**
     * The centroid-to-pressure distance of each interior face of the last
     * predictor: the centroid distance, or at a free surface the distance
     * from the packed centroid to the surface (ghost fluid).
     */
    const std::vector<double> &
    pressure_distances() const
    {
      return distance;
    }

  private:
    RunParameters                  run;
    const BoundaryConditions<dim> *bc = nullptr;
    dealii::Tensor<1, dim>         gravity;
    FrictionSolver<dim>           *friction = nullptr;
    FrictionResult                 friction_result;

    // Per-face data of the current step.
    std::vector<double> u_pred, flux_pred, weight, distance;
    /** How much of a free surface each face is (0: none, 1: fully). */
    std::vector<double> surface;
    std::vector<double> bu_pred, bflux_pred;
    double              outflow = 0, inflow = 0;
  };
} // namespace Sable

#endif
