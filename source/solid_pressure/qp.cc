#include <deal.II/base/mpi.h>
#include <deal.II/dofs/dof_tools.h>

#include <sable/solid_pressure/qp.h>

#include <map>
#include <vector>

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
    entries = geometry->locate_entries(matrix);
    make_coarsenings(dof_handler);
  }

  template <int dim>
  void
  QuadraticProgram<dim>::make_coarsenings(const DoFHandler<dim> &dof_handler)
  {
    coarsenings.clear();
    const IndexSet &owned_dofs = geometry->owned_dofs;
    // Each owned cell, and its index on the current level (global).
    std::vector<typename Triangulation<dim>::cell_iterator> cells(
      owned_dofs.n_elements());
    std::vector<types::global_dof_index> index(owned_dofs.n_elements());
    std::vector<types::global_dof_index> dof(1);
    for (const auto &cell : dof_handler.active_cell_iterators())
      if (cell->is_locally_owned())
        {
          cell->get_dof_indices(dof);
          const auto k = owned_dofs.index_within_set(dof[0]);
          cells[k]     = cell;
          index[k]     = dof[0];
        }
    const IndexSet *finer = &owned_dofs;
    for (unsigned int up = 1;; ++up)
      {
        // Number the ancestors `up` generations above the cells (or their
        // coarse cell) on this rank, then offset by the lower ranks.
        std::map<std::pair<int, int>, types::global_dof_index> number;
        std::vector<types::global_dof_index> local(cells.size());
        for (unsigned int k = 0; k < cells.size(); ++k)
          {
            auto ancestor = cells[k];
            for (unsigned int i = 0; i < up && ancestor->level() > 0; ++i)
              ancestor = ancestor->parent();
            local[k] =
              number
                .emplace(std::make_pair(ancestor->level(), ancestor->index()),
                         number.size())
                .first->second;
          }
        const types::global_dof_index n_local = number.size();
        types::global_dof_index       offset  = 0;
        MPI_Exscan(
          &n_local,
          &offset,
          1,
          Utilities::MPI::mpi_type_id_for_type<types::global_dof_index>,
          MPI_SUM,
          communicator);
        if (Utilities::MPI::this_mpi_process(communicator) == 0)
          offset = 0;
        const auto n_global = Utilities::MPI::sum(n_local, communicator);
        // Stop where merging no longer shrinks the problem (the coarse mesh).
        if (3 * n_global > 2 * finer->size())
          break;
        Coarsening level;
        level.owned.set_size(n_global);
        level.owned.add_range(offset, offset + n_local);
        level.aggregate_of.resize(finer->n_elements());
        for (unsigned int k = 0; k < cells.size(); ++k)
          {
            level.aggregate_of[finer->index_within_set(index[k])] =
              offset + local[k];
            index[k] = offset + local[k];
          }
        coarsenings.push_back(std::move(level));
        finer = &coarsenings.back().owned;
      }
  }

  template <int dim>
  void
  QuadraticProgram<dim>::assemble(const PressureSystem<dim> &system_)
  {
    system            = &system_;
    const auto &cells = geometry->cells;
    // A through its entries' storage: the couplings face by face, each
    // cell's diagonal summed on the way.
    matrix = 0;
    diagonal_sum.assign(cells.size(), 0.);
    for (unsigned int i = 0; i < geometry->face_links.size(); ++i)
      {
        const auto  &f = geometry->face_links[i];
        const double T = system->interior_transmissibility[i];
        if (T == 0)
          continue;
        diagonal_sum[f.a] += T;
        diagonal_sum[f.b] += T;
        entries.couple(i, T);
      }
    for (unsigned int j = 0; j < geometry->boundary_faces.size(); ++j)
      diagonal_sum[geometry->boundary_faces[j].a] +=
        system->boundary_transmissibility[j];

    // The diagonal, b and the volume scale in one sweep over the cells.
    // (Only owned rows are written: nothing to send, no compress of A.)
    double *const b = rhs.begin(), *const v = volume_scale.begin(),
                  *const a = diagonal.begin();
    for (unsigned int c = 0; c < cells.size(); ++c)
      {
        const auto &cell = cells[c];
        if (!cell.owned)
          continue;
        // An isolated empty cell has no coupling: a diagonal of the right
        // scale makes p = 0 its unique answer.
        const double d =
          diagonal_sum[c] > 0 ? diagonal_sum[c] : cell.volume / p_ref;
        *entries.diagonal[c] = d;
        a[cell.position]     = d;
        b[cell.position]     = system->rhs[c];
        v[cell.position]     = cell.volume * phi_max;
      }
    rhs.compress(VectorOperation::insert);
    volume_scale.compress(VectorOperation::insert);
    diagonal.compress(VectorOperation::insert);
  }

  template <int dim>
  double
  QuadraticProgram<dim>::residual(const TrilinosWrappers::MPI::Vector &p) const
  {
    TrilinosWrappers::MPI::Vector lambda(rhs);
    matrix.vmult(lambda, p);
    lambda -= rhs;
    return complementarity_residual(p, lambda, volume_scale, p_ref);
  }

  double
  complementarity_residual(const TrilinosWrappers::MPI::Vector &p,
                           const TrilinosWrappers::MPI::Vector &lambda,
                           const TrilinosWrappers::MPI::Vector &volume_scale,
                           const double                         p_ref)
  {
    // (Through the local storage: a global-index lookup per entry costs
    // more than the arithmetic, and this runs once per active-set solve.)
    Assert(lambda.trilinos_partitioner().SameAs(p.trilinos_partitioner()) &&
             volume_scale.trilinos_partitioner().SameAs(
               p.trilinos_partitioner()),
           ExcMessage("complementarity_residual: the vectors are not laid "
                      "out alike"));
    const double *const pp = p.begin(), *const lp = lambda.begin(),
                        *const vp = volume_scale.begin();
    double                     r  = 0;
    for (unsigned int k = 0; k < p.locally_owned_size(); ++k)
      r = std::max(r, std::abs(std::min(pp[k] / p_ref, lp[k] / vp[k])));
    return Utilities::MPI::max(r, p.get_mpi_communicator());
  }

  template class QuadraticProgram<2>;
  template class QuadraticProgram<3>;
} // namespace Sable
