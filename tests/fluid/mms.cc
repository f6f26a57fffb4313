// Verification of the porosity-weighted Navier-Stokes solver with a
// manufactured solution and a non-uniform porosity. On the unit square,
//   phi = 0.7 + 0.2 sin(pi x) sin(pi y)                 (0.5 to 0.9),
//   v   = (sin(pi x) cos(pi y), -cos(pi x) sin(pi y)),
//   p   = cos(pi x) cos(pi y),
// with rho_f = 1, mu_f = 0.1 (Re ~ 10), steady. The body force and the mass
// source s = div(phi v) = grad(phi).v are what these fields need:
//   f = rho phi (v.grad) v - div(phi tau) + phi grad p,
//   div(phi tau) = tau grad(phi) + phi mu Laplace(v)   (div v = 0).
// Taylor-Hood Q2-Q1 converges with order 3 in the L2 velocity error, 2 in
// its H1 seminorm and 2 in the L2 pressure error. The test asserts observed
// orders of at least 2.8, 1.8 and 1.8 between the last two of three uniform
// meshes (8^2, 16^2, 32^2), and that a mesh with hanging nodes (16^2 with
// the left half refined once more) lands between the 16^2 and 32^2 errors.
#include <deal.II/base/function.h>
#include <deal.II/base/mpi.h>
#include <deal.II/base/parameter_handler.h>
#include <deal.II/distributed/tria.h>
#include <deal.II/grid/grid_generator.h>

#include <sable/fluid/fluid_solver.h>

#include <cmath>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <sstream>

using namespace dealii;

namespace
{
  const double pi = M_PI, rho = 1., mu = 0.1;

  double
  porosity(const Point<2> &x)
  {
    return 0.7 + 0.2 * std::sin(pi * x[0]) * std::sin(pi * x[1]);
  }

  Tensor<1, 2>
  porosity_gradient(const Point<2> &x)
  {
    return Tensor<1, 2>({0.2 * pi * std::cos(pi * x[0]) * std::sin(pi * x[1]),
                         0.2 * pi * std::sin(pi * x[0]) * std::cos(pi * x[1])});
  }

  Tensor<1, 2>
  velocity(const Point<2> &x)
  {
    return Tensor<1, 2>({std::sin(pi * x[0]) * std::cos(pi * x[1]),
                         -std::cos(pi * x[0]) * std::sin(pi * x[1])});
  }

  class Exact : public Function<2>
  {
  public:
    Exact()
      : Function<2>(3)
    {}
    void
    vector_value(const Point<2> &x, Vector<double> &v) const override
    {
      const auto u = velocity(x);
      v[0]         = u[0];
      v[1]         = u[1];
      v[2]         = std::cos(pi * x[0]) * std::cos(pi * x[1]);
    }
    double
    value(const Point<2> &x, const unsigned int c) const override
    {
      Vector<double> v(3);
      vector_value(x, v);
      return v[c];
    }
    void
    vector_gradient(const Point<2>            &x,
                    std::vector<Tensor<1, 2>> &g) const override
    {
      const double C = std::cos(pi * x[0]) * std::cos(pi * x[1]);
      const double S = std::sin(pi * x[0]) * std::sin(pi * x[1]);
      g[0]           = Tensor<1, 2>({pi * C, -pi * S});
      g[1]           = Tensor<1, 2>({pi * S, -pi * C});
      g[2] = Tensor<1, 2>({-pi * std::sin(pi * x[0]) * std::cos(pi * x[1]),
                           -pi * std::cos(pi * x[0]) * std::sin(pi * x[1])});
    }
  };

  class Porosity : public Function<2>
  {
  public:
    double
    value(const Point<2> &x, const unsigned int) const override
    {
      return porosity(x);
    }
  };

  class Source : public Function<2>
  {
  public:
    double
    value(const Point<2> &x, const unsigned int) const override
    {
      return porosity_gradient(x) * velocity(x);
    }
  };

  class Force : public Function<2>
  {
  public:
    Force()
      : Function<2>(2)
    {}
    void
    vector_value(const Point<2> &x, Vector<double> &f) const override
    {
      const double sx = std::sin(pi * x[0]), cx = std::cos(pi * x[0]);
      const double sy = std::sin(pi * x[1]), cy = std::cos(pi * x[1]);
      const double phi  = porosity(x);
      const auto   gphi = porosity_gradient(x);
      const double C    = cx * cy;
      // (v.grad) v, tau grad(phi), mu Laplace(v), grad p.
      const Tensor<1, 2> advection({pi * sx * cx, pi * sy * cy});
      const Tensor<1, 2> tau_gphi(
        {mu * 2 * pi * C * gphi[0], -mu * 2 * pi * C * gphi[1]});
      const Tensor<1, 2> laplace = -2 * pi * pi * velocity(x);
      const Tensor<1, 2> grad_p({-pi * sx * cy, -pi * cx * sy});
      const Tensor<1, 2> total =
        rho * phi * advection - (tau_gphi + phi * mu * laplace) + phi * grad_p;
      f[0] = total[0];
      f[1] = total[1];
    }
  };

  class BoundaryVelocity : public Function<2>
  {
  public:
    BoundaryVelocity()
      : Function<2>(2)
    {}
    double
    value(const Point<2> &x, const unsigned int c) const override
    {
      return velocity(x)[c];
    }
  };

  /** Errors (velocity L2, pressure L2, velocity H1) and the cell count. */
  std::pair<std::vector<double>, unsigned int>
  run(const unsigned int level, const bool hanging)
  {
    parallel::distributed::Triangulation<2> tria(MPI_COMM_WORLD);
    GridGenerator::hyper_cube(tria, 0, 1);
    tria.refine_global(level);
    if (hanging)
      {
        for (const auto &cell : tria.active_cell_iterators())
          if (cell->is_locally_owned() && cell->center()[0] < 0.5)
            cell->set_refine_flag();
        tria.execute_coarsening_and_refinement();
      }

    ParameterHandler prm;
    Sable::FluidSolver<2>::declare_parameters(prm);
    prm.parse_input_from_string("subsection Fluid\n"
                                "  set Enabled = true\n"
                                "  set Linear solver tolerance = 1e-10\n"
                                "  set Maximum linear iterations = 5000\n"
                                "end\n");
    Sable::RunParameters run;
    run.fluid_density   = rho;
    run.fluid_viscosity = mu;
    Sable::FluidSolver<2> fluid;
    fluid.parse_parameters(prm, run);
    Sable::BoundaryConditions<2> bc;
    fluid.setup(tria, bc);

    const Porosity                  phi;
    const Source                    source;
    const Force                     force;
    const BoundaryVelocity          boundary;
    Sable::FluidVerificationData<2> ver;
    ver.porosity          = &phi;
    ver.body_force        = &force;
    ver.mass_source       = &source;
    ver.boundary_velocity = &boundary;
    Sable::FluidCellData<2> data;
    data.reinit(tria.n_active_cells());
    const auto result = fluid.solve(0., 0., data, ver);
    AssertThrow(result.converged, ExcMessage("MMS: " + result.note));
    return {fluid.errors(Exact()), tria.n_global_active_cells()};
  }
} // namespace

int
main(int argc, char **argv)
{
  Utilities::MPI::MPI_InitFinalize mpi(argc, argv, 1);
  const bool root = Utilities::MPI::this_mpi_process(MPI_COMM_WORLD) == 0;
  std::ostringstream out;
  out << std::setprecision(6);
  std::vector<std::vector<double>> e;
  const char  *names[]    = {"velocity L2", "pressure L2", "velocity H1"};
  const double expected[] = {3, 2, 2}, least[] = {2.8, 1.8, 1.8};
  bool         ok = true;
  for (unsigned int level = 3; level <= 5; ++level)
    {
      const auto [err, cells] = run(level, false);
      e.push_back(err);
      out << "cells " << cells << ": velocity L2 " << err[0] << ", pressure L2 "
          << err[1] << ", velocity H1 " << err[2] << '\n';
    }
  for (unsigned int k = 0; k < 3; ++k)
    {
      const double order = std::log2(e[1][k] / e[2][k]);
      out << names[k] << " order " << std::setprecision(3) << order
          << " (expected " << expected[k] << ", at least " << least[k] << ")\n"
          << std::setprecision(6);
      ok = ok && order >= least[k];
    }
  const auto [hang, cells] = run(4, true);
  out << "hanging nodes, cells " << cells << ": velocity L2 " << hang[0]
      << ", pressure L2 " << hang[1] << ", velocity H1 " << hang[2] << '\n';
  for (unsigned int k = 0; k < 3; ++k)
    {
      const bool between = hang[k] < e[1][k] && hang[k] > e[2][k];
      out << names[k] << " with hanging nodes between 16^2 and 32^2: "
          << (between ? "yes" : "NO") << '\n';
      ok = ok && between;
    }
  if (root)
    {
      std::cout << out.str();
      std::ofstream("output") << out.str();
    }
  if (!ok)
    {
      if (root)
        std::cerr << "MMS: an order or the hanging-node errors are outside "
                     "their bounds (see above)."
                  << std::endl;
      return 1;
    }
  return 0;
}
