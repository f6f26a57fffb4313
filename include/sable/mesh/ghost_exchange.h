#ifndef sable_mesh_ghost_exchange_h
#define sable_mesh_ghost_exchange_h

#include <deal.II/base/tensor.h>
#include <deal.II/lac/trilinos_vector.h>

#include <sable/mesh/finite_volume_geometry.h>

#include <Epetra_Import.h>

#include <memory>
#include <vector>

namespace Sable
{
  /**
   * Copies owned cell values into the ghost entries of the other ranks,
   * through a Trilinos vector on the DG0 numbering.
   */
  template <int dim>
  class GhostExchange
  {
  public:
    /** Set up for the current mesh. */
    void
    reinit(const FiniteVolumeGeometry<dim> &geometry, const MPI_Comm comm)
    {
      owned.reinit(geometry.owned_dofs, comm);
      ghosted.reinit(geometry.owned_dofs, geometry.relevant_dofs, comm);
      // The import plan, made once: an assignment of the owned vector to the
      // ghosted one builds a new plan (a collective set-up) every time.
      importer = std::make_unique<Epetra_Import>(
        ghosted.trilinos_vector().Map(), owned.trilinos_vector().Map());
      // Local positions, found once: the copies below run every step over
      // every cell, and a lookup of the global index per entry cost as much
      // as the exchange itself.
      owned_cell.clear();
      owned_position.clear();
      ghost_cell.clear();
      ghost_position.clear();
      const Epetra_BlockMap &ghost_map = ghosted.trilinos_vector().Map();
      for (unsigned int c = 0; c < geometry.cells.size(); ++c)
        if (geometry.cells[c].owned)
          {
            owned_cell.push_back(c);
            owned_position.push_back(geometry.cells[c].position);
          }
        else
          {
            ghost_cell.push_back(c);
            ghost_position.push_back(ghost_map.LID(
              static_cast<dealii::TrilinosWrappers::types::int_type>(
                geometry.cells[c].dof)));
            AssertThrow(ghost_position.back() >= 0,
                        dealii::ExcMessage(
                          "GhostExchange: a ghost cell's entry is not among "
                          "the relevant entries of this rank"));
          }
    }

    /** Fill the ghost entries of @p values from their owners. */
    void
    update(std::vector<double> &values)
    {
      Assert(values.size() == owned_cell.size() + ghost_cell.size(),
             dealii::ExcDimensionMismatch(values.size(),
                                          owned_cell.size() +
                                            ghost_cell.size()));
      double *const out = owned.begin();
      for (std::size_t k = 0; k < owned_cell.size(); ++k)
        out[owned_position[k]] = values[owned_cell[k]];
      const int ierr = ghosted.trilinos_vector().Import(
        owned.trilinos_vector(), *importer, Insert);
      AssertThrow(ierr == 0, dealii::ExcTrilinosError(ierr));
      const double *const in = ghosted.trilinos_vector()[0];
      for (std::size_t k = 0; k < ghost_cell.size(); ++k)
        values[ghost_cell[k]] = in[ghost_position[k]];
    }

    /** The same for every component of a vector field. */
    void
    update(std::vector<dealii::Tensor<1, dim>> &values)
    {
      std::vector<double> component(values.size());
      for (unsigned int d = 0; d < dim; ++d)
        {
          for (unsigned int c = 0; c < values.size(); ++c)
            component[c] = values[c][d];
          update(component);
          for (unsigned int c = 0; c < values.size(); ++c)
            values[c][d] = component[c];
        }
    }

  private:
    dealii::TrilinosWrappers::MPI::Vector owned, ghosted;
    std::unique_ptr<Epetra_Import>        importer;
    /** The owned and the ghost cells, and their entries in owned's local
     * storage and in ghosted's (owned and ghost entries). */
    std::vector<unsigned int> owned_cell, ghost_cell;
    std::vector<int>          owned_position, ghost_position;
  };
} // namespace Sable

#endif
