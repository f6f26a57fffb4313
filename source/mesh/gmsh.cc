#include <deal.II/grid/grid_in.h>

#include <sable/mesh/geometry.h>

#include <fstream>

namespace Sable
{
  using namespace dealii;

  /**
   * A mesh read from a Gmsh .msh file (format 2 or 4); the physical tags of
   * the boundary become the boundary ids. The file name is relative to the
   * working directory.
   */
  template <int dim>
  class Gmsh : public Geometry<dim>
  {
  public:
    /** Declare the entries of subsection "Gmsh". */
    static void
    declare_parameters(ParameterHandler &prm)
    {
      prm.declare_entry("Mesh file",
                        "mesh.msh",
                        Patterns::FileName(),
                        "Path of the .msh file.");
      prm.declare_entry("Height",
                        "1",
                        Patterns::Double(1e-12),
                        "Height of the domain along gravity, in m (the "
                        "length scale of the solver tolerance).");
    }

    void
    parse_parameters(ParameterHandler &prm) override
    {
      file    = prm.get("Mesh file");
      height_ = prm.get_double("Height");
    }

    void
    create_coarse_mesh(
      parallel::distributed::Triangulation<dim> &tria) const override
    {
      std::ifstream in(file);
      AssertThrow(in,
                  ExcMessage("Geometry/Gmsh/Mesh file: cannot open the mesh "
                             "file <" +
                             file + ">."));
      GridIn<dim> grid_in(tria);
      try
        {
          grid_in.read_msh(in);
        }
      catch (const std::exception &e)
        {
          AssertThrow(false,
                      ExcMessage("Geometry/Gmsh/Mesh file: cannot read <" +
                                 file + "> as a " + std::to_string(dim) +
                                 "D Gmsh mesh:\n" + e.what()));
        }
    }

    double
    height() const override
    {
      return height_;
    }

  private:
    std::string file;
    double      height_ = 1;
  };
} // namespace Sable

SABLE_REGISTER_PLUGIN(Sable::Geometry,
                      Sable::Gmsh,
                      "gmsh",
                      "mesh from a Gmsh .msh file; physical tags are the "
                      "boundary ids")
