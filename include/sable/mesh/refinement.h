#ifndef sable_mesh_refinement_h
#define sable_mesh_refinement_h

#include <deal.II/base/parameter_handler.h>
#include <deal.II/distributed/tria.h>
#include <deal.II/lac/vector.h>

#include <sable/core/parameters.h>
#include <sable/core/plugin_registry.h>
#include <sable/core/state.h>
#include <sable/mesh/finite_volume_geometry.h>

#include <boost/signals2/connection.hpp>
#include <functional>
#include <memory>
#include <vector>

namespace Sable
{
  /**
   * A refinement indicator: for every owned cell a dimensionless number;
   * cells above the refinement threshold are refined, cells below the
   * coarsening threshold coarsened (the largest over all chosen criteria
   * counts).
   */
  template <int dim>
  class RefinementCriterion
  {
  public:
    virtual ~RefinementCriterion() = default;

    /** Read the entries of this criterion. */
    virtual void
    parse_parameters(dealii::ParameterHandler &prm) = 0;

    /** Indicator per local cell of @p geometry (owned entries used). */
    virtual std::vector<double>
    indicator(const FiniteVolumeGeometry<dim> &geometry,
              const State<dim>                &state,
              const RunParameters             &run,
              const double                     p_ref) const = 0;
  };

  /**
   * Adaptive refinement every N steps between a minimum and a maximum level,
   * with a transfer that conserves the solid volume and keeps
   * phi_s <= phi_max: children inherit the parent's phi_s, a coarsened
   * parent gets the volume-weighted mean of its children. Where a curved
   * boundary changes the cell volumes the difference is reported as the drift
   * and put back into the partly filled cells, in proportion to their room.
   */
  template <int dim>
  class AdaptiveRefinement
  {
  public:
    /** Declare "Mesh refinement" with every criterion. */
    static void
    declare_parameters(dealii::ParameterHandler &prm);

    /** Read them. */
    void
    parse_parameters(dealii::ParameterHandler &prm);

    /** Flag cells from the criteria; returns whether any flag is set. */
    bool
    mark(dealii::parallel::distributed::Triangulation<dim> &tria,
         const FiniteVolumeGeometry<dim>                   &geometry,
         const State<dim>                                  &state,
         const RunParameters                               &run,
         const double                                       p_ref) const;

    /**
     * Refine and coarsen the flagged cells, carrying @p state across, and
     * the cell fields of @p carried (a child takes its parent's value, a
     * coarsened cell the volume mean of its children's; resized to the new
     * cells, owned entries set). @p rebuild sets up the DoFHandler,
     * geometry and exchange for the new mesh. @p attach is called just
     * before the mesh changes, for other fields (the fluid's) to attach
     * their own transfer. Returns the relative solid-volume drift before
     * the correction.
     */
    double
    execute(dealii::parallel::distributed::Triangulation<dim> &tria,
            const FiniteVolumeGeometry<dim>                   &geometry,
            State<dim>                                        &state,
            const RunParameters                               &run,
            const std::function<void()>                       &rebuild,
            const std::function<void(State<dim> &)>           &exchange,
            const std::function<void()>                       &attach = {},
            const std::vector<std::vector<double> *> &carried = {}) const;

    /**
     * Weigh the partition between MPI ranks by content: from now on every
     * repartition of @p tria (at each refinement, or repartition()) counts a
     * cell that held grains at the last record_grains() as
     * "Grain cell weight" empty cells, so that each rank gets its share of
     * the grains (the work), not only of the cells.
     */
    void
    attach_partition_weights(
      dealii::parallel::distributed::Triangulation<dim> &tria);

    /** Note which owned cells hold grains, for the next repartition. */
    void
    record_grains(const FiniteVolumeGeometry<dim> &geometry,
                  const State<dim>                &state);

    /** A cell with grains weighs this many empty cells in the partition. */
    unsigned int grain_cell_weight = 10;

    unsigned int initial_global_refinement   = 0;
    unsigned int initial_adaptive_refinement = 0;
    unsigned int frequency                   = 0;
    unsigned int min_level = 0, max_level = 0;

  private:
    /** Per active cell index: whether it held grains at record_grains(). */
    std::vector<char>                  grains;
    boost::signals2::scoped_connection weight_connection;
    double refine_threshold = 0.05, coarsen_threshold = 0.01;
    std::vector<std::unique_ptr<RefinementCriterion<dim>>> criteria;
  };
} // namespace Sable

#endif
