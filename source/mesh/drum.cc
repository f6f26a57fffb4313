#include <deal.II/grid/grid_generator.h>
#include <deal.II/grid/manifold_lib.h>
#include <deal.II/grid/tria.h>

#include <sable/core/parameters.h>
#include <sable/mesh/geometry.h>

namespace Sable
{
  using namespace dealii;

  /**
   * A drum: a disc of radius R centred at the origin in 2D, a cylinder of
   * length L along z in 3D, with the curved wall on a spherical (2D) or
   * cylindrical (3D) manifold so that refinement follows the circle.
   * Boundary ids: 0 the curved wall; in 3D 1 the end at z = 0, 2 at z = L.
   */
  template <int dim>
  class Drum : public Geometry<dim>
  {
  public:
    /** Declare the entries of subsection "Drum". */
    static void
    declare_parameters(ParameterHandler &prm)
    {
      prm.declare_entry("Radius",
                        "0.1",
                        Patterns::Double(1e-12),
                        "Drum radius R, in m.");
      prm.declare_entry("Length",
                        "0.05",
                        Patterns::Double(1e-12),
                        "Drum length along z (3D only), in m.");
      prm.declare_entry("Axial subdivisions",
                        "2",
                        Patterns::Integer(1),
                        "Coarse cell layers along z (3D only).");
    }

    void
    parse_parameters(ParameterHandler &prm) override
    {
      radius = prm.get_double("Radius");
      length = prm.get_double("Length");
      layers = prm.get_integer("Axial subdivisions");
    }

    void
    create_coarse_mesh(
      parallel::distributed::Triangulation<dim> &tria) const override
    {
      if constexpr (dim == 2)
        {
          GridGenerator::hyper_ball(tria, Point<2>(), radius);
        }
      else
        {
          Triangulation<2> disc;
          GridGenerator::hyper_ball(disc, Point<2>(), radius);
          GridGenerator::extrude_triangulation(disc, layers + 1, length, tria);
          tria.set_all_manifold_ids(numbers::flat_manifold_id);
          for (const auto &cell : tria.active_cell_iterators())
            for (const auto f : cell->face_indices())
              if (cell->face(f)->at_boundary())
                {
                  const Point<dim> c = cell->face(f)->center();
                  if (std::abs(c[2]) < 1e-10 * length)
                    cell->face(f)->set_boundary_id(1);
                  else if (std::abs(c[2] - length) < 1e-10 * length)
                    cell->face(f)->set_boundary_id(2);
                  else
                    {
                      cell->face(f)->set_boundary_id(0);
                      cell->face(f)->set_manifold_id(0);
                    }
                }
          tria.set_manifold(0, CylindricalManifold<3>(2));
        }
    }

    double
    height() const override
    {
      return 2 * radius;
    }

    bool
    has_curved_boundary() const override
    {
      return true;
    }

  private:
    double       radius = 0.1, length = 0.05;
    unsigned int layers = 2;
  };
} // namespace Sable

SABLE_REGISTER_PLUGIN(Sable::Geometry,
                      Sable::Drum,
                      "drum",
                      "disc (2D) or cylinder along z (3D) with a curved wall; "
                      "boundary id 0 the curved wall, in 3D 1 and 2 the ends")
