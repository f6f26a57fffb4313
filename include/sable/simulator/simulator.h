#ifndef sable_simulator_simulator_h
#define sable_simulator_simulator_h

#include <deal.II/base/conditional_ostream.h>
#include <deal.II/base/parameter_handler.h>
#include <deal.II/base/timer.h>
#include <deal.II/distributed/tria.h>
#include <deal.II/dofs/dof_handler.h>
#include <deal.II/fe/fe_dgq.h>

#include <sable/core/archive.h>
#include <sable/core/parameters.h>
#include <sable/core/state.h>
#include <sable/core/statistics.h>
#include <sable/coupling/interphase.h>
#include <sable/fluid/fluid_solver.h>
#include <sable/granular/granular_solver.h>
#include <sable/granular/initial_condition.h>
#include <sable/io/output.h>
#include <sable/io/postprocessor.h>
#include <sable/mesh/finite_volume_geometry.h>
#include <sable/mesh/geometry.h>
#include <sable/mesh/ghost_exchange.h>
#include <sable/mesh/refinement.h>
#include <sable/simulator/checkpoint.h>
#include <sable/solid_pressure/qp.h>
#include <sable/solid_pressure/solver.h>
#include <sable/turbulence/turbulence_model.h>

#include <memory>
#include <stdexcept>
#include <vector>

namespace Sable
{
  /**
   * A step that failed and may be repeated from the last good state with a
   * smaller time step (a NaN or Inf in a field, a QP that did not converge),
   * or not (a collapsed time step: @p retry false).
   */
  class StepFailure : public std::runtime_error
  {
  public:
    /** The failure, in words, and whether a smaller dt may help. */
    StepFailure(const std::string &what, const bool retry = true)
      : std::runtime_error(what)
      , retry(retry)
    {}

    /** Whether repeating the step with a smaller time step may help. */
    bool retry;
  };

  /**
   * The time loop. Owns the mesh and the state and calls each concern in
   * order; advance() is one step: time step, granular predictor,
   * solid-pressure QP, correction and transport, statistics, output,
   * refinement.
   */
  template <int dim>
  class Simulator
  {
  public:
    /** Declare every entry of every concern and plugin. */
    static void
    declare_parameters(dealii::ParameterHandler &prm);

    /** Read the parameters (already parsed into @p prm) and set up. */
    Simulator(dealii::ParameterHandler &prm, const MPI_Comm comm);

    /** Run to the end time or step count. */
    void
    run();

    /** The statistics of the run so far. */
    const Statistics &
    statistics() const
    {
      return stats;
    }

  private:
    void
    rebuild();
    /** Update the ghost entries of phi_s, v_s and p_s. */
    void
    update_ghosts();
    /**
     * Repartition by grain content now (the fields move with the cells):
     * on several ranks, before a checkpoint is written and after one is
     * loaded, so that both runs continue on the same partition.
     */
    void
    repartition_by_grains();
    /**
     * Friction's warm start from the cell fields of
     * FrictionSolver::store_rates() on the current mesh and partition (their
     * owned entries; the ghosts of the dim bulk fields are updated here, a
     * wall reads only its own, owned cell).
     */
    void
    restore_friction_rates(std::vector<std::vector<double>> &rates);
    void
    set_initial_condition();
    /**
     * One step with dt = (the stable step) * dt_factor. Throws StepFailure
     * with the state unchanged in its fields or not: run() restores it.
     */
    void
    advance();
    /**
     * Write a checkpoint of the current state: the mesh with the fields
     * through p4est, the run data (time, dt, statistics, output index,
     * postprocessors) and each rank's solver warm start (checkpoint.cc).
     */
    void
    write_checkpoint();
    /** Load the mesh and the state from the checkpoint in @p directory. */
    void
    resume_from_checkpoint(const std::string &directory);
    /** Save or load what the run needs beyond the mesh and fields. */
    void
    serialize_run(Archive &archive);
    /** End the run after a failure that retries did not mend. */
    [[noreturn]] void
    give_up(const std::string &why);
    QPResult
    solve_solid_pressure();
    void
    record(const double    previous_volume,
           const QPResult &qp_result,
           const double    drift);
    void
    write_testing_output() const;
    /** The fluid's forces on the grains from the current fields. */
    void
    refresh_forcing();
    /** The fluid step: drag and porosity from the grains, then VANS. */
    void
    solve_fluid();
    /** Write the fields (with the fluid's when it is solved). */
    void
    write_output();

    MPI_Comm                                          comm;
    dealii::ConditionalOStream                        pcout;
    RunParameters                                     run_parameters;
    dealii::parallel::distributed::Triangulation<dim> triangulation;
    dealii::FE_DGQ<dim>                               fe;
    dealii::DoFHandler<dim>                           dof_handler;

    std::unique_ptr<Geometry<dim>> geometry;
    BoundaryConditions<dim>        boundary_conditions;
    FiniteVolumeGeometry<dim>      fv;
    GhostExchange<dim>             exchange;
    State<dim>                     state;

    std::unique_ptr<InitialCondition<dim>> initial_condition;
    dealii::Tensor<1, dim>                 initial_velocity;
    unsigned int                           samples = 8;

    GranularSolver<dim>                       granular;
    FrictionSolver<dim>                       friction;
    PressureSystem<dim>                       pressure_system;
    QuadraticProgram<dim>                     qp;
    SolidPressureParameters                   qp_parameters;
    std::unique_ptr<SolidPressureSolver<dim>> qp_solver, qp_fallback;
    dealii::TrilinosWrappers::MPI::Vector     pressure_vector;

    FluidSolver<dim>       fluid;
    Interphase<dim>        interphase;
    FluidCellData<dim>     fluid_data;
    InterphaseForcing<dim> forcing;
    FluidResult            fluid_result;
    unsigned int           fluid_iterations_max = 0;

    std::unique_ptr<TurbulenceModel<dim>> turbulence;
    TurbulenceInput<dim>                  turbulence_input;
    TurbulenceResult                      turbulence_result;
    /** Whether the model is other than laminar (it has fields). */
    bool turbulent = false;
    /** nu_t of the current fields, by active cell index (for output). */
    std::vector<double> eddy_viscosity;

    /** The fluid velocity the postprocessors see (nullptr: no fluid). */
    const std::vector<dealii::Tensor<1, dim>> *
    fluid_context() const
    {
      return fluid.enabled() ? &interphase.fluid_cell_velocity() : nullptr;
    }

    AdaptiveRefinement<dim>                          refinement;
    std::vector<std::unique_ptr<Postprocessor<dim>>> postprocessors;
    FieldOutput<dim>                                 output;
    Statistics                                       stats;
    std::vector<std::string>                         postprocessor_names;

    CheckpointParameters                 checkpoint_parameters;
    std::unique_ptr<CheckpointDirectory> checkpoints;
    unsigned int                         checkpoints_written = 0;
    unsigned int                         saved_ranks         = 0;
    /** The grain cell weight of the checkpoint's writer. */
    unsigned int saved_grain_weight   = 0;
    double       last_checkpoint_wall = 0;
    /** Step of the last checkpoint written or resumed from (-1: none). */
    long last_checkpoint_step = -1;
    /** The time step factor after failed steps (1: none). */
    double dt_factor = 1;
    /** What made the last failed step fail (for the final message). */
    std::string last_failure;
    /** Wall time of the phases of the last step (rank 0's clock), in s. */
    struct
    {
      double transport = 0, qp = 0, friction = 0, fluid = 0;
    } step_times;
    /** Retries of the current step. */
    unsigned int step_retries = 0;

    /** The inflow boundary ids, for messages. */
    std::string  inflow_ids;
    double       next_output_time   = 0;
    double       p_ref              = 1;
    unsigned int qp_iterations_max  = 0;
    double       transport_mismatch = 0;
    /** Passes of predictor, QP and friction in the last step. */
    unsigned int coupling_passes = 0;
    /** The change of the friction impulse in its last pass, in |g| dt. */
    double coupling_change = 0;
    /**
     * Friction over the passes of the last step: passes, CG iterations and
     * time summed, the stress ratio of the last pass.
     */
    FrictionResult      step_friction;
    dealii::Timer       wall_clock;
    dealii::TimerOutput timer;
  };

  /** Read @p filename (with overrides) and run it in its dimension. */
  void
  run_case(const std::string              &filename,
           const std::vector<std::string> &overrides,
           const MPI_Comm                  comm);
} // namespace Sable

#endif
