#ifndef sable_mesh_geometry_h
#define sable_mesh_geometry_h

#include <deal.II/base/mpi.h>
#include <deal.II/base/parameter_handler.h>
#include <deal.II/base/point.h>
#include <deal.II/base/tensor.h>
#include <deal.II/distributed/tria.h>

#include <sable/core/plugin_registry.h>

#include <map>
#include <string>
#include <utility>
#include <vector>

namespace Sable
{
  /**
   * A computational domain: creates the coarse mesh, its boundary ids and its
   * manifolds. Each geometry documents the meaning of its boundary ids in its
   * help text; what happens on each id is set in "Boundary conditions".
   */
  template <int dim>
  class Geometry
  {
  public:
    virtual ~Geometry() = default;

    /** Read the entries of this geometry from its own subsection. */
    virtual void
    parse_parameters(dealii::ParameterHandler &prm) = 0;

    /** Fill @p tria with the coarse mesh (before global refinement). */
    virtual void
    create_coarse_mesh(
      dealii::parallel::distributed::Triangulation<dim> &tria) const = 0;

    /** Height of the domain along -g, in m: the length scale of p_ref. */
    virtual double
    height() const = 0;

    /** Whether a boundary is curved (cell volumes change on refinement). */
    virtual bool
    has_curved_boundary() const
    {
      return false;
    }
  };

  /** The role of a boundary id. */
  enum class BoundaryKind
  {
    /** Impermeable wall; slip or no slip, possibly moving tangentially. */
    wall,
    /** Grains leave freely, p_s = 0 on the face (an open top or an orifice). */
    open,
    /** Grains enter with a given solid fraction and velocity. */
    inflow
  };

  /**
   * What happens on each boundary id: walls (slip unless listed as no slip,
   * moving when listed as rotating or sliding), open boundaries and inflow.
   */
  template <int dim>
  class BoundaryConditions
  {
  public:
    /** Declare the entries of subsection "Boundary conditions". */
    static void
    declare_parameters(dealii::ParameterHandler &prm);

    /** Read them. */
    void
    parse_parameters(dealii::ParameterHandler &prm);

    /** The role of boundary @p id. */
    BoundaryKind
    kind(const dealii::types::boundary_id id) const;

    /** Whether wall @p id holds the grains (no slip). */
    bool
    no_slip(const dealii::types::boundary_id id) const;

    /** The Coulomb coefficient mu_w of wall @p id (0: free slip). */
    double
    wall_friction(const dealii::types::boundary_id id) const;

    /**
     * The velocity of wall @p id at @p x, in m/s (rotation about an axis, or
     * a constant sliding velocity).
     */
    dealii::Tensor<1, dim>
    wall_velocity(const dealii::types::boundary_id id,
                  const dealii::Point<dim>        &x) const;

    /** Solid fraction of the grains that enter through inflow boundaries. */
    double inflow_solid_fraction = 0;
    /** Velocity of the grains that enter, in m/s. */
    dealii::Tensor<1, dim> inflow_velocity;

    /** The inflow boundary ids. */
    const std::vector<unsigned int> &
    inflow_boundaries() const
    {
      return inflow_ids;
    }

    /** Every id named in any list, to check it exists in the mesh. */
    std::vector<unsigned int>
    named_ids() const;

    /**
     * Throws unless every sliding wall's velocity is tangential to its
     * faces, given as (boundary id, unit normal) of the faces on this rank.
     * Collective over @p comm.
     */
    void
    check_sliding_walls(
      const std::vector<std::pair<unsigned int, dealii::Tensor<1, dim>>> &faces,
      const MPI_Comm comm) const;

  private:
    std::vector<unsigned int> open_ids, inflow_ids, no_slip_ids, rotating_ids;
    std::map<unsigned int, double>                 wall_friction_coefficients;
    std::map<unsigned int, dealii::Tensor<1, dim>> sliding_velocities;
    double                                         angular_velocity = 0;
    dealii::Point<dim>                             rotation_center;
  };
} // namespace Sable

#endif
