#include <deal.II/grid/grid_generator.h>

#include <sable/core/parameters.h>
#include <sable/mesh/geometry.h>

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>

namespace Sable
{
  using namespace dealii;

  /**
   * A flat-bottomed silo: a rectangle (2D, a slot orifice) or a box (3D, a
   * square orifice) of width W and height H, centred at x = 0 (and z = 0 in
   * 3D... the vertical axis is the last one). Boundary ids: 0 the side walls,
   * 1 the floor, 2 the orifice in the middle of the floor, 3 the top. The
   * orifice is made of the coarse floor faces that lie within half its width
   * of the axis; a width that is not a whole number of them is refused.
   */
  template <int dim>
  class Silo : public Geometry<dim>
  {
  public:
    /** Declare the entries of subsection "Silo". */
    static void
    declare_parameters(ParameterHandler &prm)
    {
      prm.declare_entry("Width",
                        "0.2",
                        Patterns::Double(1e-12),
                        "Silo width W (and depth in 3D), in m.");
      prm.declare_entry("Height",
                        "0.4",
                        Patterns::Double(1e-12),
                        "Silo height H, in m.");
      prm.declare_entry("Orifice width",
                        "0.04",
                        Patterns::Double(0.),
                        "Width of the orifice in the middle of the floor, in "
                        "m: a whole number of coarse floor cells (Width / "
                        "Horizontal subdivisions) centred on the axis, so an "
                        "even number of them when the subdivisions are even "
                        "(a width that is not is refused, not rounded).");
      prm.declare_entry("Horizontal subdivisions",
                        "10",
                        Patterns::Integer(1),
                        "Coarse cells across the width.");
      prm.declare_entry("Vertical subdivisions",
                        "20",
                        Patterns::Integer(1),
                        "Coarse cells along the height.");
    }

    void
    parse_parameters(ParameterHandler &prm) override
    {
      width   = prm.get_double("Width");
      height_ = prm.get_double("Height");
      orifice = prm.get_double("Orifice width");
      nx      = prm.get_integer("Horizontal subdivisions");
      ny      = prm.get_integer("Vertical subdivisions");
      AssertThrow(orifice < width,
                  ExcMessage("Geometry/Silo: the orifice width must be "
                             "smaller than the width."));
    }

    void
    create_coarse_mesh(
      parallel::distributed::Triangulation<dim> &tria) const override
    {
      std::vector<unsigned int> reps(dim, nx);
      reps[dim - 1] = ny;
      Point<dim> lo, hi;
      for (unsigned int d = 0; d + 1 < dim; ++d)
        {
          lo[d] = -width / 2;
          hi[d] = width / 2;
        }
      hi[dim - 1] = height_;
      GridGenerator::subdivided_hyper_rectangle(tria, reps, lo, hi);
      // A floor face belongs to the orifice when it lies within W/2 of the
      // axis; the orifice is then a whole number of floor faces, and a W
      // that is not one is refused rather than rounded.
      const double h    = width / nx;
      double       open = 0;
      for (const auto &cell : tria.active_cell_iterators())
        for (const auto f : cell->face_indices())
          if (cell->face(f)->at_boundary())
            {
              const Point<dim>   c   = cell->face(f)->center();
              const double       tol = 1e-10 * height_;
              types::boundary_id id  = 0;
              if (std::abs(c[dim - 1]) < tol)
                {
                  bool inside = true;
                  for (unsigned int d = 0; d + 1 < dim; ++d)
                    inside = inside &&
                             std::abs(c[d]) + h / 2 <= orifice / 2 + 1e-6 * h;
                  id = inside ? 2 : 1;
                  if (inside)
                    open += cell->face(f)->measure();
                }
              else if (std::abs(c[dim - 1] - height_) < tol)
                id = 3;
              cell->face(f)->set_boundary_id(id);
            }
      const double wanted = std::pow(orifice, dim - 1);
      if (std::abs(open - wanted) > 1e-5 * wanted)
        {
          // The widths that fit: even multiples of h when the axis is a
          // line of vertices (nx even), odd ones otherwise.
          const double step  = 2 * h;
          const double first = nx % 2 == 0 ? step : h;
          const double below =
            std::max(first,
                     first + step * std::floor((orifice - first) / step));
          std::ostringstream message;
          message << std::setprecision(10)
                  << "Geometry/Silo: an orifice of width " << orifice
                  << " m is not a whole number of floor cells centred on the "
                     "axis (the coarse floor cells are "
                  << h << " m wide); use for example " << below;
          if (below + step < width)
            message << " or " << below + step;
          message << " m.";
          AssertThrow(false, ExcMessage(message.str()));
        }
    }

    double
    height() const override
    {
      return height_;
    }

  private:
    double       width = 0.2, height_ = 0.4, orifice = 0.04;
    unsigned int nx = 10, ny = 20;
  };
} // namespace Sable

SABLE_REGISTER_PLUGIN(Sable::Geometry,
                      Sable::Silo,
                      "silo",
                      "flat-bottomed silo with an orifice; boundary ids 0 "
                      "sides, 1 floor, 2 orifice, 3 top")
