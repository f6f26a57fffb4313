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

#include <string>
#include <utility>
#include <vector>

namespace Sable
{
  /**
   * How phi_s is taken on a face for the transport flux: the upwind cell's
   * value (first order), or that value plus the upwind cell's limited
   * least-squares gradient (second order where phi_s is smooth).
   */
  enum class Reconstruction
  {
    constant,
    limited_linear
  };

  /**
   * How friction and the solid pressure share a step: friction after the
   * projection, or also the last friction impulse carried in the predictor
   * (optionally repeated with the QP within the step until it settles).
   */
  enum class FrictionCoupling
  {
    /** Friction after the QP; the transport uses the projection's fluxes. */
    after_projection,
    /** The predictor also carries dt times the last friction acceleration. */
    impulse_in_predictor
  };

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
   * The forces of a fluid on the grains, per local cell of
   * FiniteVolumeGeometry (owned cells and ghosts): the drag rate
   * k = beta / (rho_s phi_s) (1/s), the fluid velocity the drag pulls the
   * grains toward, the fluid pressure p (cell average, Pa) whose difference
   * between centroids pushes on the faces, and the cell average of
   * -grad p / rho_s (m/s^2). The drag is implicit: a step relaxes the grain
   * velocity by 1 / (1 + dt (k + k_s)), in the predictor and in the pressure
   * correction alike, so that a packed bed at rest in a fluid at rest stays an
   * exact equilibrium.
   */
  template <int dim>
  struct InterphaseForcing
  {
    std::vector<double> drag_rate;
    /**
     * The rate k_s (1/s) of the coupling stabilisation: the fluid's pressure
     * and velocity answer a change of v_s within the step (in a confined
     * suspension by -k phi_s / eps and -phi_s / eps per unit change), which
     * the lagged fluid solution cannot know. That answer is taken implicitly,
     * k_s (v^{n+1} - v^n) on both sides, so it vanishes in steady states;
     * without it the partitioned step diverges above phi_s ~ 0.29 when
     * dt k >> 1 (doc/theory.md).
     */
    std::vector<double>                 stabilisation_rate;
    std::vector<dealii::Tensor<1, dim>> fluid_velocity;
    std::vector<double>                 pressure;
    std::vector<dealii::Tensor<1, dim>> pressure_acceleration;
  };

  /**
   * The granular phase: phi_s and the grain momentum cell-wise (DG0), the
   * projection on face-normal velocities. One step is
   *  1. predict(): face velocities u~ from the cell velocities (plus the
   *     step's friction impulse with FrictionCoupling::impulse_in_predictor)
   *     and
   *     gravity as the difference of g.x between the centroids (the same
   *     operator as the pressure difference, so a packed bed at rest is an
   *     exact equilibrium), the upwind predictor fluxes, phi~ and the QP
   *     data (A, b);
   *  2. the solid-pressure QP (elsewhere);
   *  3. correct_velocities(): the corrected fluxes F = F~ - (T/dt)
   *     (p_b - p_a), the pressure impulse moved back into the cell
   *     velocities, and friction (with more than one coupling pass, steps
   *     1-3 repeat until friction's impulse settles);
   *  4. transport(): phi_s and the momentum transported with exactly the
   *     corrected fluxes (so the constraint holds for the transported
   *     field).
   * See doc/theory.md.
   */
  template <int dim>
  class GranularSolver
  {
  public:
    /** Declare the entries of subsection "Transport". */
    static void
    declare_parameters(dealii::ParameterHandler &prm);

    /** Read the entries of subsection "Transport". */
    void
    parse_parameters(dealii::ParameterHandler &prm);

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

    /**
     * Step 1: the predictor and the pressure system, for time step dt.
     * @p first_pass: the first pass of the step (which cells bear load is
     * taken from its p_s, the last step's, in every pass).
     */
    void
    predict(const FiniteVolumeGeometry<dim> &geometry,
            GhostExchange<dim>              &exchange,
            const State<dim>                &state,
            const double                     dt,
            PressureSystem<dim>             &system,
            const bool                       first_pass = true);

    /**
     * Step 3: correct the fluxes and the cell velocities with the solid
     * pressure in @p state (ghosts valid) and apply friction. With
     * FrictionCoupling::impulse_in_predictor, the friction acceleration in
     * @p state becomes what friction did in this pass, divided by dt. Returns
     * the largest change over the cells of the impulse J = dt a, in units of
     * |g| dt (0 after projection).
     */
    double
    correct_velocities(const FiniteVolumeGeometry<dim> &geometry,
                       GhostExchange<dim>              &exchange,
                       const double                     dt,
                       State<dim>                      &state);

    /**
     * Step 4: transport phi_s and the momentum with the fluxes of the last
     * correct_velocities(), and update phi and velocity in @p state (ghosts
     * updated).
     */
    void
    transport(const FiniteVolumeGeometry<dim> &geometry,
              GhostExchange<dim>              &exchange,
              const double                     dt,
              State<dim>                      &state);

    /** Whether the predictor carries the friction impulse. */
    bool
    carries_friction_impulse() const
    {
      return coupling == FrictionCoupling::impulse_in_predictor && friction &&
             friction->active();
    }

    /** At most this many passes of predictor, QP and friction per step. */
    unsigned int
    maximum_coupling_passes() const
    {
      return carries_friction_impulse() ? max_coupling_passes : 1;
    }

    /**
     * How friction and the QP share a step, for the run's summary (and
     * that the passes are ignored after the projection, if they were set).
     */
    std::string
    describe_coupling() const;

    /** The passes stop below this change of the friction impulse. */
    double
    coupling_tolerance_value() const
    {
      return coupling_tolerance;
    }

    /**
     * Apply @p friction (not owned; may be null) to the corrected velocities
     * before the momentum is transported.
     */
    void
    set_friction(FrictionSolver<dim> *friction_)
    {
      friction = friction_;
    }

    /**
     * Add the fluid's forces in @p forcing_ (not owned; null: a dry run or a
     * fluid at hydrostatic rest) to the following steps.
     */
    void
    set_forcing(const InterphaseForcing<dim> *forcing_)
    {
      forcing = forcing_;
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
     * In the velocity fit, a cell with less than this fraction of the phi_s
     * of the cell it runs into is stopped at the face (it joins the heavier
     * side), also without load.
     */
    static constexpr double light_fraction = 0.1;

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
    const InterphaseForcing<dim>  *forcing  = nullptr;
    FrictionResult                 friction_result;
    Reconstruction                 reconstruction = Reconstruction::constant;
    FrictionCoupling coupling            = FrictionCoupling::after_projection;
    unsigned int     max_coupling_passes = 1;
    double           coupling_tolerance  = 0.01;

    /**
     * The limited gradient of phi_s in every local cell (zero in (nearly)
     * empty cells), ghosts exchanged. Not computed, and left as it is, with
     * Reconstruction::constant: only the reconstruction reads it.
     */
    void
    compute_phi_gradients(const FiniteVolumeGeometry<dim> &geometry,
                          GhostExchange<dim>              &exchange,
                          const std::vector<double>       &phi);

    /**
     * Whether a cell of size @p h with solid pressure @p p bears load: p
     * above load_fraction of the weight of one packed cell layer (round-off
     * and an interior-point solver's small positive p do not).
     */
    bool
    bears_load(const double p, const double h) const;

    /**
     * The smallest and largest phi_s among cell @p c and its neighbours
     * across interior faces: the range a limited value must stay in.
     */
    std::pair<double, double>
    neighbour_range(const FiniteVolumeGeometry<dim> &geometry,
                    const unsigned int               c,
                    const std::vector<double>       &phi) const;

    /**
     * The predictor's net outflow of grains from cell @p c, in m^3/s: the
     * interior fluxes flux_pred and the boundary fluxes bflux_pred, as they
     * stand (upwind before the flux correction, limited after it).
     */
    double
    net_predicted_outflow(const FiniteVolumeGeometry<dim> &geometry,
                          const unsigned int               c) const;

    /** The value of phi_s of cell @p c on face @p f (a or b side). */
    double
    face_value(const FiniteVolumeGeometry<dim>                        &geometry,
               const typename FiniteVolumeGeometry<dim>::InteriorFace &f,
               const unsigned int                                      c,
               const std::vector<double> &phi) const;

    /**
     * Add the limited reconstruction to the upwind predictor fluxes
     * (flux-corrected transport) and set face_phi to the face values they
     * carry; not on the faces of donors that the positivity scaling cut
     * (@p donor_factor below 1, ghosts valid).
     */
    void
    limit_reconstructed_fluxes(const FiniteVolumeGeometry<dim> &geometry,
                               GhostExchange<dim>              &exchange,
                               const std::vector<double>       &phi,
                               const std::vector<double>       &donor_factor,
                               const double                     dt);

    std::vector<dealii::Tensor<1, dim>> phi_gradient;
    /** The phi_s of the upwind material on each interior face. */
    std::vector<double> face_phi;

    // Per-face data of the current step.
    std::vector<double> u_pred, flux_pred, weight, distance;
    /**
     * 1 / (1 + dt k) of the implicit drag on each face (interior, boundary)
     * and the fluid pressure's push on each interior face, in m/s^2. The
     * interior ones are stored only with a fluid.
     */
    std::vector<double> relax, brelax, fluid_push;

    /** The drag's relaxation of interior face @p i (1 without a fluid). */
    double
    relaxation(const unsigned int i) const
    {
      Assert(relax.empty() || i < relax.size(), dealii::ExcInternalError());
      return relax.empty() ? 1. : relax[i];
    }
    /** How much of a free surface each face is (0: none, 1: fully). */
    std::vector<double> surface;
    std::vector<double> bu_pred, bflux_pred;
    /** The corrected fluxes (interior, boundary) of the last correction. */
    std::vector<double> flux, bflux;
    /**
     * The correction's change of each interior face's normal velocity, and
     * the velocity of the predictor's upwind material after it (kept
     * between steps instead of allocated in each).
     */
    std::vector<double> du, u_material;
    /**
     * Per cell: what it sends in the upwind predictor, the positivity
     * scaling of its outflows, and its net outflow once the predictor's
     * fluxes are final (m^3/s).
     */
    std::vector<double> upwind_outflow, positivity_factor, net_outflow;
    /**
     * Per cell: the transport's net outflow of phi_s (m^3/s) and of
     * momentum.
     */
    std::vector<double>                 phi_outflow;
    std::vector<dealii::Tensor<1, dim>> momentum_outflow;
    /**
     * v^n plus the guess of the step's friction impulse (filled only when
     * the predictor carries it), and the corrected velocity after friction.
     */
    std::vector<dealii::Tensor<1, dim>> v_start, v_new;
    /**
     * The velocity the step starts from: v_start when the predictor carries
     * the friction impulse, else v^n of @p state itself.
     */
    const std::vector<dealii::Tensor<1, dim>> &
    start_velocity(const State<dim> &state) const
    {
      return carries_friction_impulse() ? v_start : state.velocity;
    }
    /**
     * p_s at the start of the step, for the free-surface test of later
     * coupling passes (with one pass the state's p_s is still p^n).
     */
    std::vector<double> load_pressure;
    /**
     * Whether a cell can hold or receive grains this step (it holds some or
     * has a face that moves any): the others, most of an empty region, are
     * skipped by the cell loops.
     */
    std::vector<char> touched;
    /**
     * Whether a cell bears load (bears_load()): by p^n in the predictor, by
     * the new p_s in the correction. A flag per cell, as the face loops
     * read it for both cells of a face: cheaper than each cell's record.
     */
    std::vector<char> loaded;
    double            outflow = 0, inflow = 0;
  };
} // namespace Sable

#endif
