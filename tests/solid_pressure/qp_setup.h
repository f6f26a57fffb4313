// A QP from one granular predictor step on a mesh with hanging nodes (a box
// refined around a disc) or on the drum's disc, with a fixed pseudo-random
// state: the shared set-up of the solid-pressure tests.
#ifndef sable_tests_qp_setup_h
#define sable_tests_qp_setup_h

#include <deal.II/base/mpi.h>
#include <deal.II/distributed/tria.h>
#include <deal.II/dofs/dof_handler.h>
#include <deal.II/fe/fe_dgq.h>
#include <deal.II/grid/grid_generator.h>

#include <sable/granular/granular_solver.h>
#include <sable/mesh/finite_volume_geometry.h>
#include <sable/mesh/ghost_exchange.h>
#include <sable/solid_pressure/qp.h>

#include <cmath>
#include <fstream>
#include <sstream>

namespace SableTest
{
  using namespace dealii;
  using namespace Sable;

  /** A pseudo-random number in [0,1) from a point: the same on every rank. */
  inline double
  hash(const Point<2> &x, const double seed)
  {
    const double s =
      std::sin(12.9898 * x[0] * 97.1 + 78.233 * x[1] * 53.3 + seed) *
      43758.5453;
    return s - std::floor(s);
  }

  /** Everything one QP needs. */
  struct QPCase
  {
    QPCase(const bool disc, const bool compressed)
      : tria(MPI_COMM_WORLD)
      , fe(0)
      , dof_handler(tria)
    {
      if (disc)
        {
          GridGenerator::hyper_ball(tria, Point<2>(), 0.1);
          tria.refine_global(3);
        }
      else
        {
          GridGenerator::subdivided_hyper_rectangle(
            tria, {8, 8}, Point<2>(), Point<2>(1, 1), true);
          tria.refine_global(1);
          // Refine twice around a disc: hanging faces on every side.
          for (unsigned int r = 0; r < 2; ++r)
            {
              for (const auto &cell : tria.active_cell_iterators())
                if (cell->is_locally_owned() &&
                    cell->center().distance(Point<2>(0.4, 0.35)) < 0.22)
                  cell->set_refine_flag();
              tria.execute_coarsening_and_refinement();
            }
        }
      dof_handler.distribute_dofs(fe);
      geometry.reinit(dof_handler, bc);
      exchange.reinit(geometry, MPI_COMM_WORLD);
      state.resize(geometry.cells.size());
      const double ymid = disc ? 0.0 : 0.5;
      for (unsigned int c = 0; c < geometry.cells.size(); ++c)
        {
          const auto &x = geometry.cells[c].centroid;
          if (compressed)
            {
              // A packed lower part moving down onto the floor.
              state.phi[c] = x[1] < ymid ? 0.6 : 0.6 * hash(x, 1.) * 0.5;
              state.velocity[c][1] = -0.5;
            }
          else
            {
              state.phi[c]         = 0.6 * hash(x, 1.);
              state.velocity[c][0] = hash(x, 2.) - 0.5;
              state.velocity[c][1] = hash(x, 3.) - 0.5;
            }
        }
      run.gravity = {0., -9.81};
      granular.initialize(run, bc);
      granular.predict(geometry, exchange, state, 1e-3, system);
      qp.p_ref   = 0.6 * 2500 * 9.81 * (disc ? 0.2 : 1.);
      qp.phi_max = 0.6;
      qp.reinit(dof_handler, geometry);
      qp.assemble(system);
    }

    /** Number of interior faces on this rank between cells of two levels. */
    unsigned int
    hanging_faces() const
    {
      unsigned int n = 0;
      for (const auto &f : geometry.interior_faces)
        n += geometry.cells[f.a].iterator->level() !=
             geometry.cells[f.b].iterator->level();
      return Utilities::MPI::sum(n, MPI_COMM_WORLD);
    }

    parallel::distributed::Triangulation<2> tria;
    FE_DGQ<2>                               fe;
    DoFHandler<2>                           dof_handler;
    BoundaryConditions<2>                   bc;
    FiniteVolumeGeometry<2>                 geometry;
    GhostExchange<2>                        exchange;
    State<2>                                state;
    RunParameters                           run;
    GranularSolver<2>                       granular;
    PressureSystem<2>                       system;
    QuadraticProgram<2>                     qp;
  };
  /**
   * Run check(disc, out) on the box with hanging nodes and on the disc and
   * write what it reports to the file 'output' (rank 0).
   */
  template <class Check>
  int
  run_on_both_meshes(int argc, char **argv, Check check)
  {
    Utilities::MPI::MPI_InitFinalize mpi(argc, argv, 1);
    std::ostringstream               out;
    check(false, out);
    check(true, out);
    if (Utilities::MPI::this_mpi_process(MPI_COMM_WORLD) == 0)
      std::ofstream("output") << out.str();
    return 0;
  }
} // namespace SableTest

#endif
