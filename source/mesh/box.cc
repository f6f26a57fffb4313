#include <deal.II/grid/grid_generator.h>
#include <deal.II/grid/grid_tools.h>

#include <sable/core/parameters.h>
#include <sable/mesh/geometry.h>

#include <cmath>

namespace Sable
{
  using namespace dealii;

  /**
   * A rectangle or box [0,L_x] x [0,L_y] (x [0,L_z]) with n_x x n_y (x n_z)
   * coarse cells. Boundary ids: 0 x-min, 1 x-max, 2 y-min, 3 y-max, 4 z-min,
   * 5 z-max. The interior vertices may be moved randomly (a distorted mesh for
   * the consistency tests); the pattern is a fixed function of the position,
   * so it is the same on every rank and every run.
   */
  template <int dim>
  class Box : public Geometry<dim>
  {
  public:
    /** Declare the entries of subsection "Box". */
    static void
    declare_parameters(ParameterHandler &prm)
    {
      prm.declare_entry("Extents",
                        "1,1,1",
                        Patterns::List(Patterns::Double(1e-12), 2, 3),
                        "Side lengths L_x, L_y(, L_z) in m; in 2D the third "
                        "is ignored.");
      prm.declare_entry("Subdivisions",
                        "8,8,8",
                        Patterns::List(Patterns::Integer(1), 2, 3),
                        "Coarse cells along each axis.");
      prm.declare_entry("Periodic axes",
                        "",
                        Patterns::List(Patterns::Integer(0, 2)),
                        "Axes along which the box is periodic (0: x, 1: y, "
                        "2: z); their boundary ids are then not boundaries. "
                        "An infinite layer on a slope is periodic along 0.");
      prm.declare_entry("Random distortion",
                        "0",
                        Patterns::Double(0., 0.4),
                        "Move each interior coarse vertex by up to this "
                        "fraction of the coarse cell size in every "
                        "direction (dimensionless, 0: a uniform mesh).");
    }

    void
    parse_parameters(ParameterHandler &prm) override
    {
      const auto e = Utilities::split_string_list(prm.get("Extents"));
      const auto n = Utilities::split_string_list(prm.get("Subdivisions"));
      AssertThrow(e.size() >= dim && n.size() >= dim,
                  ExcMessage("Geometry/Box: Extents and Subdivisions need " +
                             std::to_string(dim) + " values."));
      for (unsigned int d = 0; d < dim; ++d)
        {
          extent[d]       = Utilities::string_to_double(e[d]);
          subdivisions[d] = Utilities::string_to_int(n[d]);
        }
      distortion = prm.get_double("Random distortion");
      periodic =
        parse_ids(prm.get("Periodic axes"), "Geometry/Box/Periodic axes");
      for (const unsigned int axis : periodic)
        AssertThrow(axis < dim,
                    ExcMessage("Geometry/Box/Periodic axes: axis " +
                               std::to_string(axis) + " does not exist in " +
                               std::to_string(dim) + "D."));
      AssertThrow(periodic.empty() || distortion == 0,
                  ExcMessage("Geometry/Box: a periodic box cannot be "
                             "distorted."));
    }

    void
    create_coarse_mesh(
      parallel::distributed::Triangulation<dim> &tria) const override
    {
      std::vector<unsigned int> reps(subdivisions.begin(),
                                     subdivisions.begin() + dim);
      GridGenerator::subdivided_hyper_rectangle(
        tria, reps, Point<dim>(), extent, /*colorize=*/true);
      if (distortion > 0)
        {
          Tensor<1, dim> h;
          for (unsigned int d = 0; d < dim; ++d)
            h[d] = extent[d] / subdivisions[d];
          const Point<dim> top = extent;
          GridTools::transform(
            [&](const Point<dim> &x) {
              for (unsigned int d = 0; d < dim; ++d)
                if (std::abs(x[d]) < 1e-10 * h[d] ||
                    std::abs(x[d] - top[d]) < 1e-10 * h[d])
                  return x;
              Point<dim> y = x;
              for (unsigned int d = 0; d < dim; ++d)
                {
                  // A fixed hash of the position: the same on every rank.
                  const double s =
                    std::sin(
                      12.9898 * x[0] / h[0] + 78.233 * x[1] / h[1] +
                      (dim == 3 ? 37.719 * x[dim - 1] / h[dim - 1] : 0.) +
                      17.0 * d) *
                    43758.5453;
                  const double r = 2. * (s - std::floor(s)) - 1.;
                  y[d] += distortion * h[d] * r;
                }
              return y;
            },
            tria);
        }
      std::vector<GridTools::PeriodicFacePair<
        typename parallel::distributed::Triangulation<dim>::cell_iterator>>
        pairs;
      for (const unsigned int axis : periodic)
        GridTools::collect_periodic_faces(
          tria, 2 * axis, 2 * axis + 1, axis, pairs);
      if (!pairs.empty())
        tria.add_periodicity(pairs);
    }

    double
    height() const override
    {
      return extent[dim - 1];
    }

  private:
    Point<dim>                  extent;
    std::array<unsigned int, 3> subdivisions{{8, 8, 8}};
    double                      distortion = 0;
    std::vector<unsigned int>   periodic;
  };
} // namespace Sable

SABLE_REGISTER_PLUGIN(Sable::Geometry,
                      Sable::Box,
                      "box",
                      "rectangle or box; boundary ids 0/1 x-min/x-max, "
                      "2/3 y-min/y-max, 4/5 z-min/z-max")
