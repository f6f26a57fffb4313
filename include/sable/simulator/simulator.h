#ifndef sable_simulator_simulator_h
#define sable_simulator_simulator_h

#include <deal.II/base/conditional_ostream.h>
#include <deal.II/base/parameter_handler.h>
#include <deal.II/base/timer.h>
#include <deal.II/distributed/tria.h>
#include <deal.II/dofs/dof_handler.h>
#include <deal.II/fe/fe_dgq.h>

#include <sable/core/parameters.h>
#include <sable/core/state.h>
#include <sable/core/statistics.h>
#include <sable/granular/granular_solver.h>
#include <sable/granular/initial_condition.h>
#include <sable/io/output.h>
#include <sable/io/postprocessor.h>
#include <sable/mesh/finite_volume_geometry.h>
#include <sable/mesh/geometry.h>
#include <sable/mesh/ghost_exchange.h>
#include <sable/mesh/refinement.h>
#include <sable/solid_pressure/qp.h>
#include <sable/solid_pressure/solver.h>

#include <memory>
#include <vector>

namespace Sable
{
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
    void
    set_initial_condition();
    void
    advance();
    QPResult
    solve_solid_pressure();
    void
    record(const double    previous_volume,
           const QPResult &qp_result,
           const double    drift);
    void
    write_testing_output() const;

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

    AdaptiveRefinement<dim>                          refinement;
    std::vector<std::unique_ptr<Postprocessor<dim>>> postprocessors;
    FieldOutput<dim>                                 output;
    Statistics                                       stats;

    /** The inflow boundary ids, for messages. */
    std::string         inflow_ids;
    double              next_output_time   = 0;
    double              p_ref              = 1;
    unsigned int        qp_iterations_max  = 0;
    double              transport_mismatch = 0;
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
