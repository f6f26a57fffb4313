#include <deal.II/base/mpi.h>
#include <deal.II/dofs/dof_tools.h>

#include <sable/solid_pressure/qp.h>

namespace Sable
{
  using namespace dealii;

  template <int dim>
  void
  QuadraticProgram<dim>::reinit(const DoFHandler<dim>           &dof_handler,
                                const FiniteVolumeGeometry<dim> &geometry_)
  {
    geometry = &geometry_;
    ++generation;
    communicator = dof_handler.get_communicator();
    // The couplings are exactly the faces (also across hanging faces).
    geometry->make_sparsity(sparsity);
    matrix.reinit(sparsity);
    rhs.reinit(geometry->owned_dofs, communicator);
    volume_scale.reinit(geometry->owned_dofs, communicator);
    diagonal.reinit(geometry->owned_dofs, communicator);
  }

  template <int dim>
  void
  QuadraticProgram<dim>::fill(const std::vector<bool>        *mask,
                              TrilinosWrappers::SparseMatrix &m) const
  {
    const auto &cells = geometry->cells;
    m                 = 0;
    auto free = [&](const unsigned int c) { return !mask || (*mask)[c]; };

    std::vector<double> diag(cells.size(), 0.);
    for (unsigned int i = 0; i < geometry->interior_faces.size(); ++i)
      {
        const auto  &f = geometry->interior_faces[i];
        const double T = system->interior_transmissibility[i];
        if (T == 0)
          continue;
        diag[f.a] += T;
        diag[f.b] += T;
        if (!free(f.a) || !free(f.b))
          continue;
        if (cells[f.a].owned)
          m.add(cells[f.a].dof, cells[f.b].dof, -T);
        if (cells[f.b].owned)
          m.add(cells[f.b].dof, cells[f.a].dof, -T);
      }
    for (unsigned int j = 0; j < geometry->boundary_faces.size(); ++j)
      diag[geometry->boundary_faces[j].a] +=
        system->boundary_transmissibility[j];

    for (unsigned int c = 0; c < cells.size(); ++c)
      if (cells[c].owned)
        m.add(cells[c].dof,
              cells[c].dof,
              // An isolated empty cell has no coupling: a diagonal of the
              // right scale makes p = 0 its unique answer.
              diag[c] > 0 ? diag[c] : cells[c].volume / p_ref);
    m.compress(VectorOperation::add);
  }

  template <int dim>
  double
  QuadraticProgram<dim>::largest_diagonal(const std::vector<bool> &mask) const
  {
    double largest = 0;
    for (unsigned int c = 0; c < geometry->cells.size(); ++c)
      if (geometry->cells[c].owned && mask[c])
        largest =
          std::max(largest,
                   static_cast<double>(diagonal[geometry->cells[c].dof]));
    return Utilities::MPI::max(largest, communicator);
  }

  template <int dim>
  void
  QuadraticProgram<dim>::assemble(const PressureSystem<dim> &system_)
  {
    system = &system_;
    fill(nullptr, matrix);
    for (const auto &c : geometry->cells)
      if (c.owned)
        {
          rhs[c.dof]          = system->rhs[&c - geometry->cells.data()];
          volume_scale[c.dof] = c.volume * phi_max;
          diagonal[c.dof]     = matrix.diag_element(c.dof);
        }
    rhs.compress(VectorOperation::insert);
    volume_scale.compress(VectorOperation::insert);
    diagonal.compress(VectorOperation::insert);
  }

  template <int dim>
  void
  QuadraticProgram<dim>::assemble_masked(
    const std::vector<bool>        &mask,
    TrilinosWrappers::SparseMatrix &m) const
  {
    // Always from the current sparsity: the mesh may have changed.
    m.reinit(sparsity);
    fill(&mask, m);
  }

  template <int dim>
  double
  QuadraticProgram<dim>::residual(const TrilinosWrappers::MPI::Vector &p) const
  {
    TrilinosWrappers::MPI::Vector lambda(rhs);
    matrix.vmult(lambda, p);
    lambda -= rhs;
    double r = 0;
    for (const auto i : geometry->owned_dofs)
      {
        const double m = std::min(p[i] / p_ref, lambda[i] / volume_scale[i]);
        r              = std::max(r, std::abs(m));
      }
    return Utilities::MPI::max(r, communicator);
  }

  template class QuadraticProgram<2>;
  template class QuadraticProgram<3>;
} // namespace Sable
