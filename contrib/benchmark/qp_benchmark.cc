// Benchmark of one solid-pressure step (not a test: it prints a table).
//
// For a packed bed in a 2D box (the lower half at phi_max, resting under
// gravity, so b > 0 along the floor and the answer is the hydrostatic p_s) on
// n x n cells it times, on the ranks it runs on:
//   transport  one predictor and one correction/transport of the granular
//   phase, Poisson    one AMG-preconditioned CG solve with the QP matrix A on
//   the set
//              where p > 0 (setup included, relative tolerance 1e-12): the
//              floor for a QP step,
//   AS warm    the active-set solver started from the previous step's p_s,
//   AS cold    the active-set solver started from p_s = 0 (up to --cold-max),
//   Ipopt      the reference solver, cold (up to --ipopt-max),
// and the peak resident memory. Usage:
//   sable-benchmark [--max n] [--ipopt-max n] [--cold-max n]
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

#include <cstdio>
#include <iostream>
#include <string>
#include <sys/resource.h>

using namespace dealii;
using namespace Sable;

namespace
{
  double
  peak_memory_mb(const MPI_Comm comm)
  {
    rusage usage;
    getrusage(RUSAGE_SELF, &usage);
    return Utilities::MPI::sum(usage.ru_maxrss / 1024., comm);
  }

  /** Wall time of f() with barriers around it, max over ranks. */
  template <class F>
  double
  timed(const MPI_Comm comm, F &&f)
  {
    MPI_Barrier(comm);
    Timer timer;
    f();
    MPI_Barrier(comm);
    return Utilities::MPI::max(timer.wall_time(), comm);
  }
} // namespace

int
main(int argc, char **argv)
{
  Utilities::MPI::MPI_InitFinalize mpi(argc, argv, 1);
  const MPI_Comm                   comm = MPI_COMM_WORLD;
  unsigned int max_n = 1024, ipopt_max = 256, cold_max = 256;
  for (int i = 1; i + 1 < argc; i += 2)
    {
      const std::string  a = argv[i];
      const unsigned int v = std::stoi(argv[i + 1]);
      if (a == "--max")
        max_n = v;
      else if (a == "--ipopt-max")
        ipopt_max = v;
      else if (a == "--cold-max")
        cold_max = v;
      else
        {
          std::cerr << "unknown option " << a << std::endl;
          return 1;
        }
    }
  const bool root = Utilities::MPI::this_mpi_process(comm) == 0;
  if (root)
    std::printf(
      "# 2D packed bed, %u rank(s); times in s, memory summed over ranks\n"
      "| cells | transport | Poisson (CG it) | AS warm (outer) | AS warm / Poisson "
      "| AS cold (outer) | Ipopt (it) | Ipopt / Poisson | peak MB |\n"
      "|---|---|---|---|---|---|---|---|---|\n",
      Utilities::MPI::n_mpi_processes(comm));

  ParameterHandler prm;
  SolidPressureParameters::declare_parameters(prm);
  for (unsigned int n = 64; n <= max_n; n *= 2)
    {
      parallel::distributed::Triangulation<2> tria(comm);
      GridGenerator::subdivided_hyper_rectangle(
        tria, {16, 16}, Point<2>(), Point<2>(1, 1), true);
      // The partition weighted by content, as the simulator's "Grain cell
      // weight = 10" makes it: each rank gets half of the bed.
      tria.signals.weight.connect(
        [](const Triangulation<2>::cell_iterator &cell,
           const Triangulation<2>::CellStatus) {
          return cell->center()[1] < 0.5 ? 10000u : 1000u;
        });
      tria.refine_global(static_cast<unsigned int>(std::log2(n / 16)));
      FE_DGQ<2>     fe(0);
      DoFHandler<2> dof_handler(tria);
      dof_handler.distribute_dofs(fe);
      BoundaryConditions<2>   bc;
      FiniteVolumeGeometry<2> geometry;
      geometry.reinit(dof_handler, bc);
      GhostExchange<2> exchange;
      exchange.reinit(geometry, comm);
      State<2> state;
      state.resize(geometry.cells.size());
      for (unsigned int c = 0; c < geometry.cells.size(); ++c)
        state.phi[c] = geometry.cells[c].centroid[1] < 0.5 ? 0.6 : 0.;
      RunParameters run;
      run.gravity = {0., -9.81};
      GranularSolver<2> granular;
      granular.initialize(run, bc);
      PressureSystem<2>   system;
      QuadraticProgram<2> qp;
      qp.p_ref   = 0.6 * 2500 * 9.81;
      qp.phi_max = 0.6;
      qp.reinit(dof_handler, geometry);
      const double dt = 1e-4;

      const double t_predict = timed(comm, [&] {
        granular.predict(geometry, exchange, state, dt, system);
      });
      qp.assemble(system);

      auto active = create_solid_pressure_solver<2>(prm, "active set");
      TrilinosWrappers::MPI::Vector p(qp.rhs);
      QPResult                      cold;
      double                        t_cold = -1;
      p                                    = 0;
      if (n <= cold_max)
        t_cold = timed(comm, [&] { cold = active->solve(qp, p); });
      else
        cold = active->solve(qp, p);
      // A second step of the same bed: the warm start a run sees.
      for (unsigned int c = 0; c < geometry.cells.size(); ++c)
        if (geometry.cells[c].owned)
          state.pressure[c] = p[geometry.cells[c].dof];
      exchange.update(state.pressure);
      const double t_correct =
        timed(comm, [&] { granular.correct(geometry, exchange, dt, state); });
      granular.predict(geometry, exchange, state, dt, system);
      qp.assemble(system);
      QPResult     warm;
      const double t_warm = timed(comm, [&] { warm = active->solve(qp, p); });

      // The floor: one AMG-CG solve with A on the set where p > 0 (the
      // other rows and columns replaced by their diagonal, as the active-set
      // solver's last iteration sees it), AMG setup included.
      std::vector<bool> mask(geometry.cells.size(), false);
      {
        TrilinosWrappers::MPI::Vector ghosted(geometry.owned_dofs,
                                              geometry.relevant_dofs,
                                              comm);
        ghosted = p;
        for (unsigned int c = 0; c < geometry.cells.size(); ++c)
          mask[c] = ghosted[geometry.cells[c].dof] > 0;
      }
      TrilinosWrappers::SparseMatrix masked;
      TrilinosWrappers::MPI::Vector  x(qp.rhs), rhs(qp.rhs);
      for (unsigned int c = 0; c < geometry.cells.size(); ++c)
        if (geometry.cells[c].owned)
          rhs[geometry.cells[c].dof] =
            mask[c] ? qp.rhs[geometry.cells[c].dof] : 0.;
      rhs.compress(VectorOperation::insert);
      unsigned int cg_iterations = 0;
      const double t_poisson     = timed(comm, [&] {
        qp.assemble_masked(mask, masked);
        // Scaled to entries of order one, as the active-set solver does.
        const double scale = 1. / qp.largest_diagonal(mask);
        masked *= scale;
        rhs *= scale;
        TrilinosWrappers::PreconditionAMG                 amg;
        TrilinosWrappers::PreconditionAMG::AdditionalData data;
        data.elliptic = true;
        amg.initialize(masked, data);
        SolverControl control(5000, 1e-12 * rhs.l2_norm());
        SolverCG<TrilinosWrappers::MPI::Vector> cg(control);
        x = 0;
        cg.solve(masked, x, rhs, amg);
        cg_iterations = control.last_step();
      });

      QPResult ip;
      double   t_ipopt = -1;
      if (n <= ipopt_max)
        {
          auto ipopt = create_solid_pressure_solver<2>(prm, "ipopt");
          TrilinosWrappers::MPI::Vector q(qp.rhs);
          q       = 0;
          t_ipopt = timed(comm, [&] { ip = ipopt->solve(qp, q); });
        }
      const double mb = peak_memory_mb(comm);
      if (root)
        {
          std::printf("| %u | %.3g | %.3g (%u) | %.3g (%u) | %.2f |",
                      n * n,
                      t_predict + t_correct,
                      t_poisson,
                      cg_iterations,
                      t_warm,
                      warm.iterations,
                      t_warm / t_poisson);
          if (t_cold >= 0)
            std::printf(" %.3g (%u) |", t_cold, cold.iterations);
          else
            std::printf(" - |");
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
}
