// Benchmark of one solid-pressure step (not a test: it prints a table).
//
// For a packed bed in a box (the lower half at phi_max, resting under
// gravity, so b > 0 along the floor and the answer is the hydrostatic p_s) on
// n^dim cells it times, on the ranks it runs on:
//   transport  one predictor and one correction/transport of the granular
//              phase,
//   QP assembly  the QP's matrix, right-hand side and diagonal from the
//              predictor's system (once per step),
//   Poisson    one AMG-preconditioned CG solve with the QP matrix A on the
//              set where p > 0 (relative tolerance 1e-12): the floor for a
//              QP step, split into the masked assembly, the AMG set-up and
//              the CG iterations,
//   AS warm    the active-set solver at step k (--warm-step, default 2)
//              started from the previous step's p_s,
//   AS cold    the active-set solver started from p_s = 0 (up to --cold-max),
//              from the packed cells and nested (coarse to fine),
//   Ipopt      the reference solver, cold (up to --ipopt-max),
// and the peak resident memory. Every time is the minimum over --repeat runs
// (this VM's timings vary by tens of per cent from one run to the next).
//
// With --independent each rank solves its own copy of the whole problem on
// MPI_COMM_SELF at the same time as the others: the throughput the machine
// gives to two simultaneous serial runs, the ceiling for a parallel speed-up.
//
// Usage:
//   sable-benchmark [--dim 2|3] [--geometry box|disc] [--max n] [--ipopt-max n]
//   [--cold-max n]
//                   [--grain-weight w] [--repeat r] [--independent 0|1]
//                   [--warm-step k]
//   mpirun -np 2 sable-benchmark ...
#include <deal.II/base/mpi.h>
#include <deal.II/base/parameter_handler.h>
#include <deal.II/base/timer.h>
#include <deal.II/distributed/tria.h>
#include <deal.II/dofs/dof_handler.h>
#include <deal.II/fe/fe_dgq.h>
#include <deal.II/grid/grid_generator.h>
#include <deal.II/lac/solver_cg.h>
#include <deal.II/lac/solver_control.h>
#include <deal.II/lac/trilinos_precondition.h>

#include <sable/granular/granular_solver.h>
#include <sable/mesh/finite_volume_geometry.h>
#include <sable/mesh/ghost_exchange.h>
#include <sable/solid_pressure/qp.h>
#include <sable/solid_pressure/solver.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <limits>
#include <string>
#include <sys/resource.h>

using namespace dealii;
using namespace Sable;

namespace
{
  /** What the command line chose. */
  struct Options
  {
    unsigned int dim = 2, max_n = 1024, ipopt_max = 256, cold_max = 256;
    unsigned int weight = 2, repeat = 3, warm_step = 2;
    bool         independent = false;
    /** box, or disc: the 2D drum's mesh (hyper_ball, R = 0.1 m). */
    std::string geometry = "box";
  };

  double
  peak_memory_mb(const MPI_Comm comm)
  {
    rusage usage;
    getrusage(RUSAGE_SELF, &usage);
    return Utilities::MPI::sum(usage.ru_maxrss / 1024., comm);
  }

  /**
   * The least wall time of @p repeat calls of f(), each between barriers on
   * @p world and taken as the maximum over its ranks. @p before runs ahead
   * of every call, untimed (to restore the start).
   */
  template <class F, class B>
  double
  timed(const MPI_Comm world, const unsigned int repeat, B &&before, F &&f)
  {
    double best = std::numeric_limits<double>::max();
    for (unsigned int r = 0; r < repeat; ++r)
      {
        before();
        MPI_Barrier(world);
        Timer timer;
        f();
        timer.stop();
        MPI_Barrier(world);
        best = std::min(best, Utilities::MPI::max(timer.wall_time(), world));
      }
    return best;
  }

  template <class F>
  double
  timed(const MPI_Comm world, const unsigned int repeat, F &&f)
  {
    return timed(
      world, repeat, [] {}, f);
  }

  /**
   * One row of the table: the bed on the coarse mesh (coarse^dim cells for
   * the box, 5 for the disc) refined @p refinements times.
   */
  template <int dim>
  void
  run(const unsigned int refinements,
      const unsigned int coarse,
      const Options     &opt)
  {
    const MPI_Comm     world = MPI_COMM_WORLD;
    const MPI_Comm     comm  = opt.independent ? MPI_COMM_SELF : MPI_COMM_WORLD;
    const bool         root  = Utilities::MPI::this_mpi_process(world) == 0;
    const unsigned int r     = opt.repeat;

    parallel::distributed::Triangulation<dim> tria(comm);
    // The bed fills the lower half: below this height.
    double surface = 0.5;
    if (opt.geometry == "disc")
      {
        GridGenerator::hyper_ball(tria, Point<dim>(), 0.1);
        surface = 0;
      }
    else
      {
        std::vector<unsigned int> subdivisions(dim, coarse);
        Point<dim>                corner;
        for (unsigned int d = 0; d < dim; ++d)
          corner[d] = 1;
        GridGenerator::subdivided_hyper_rectangle(
          tria, subdivisions, Point<dim>(), corner, true);
      }
    // The partition weighted by content, as the simulator's "Grain cell
    // weight" makes it.
    const unsigned int weight = opt.weight;
    tria.signals.weight.connect(
      [weight, surface](const typename Triangulation<dim>::cell_iterator &cell,
                        const typename Triangulation<dim>::CellStatus) {
        return cell->center()[dim - 1] < surface ? 1000u * weight : 1000u;
      });
    tria.refine_global(refinements);
    const unsigned int n_cells = tria.n_global_active_cells();
    FE_DGQ<dim>        fe(0);
    DoFHandler<dim>    dof_handler(tria);
    dof_handler.distribute_dofs(fe);
    BoundaryConditions<dim>   bc;
    FiniteVolumeGeometry<dim> geometry;
    geometry.reinit(dof_handler, bc);
    GhostExchange<dim> exchange;
    exchange.reinit(geometry, comm);
    State<dim> state;
    state.resize(geometry.cells.size());
    for (unsigned int c = 0; c < geometry.cells.size(); ++c)
      state.phi[c] = geometry.cells[c].centroid[dim - 1] < surface ? 0.6 : 0.;
    RunParameters run;
    run.gravity.assign(dim, 0.);
    run.gravity[dim - 1] = -9.81;
    GranularSolver<dim> granular;
    granular.initialize(run, bc);
    PressureSystem<dim>   system;
    QuadraticProgram<dim> qp;
    qp.communicator = comm;
    qp.p_ref        = 0.6 * 2500 * 9.81 * (opt.geometry == "disc" ? 0.1 : 1.);
    qp.phi_max      = 0.6;
    qp.reinit(dof_handler, geometry);
    const double dt = 1e-4;

    const double t_predict     = timed(world, r, [&] {
      granular.predict(geometry, exchange, state, dt, system);
    });
    const double t_qp_assembly = timed(world, r, [&] { qp.assemble(system); });
    // The QP of the step before the timed warm one, kept: before each timed
    // warm solve the solver solves it again, so that every repetition starts
    // with the AMG hierarchy a running simulation has (the one of the last
    // step's set).
    QuadraticProgram<dim> first;
    first.communicator = comm;
    first.p_ref        = qp.p_ref;
    first.phi_max      = qp.phi_max;
    first.reinit(dof_handler, geometry);

    ParameterHandler prm;
    SolidPressureParameters::declare_parameters(prm);
    TrilinosWrappers::MPI::Vector p(qp.rhs);
    QPResult                      cold, nested;
    double                        t_cold = -1, t_nested = -1;
    const auto                    within = [&](const unsigned int side) {
      return n_cells <= std::pow(side, dim);
    };
    // A cold solve with a fresh solver (nothing cached, as after a mesh
    // change) from the given start.
    const auto time_cold = [&](const std::string &start, QPResult &result) {
      prm.enter_subsection("Solid pressure");
      prm.enter_subsection("Active set");
      prm.set("Cold start", start);
      prm.leave_subsection();
      prm.leave_subsection();
      const double t = timed(
        world,
        r,
        [&] { p = 0; },
        [&] {
          auto solver = create_solid_pressure_solver<dim>(prm, "active set");
          result      = solver->solve(qp, p);
        });
      prm.enter_subsection("Solid pressure");
      prm.enter_subsection("Active set");
      prm.set("Cold start", "packed cells");
      prm.leave_subsection();
      prm.leave_subsection();
      return t;
    };
    if (within(opt.cold_max))
      {
        t_cold   = time_cold("packed cells", cold);
        t_nested = time_cold("nested", nested);
      }
    auto active = create_solid_pressure_solver<dim>(prm, "active set");
    p           = 0;
    if (t_cold < 0)
      cold = active->solve(qp, p);
    else
      active->solve(qp, p);
    // Later steps of the same bed, the last one timed: the warm start a run
    // sees (--warm-step, 2 by default: the bed has just been released).
    double t_correct = 0;
    for (unsigned int step = 2; step <= opt.warm_step; ++step)
      {
        for (unsigned int c = 0; c < geometry.cells.size(); ++c)
          if (geometry.cells[c].owned)
            state.pressure[c] = p[geometry.cells[c].dof];
        exchange.update(state.pressure);
        const State<dim> before_correct = state;
        t_correct                       = timed(
          world,
          step == opt.warm_step ? r : 1,
          [&] { state = before_correct; },
          [&] {
            granular.correct_velocities(geometry, exchange, dt, state);
            granular.transport(geometry, exchange, dt, state);
          });
        first.assemble(system);
        granular.predict(geometry, exchange, state, dt, system);
        qp.assemble(system);
        if (step < opt.warm_step)
          active->solve(qp, p);
      }
    QPResult                            warm;
    const TrilinosWrappers::MPI::Vector p_start(p);
    const double                        t_warm = timed(
      world,
      r,
      [&] {
        active->clear_cache();
        TrilinosWrappers::MPI::Vector q(first.rhs);
        q = 0;
        active->solve(first, q);
        p = p_start;
      },
      [&] { warm = active->solve(qp, p); });

    // The floor: one AMG-CG solve with A on the set where p > 0 (as the
    // active-set solver's last iteration sees it: the rows of that set,
    // spread evenly over the ranks).
    TrilinosWrappers::MPI::Vector rhs(qp.rhs), free(qp.rhs);
    double                        largest = 0;
    for (const auto i : geometry.owned_dofs)
      {
        free[i] = p[i] > 0 ? 1. : 0.;
        rhs[i]  = p[i] > 0 ? qp.rhs[i] : 0.;
        if (p[i] > 0)
          largest = std::max(largest, static_cast<double>(qp.diagonal[i]));
      }
    free.compress(VectorOperation::insert);
    rhs.compress(VectorOperation::insert);
    // Scaled to entries of order one, as the active-set solver does.
    const double scale = 1. / Utilities::MPI::max(largest, comm);
    rhs *= scale;
    RestrictedSystem                  on_set;
    TrilinosWrappers::MPI::Vector     x_set, rhs_set;
    const double                      t_assemble = timed(world, r, [&] {
      on_set.reinit(qp.matrix, free, free);
      on_set.matrix() *= scale;
      x_set   = on_set.vector();
      rhs_set = on_set.vector();
      on_set.restrict(rhs, rhs_set);
    });
    TrilinosWrappers::PreconditionAMG amg;
    const double                      t_setup       = timed(world, r, [&] {
      TrilinosWrappers::PreconditionAMG::AdditionalData data;
      data.elliptic = true;
      amg.initialize(on_set.matrix(), data);
    });
    unsigned int                      cg_iterations = 0;
    const double                      t_cg          = timed(world, r, [&] {
      SolverControl control(5000, 1e-12 * rhs_set.l2_norm());
      SolverCG<TrilinosWrappers::MPI::Vector> cg(control);
      x_set = 0;
      cg.solve(on_set.matrix(), x_set, rhs_set, amg);
      cg_iterations = control.last_step();
    });
    const double                      t_poisson = t_assemble + t_setup + t_cg;

    QPResult ip;
    double   t_ipopt = -1;
    if (within(opt.ipopt_max))
      {
        auto ipopt = create_solid_pressure_solver<dim>(prm, "ipopt");
        TrilinosWrappers::MPI::Vector q(qp.rhs);
        // Ipopt once: it is the slow reference, not the subject.
        t_ipopt = timed(
          world, 1, [&] { q = 0; }, [&] { ip = ipopt->solve(qp, q); });
      }
    const double mb = peak_memory_mb(world);
    if (root)
      {
        std::printf(
          "| %u | %.3g | %.3g | %.3g + %.3g + %.3g = %.3g (%u) | %.3g (%u) | "
          "%.2f |",
          n_cells,
          t_predict + t_correct,
          t_qp_assembly,
          t_assemble,
          t_setup,
          t_cg,
          t_poisson,
          cg_iterations,
          t_warm,
          warm.iterations,
          t_warm / t_poisson);
        if (t_cold >= 0)
          std::printf(" %.3g (%u) | %.3g (%u) |",
                      t_cold,
                      cold.iterations,
                      t_nested,
                      nested.iterations);
        else
          std::printf(" - | - |");
        if (t_ipopt >= 0)
          std::printf(" %.3g (%u) | %.1f |",
                      t_ipopt,
                      ip.iterations,
                      t_ipopt / t_poisson);
        else
          std::printf(" - | - |");
        std::printf(" %.0f |\n", mb);
        std::fflush(stdout);
      }
  }
} // namespace

int
main(int argc, char **argv)
{
  Utilities::MPI::MPI_InitFinalize mpi(argc, argv, 1);
  Options                          opt;
  for (int i = 1; i < argc; i += 2)
    {
      const std::string a = argv[i];
      if (i + 1 >= argc)
        {
          std::cerr << "option " << a << " needs a value" << std::endl;
          return 1;
        }
      if (a == "--geometry")
        {
          opt.geometry = argv[i + 1];
          if (opt.geometry != "box" && opt.geometry != "disc")
            {
              std::cerr << "--geometry is box or disc, not " << opt.geometry
                        << std::endl;
              return 1;
            }
          continue;
        }
      const unsigned int v = std::stoi(argv[i + 1]);
      if (a == "--dim" && (v == 2 || v == 3))
        opt.dim = v;
      else if (a == "--max")
        opt.max_n = v;
      else if (a == "--ipopt-max")
        opt.ipopt_max = v;
      else if (a == "--cold-max")
        opt.cold_max = v;
      else if (a == "--grain-weight" && v >= 1)
        opt.weight = v;
      else if (a == "--warm-step" && v >= 2)
        opt.warm_step = v;
      else if (a == "--repeat" && v >= 1)
        opt.repeat = v;
      else if (a == "--independent")
        opt.independent = v != 0;
      else
        {
          std::cerr << "unknown option or value: " << a << ' ' << argv[i + 1]
                    << std::endl;
          return 1;
        }
    }
  const MPI_Comm world = MPI_COMM_WORLD;
  if (opt.geometry == "disc" && opt.dim != 2)
    {
      std::cerr << "--geometry disc is 2D only" << std::endl;
      return 1;
    }
  if (Utilities::MPI::this_mpi_process(world) == 0)
    std::printf(
      "# %uD packed bed (%s), %u rank(s)%s, grain cell weight %u, warm "
      "step %u; times in s (least of %u), memory summed over ranks\n"
      "| cells | transport | QP assembly | Poisson: assemble + AMG setup + CG "
      "= total (CG it) | AS warm (outer) | AS warm / Poisson | AS cold "
      "(outer) | AS cold nested (fine outer) | Ipopt (it) | Ipopt / Poisson "
      "| peak MB |\n"
      "|---|---|---|---|---|---|---|---|---|---|---|\n",
      opt.dim,
      opt.geometry == "disc" ? "the half-filled drum at rest" : "box",
      Utilities::MPI::n_mpi_processes(world),
      opt.independent ? ", each its own copy" : "",
      opt.weight,
      opt.warm_step,
      opt.repeat);
  // The box: 2D from a 16^2 mesh (64^2 ... max^2), 3D from 12^3 (24^3 ...
  // max^3; 96^3 = 884736 cells). The disc from its 5 (2D) cells, from
  // 5120 cells up to max^2.
  const unsigned int coarse = opt.dim == 2 ? 16 : 12;
  const double       coarse_cells =
    opt.geometry == "disc" ? 5. : std::pow(coarse, opt.dim);
  const double smallest = opt.dim == 2 ? 4096 : 13824;
  for (unsigned int r = 0;; ++r)
    {
      const double cells = coarse_cells * std::pow(2., opt.dim * r);
      if (cells > std::pow(opt.max_n, opt.dim))
        break;
      if (cells < smallest)
        continue;
      if (opt.dim == 2)
        run<2>(r, coarse, opt);
      else
        run<3>(r, coarse, opt);
    }
}
