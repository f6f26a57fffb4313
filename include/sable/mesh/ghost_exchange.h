#ifndef sable_mesh_ghost_exchange_h
#define sable_mesh_ghost_exchange_h

#include <deal.II/base/tensor.h>
#include <deal.II/lac/trilinos_vector.h>

#include <sable/mesh/finite_volume_geometry.h>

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
      this->geometry = &geometry;
      owned.reinit(geometry.owned_dofs, comm);
      ghosted.reinit(geometry.owned_dofs, geometry.relevant_dofs, comm);
    }

    /** Fill the ghost entries of @p values from their owners. */
    void
    update(std::vector<double> &values)
    {
      for (unsigned int c = 0; c < values.size(); ++c)
        if (geometry->cells[c].owned)
          owned[geometry->cells[c].dof] = values[c];
      owned.compress(dealii::VectorOperation::insert);
      ghosted = owned;
      for (unsigned int c = 0; c < values.size(); ++c)
        if (!geometry->cells[c].owned)
          values[c] = ghosted[geometry->cells[c].dof];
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
    const FiniteVolumeGeometry<dim>      *geometry = nullptr;
    dealii::TrilinosWrappers::MPI::Vector owned, ghosted;
  };
} // namespace Sable

#endif
