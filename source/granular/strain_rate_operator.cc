#include <deal.II/base/symmetric_tensor.h>
#include <deal.II/lac/full_matrix.h>

#include <sable/granular/strain_rate_operator.h>

#include <Epetra_CrsMatrix.h>
#include <algorithm>

namespace Sable
{
  using namespace dealii;

  template <int dim>
  void
  StrainRateOperator<dim>::reinit(const FiniteVolumeGeometry<dim> &geometry)
  {
    const auto                          &cells = geometry.cells;
    std::vector<types::global_dof_index> owned_rows, relevant_rows;
    for (const auto &cell : cells)
      for (unsigned int d = 0; d < dim; ++d)
        {
          relevant_rows.push_back(row(cell.dof, d));
          if (cell.owned)
            owned_rows.push_back(row(cell.dof, d));
        }
    std::sort(owned_rows.begin(), owned_rows.end());
    std::sort(relevant_rows.begin(), relevant_rows.end());
    owned = relevant = IndexSet(dim * geometry.owned_dofs.size());
    owned.add_indices(owned_rows.begin(), owned_rows.end());
    relevant.add_indices(relevant_rows.begin(), relevant_rows.end());
    owned.compress();
    relevant.compress();

    // Every pair of cells in a stencil couples all their components; the
    // owner of the stencil writes the rows of its ghost members too.
    sparsity.reinit(owned, owned, relevant, geometry.communicator);
    std::vector<types::global_dof_index> columns;
    for (unsigned int c = 0; c < cells.size(); ++c)
      if (cells[c].owned)
        {
          std::vector<unsigned int> group{c};
          for (const auto &n : geometry.neighbours(c))
            group.push_back(n.first);
          columns.clear();
          for (const unsigned int l : group)
            for (unsigned int d = 0; d < dim; ++d)
              columns.push_back(row(cells[l].dof, d));
          std::sort(columns.begin(), columns.end());
          for (const unsigned int k : group)
            for (unsigned int d = 0; d < dim; ++d)
              sparsity.add_entries(row(cells[k].dof, d),
                                   columns.begin(),
                                   columns.end());
        }
    sparsity.compress();
    start.assign(cells.size() + 1, 0);
    members.clear();
    offsets.clear();
    weights.clear();
  }


  template <int dim>
  void
  StrainRateOperator<dim>::update_stencils(
    const FiniteVolumeGeometry<dim> &geometry,
    const std::vector<char>         &member)
  {
    const auto &cells = geometry.cells;
    start.assign(cells.size() + 1, 0);
    members.clear();
    offsets.clear();
    weights.clear();
    for (unsigned int c = 0; c < cells.size(); ++c)
      {
        start[c] = members.size();
        if (!cells[c].owned || !member[c])
          continue;
        // Least squares with weights 1/|dx|^2: G = sum_n w (v_n - v_c)
        // (M^-1 dx_n)^T, M = sum_n w dx_n dx_n^T.
        SymmetricTensor<2, dim>                              M;
        std::vector<std::pair<unsigned int, Tensor<1, dim>>> used;
        for (const auto &n : geometry.neighbours(c))
          if (member[n.first])
            {
              M += symmetrize(outer_product(n.second, n.second)) /
                   n.second.norm_square();
              used.push_back(n);
            }
        // A stencil that does not span the space (a grain cell with one
        // neighbour, or all in a line) gives no gradient.
        if (used.empty())
          continue;
        const auto lambda = eigenvalues(M);
        if (lambda[dim - 1] < 1e-3 * lambda[0])
          continue;
        const SymmetricTensor<2, dim> Minv = invert(M);
        members.push_back(c);
        offsets.emplace_back();
        weights.emplace_back();
        const unsigned int self = weights.size() - 1;
        for (const auto &n : used)
          {
            const Tensor<1, dim> g = Minv * n.second / n.second.norm_square();
            members.push_back(n.first);
            offsets.push_back(n.second);
            weights.push_back(g);
            weights[self] -= g;
          }
      }
    start[cells.size()] = members.size();
  }


  template <int dim>
  Tensor<2, dim>
  StrainRateOperator<dim>::deviatoric_strain_rate(
    const unsigned int                 c,
    const std::vector<Tensor<1, dim>> &velocity) const
  {
    Tensor<2, dim> G;
    for (unsigned int k = start[c]; k < start[c + 1]; ++k)
      G += outer_product(velocity[members[k]], weights[k]);
    Tensor<2, dim> D = 0.5 * (G + transpose(G));
    const double   t = trace(D) / dim;
    for (unsigned int d = 0; d < dim; ++d)
      D[d][d] -= t;
    return D;
  }


  template <int dim>
  void
  StrainRateOperator<dim>::local_hessian(
    const FiniteVolumeGeometry<dim>      &geometry,
    const unsigned int                    c,
    const double                          alpha,
    FullMatrix<double>                   &hessian,
    std::vector<types::global_dof_index> &indices) const
  {
    const auto        &cells = geometry.cells;
    const unsigned int first = start[c], m = start[c + 1] - start[c];
    // T[k dim + p] = dev sym (e_p (x) g_k): what unit velocity p of member
    // k contributes to D'.
    std::vector<Tensor<2, dim>> T(m * dim);
    for (unsigned int k = 0; k < m; ++k)
      for (unsigned int p = 0; p < dim; ++p)
        {
          Tensor<2, dim> &t = T[k * dim + p];
          const auto     &g = weights[first + k];
          for (unsigned int j = 0; j < dim; ++j)
            {
              t[p][j] += 0.5 * g[j];
              t[j][p] += 0.5 * g[j];
            }
          for (unsigned int d = 0; d < dim; ++d)
            t[d][d] -= g[p] / dim;
        }
    // The fit's residual at neighbour n, r_n = sum_k beta_nk v_k, with
    // beta_nk = [k = n] - [k = c] - g_k . dx_n (the same for every
    // component); its energy is the mean over n of w_n |r_n|^2.
    FullMatrix<double> S(m, m);
    for (unsigned int n = 1; n < m; ++n)
      {
        const Tensor<1, dim> &dx = offsets[first + n];
        const double          w  = 1. / (dx.norm_square() * (m - 1));
        std::vector<double>   beta(m);
        for (unsigned int k = 0; k < m; ++k)
          beta[k] = (k == n) - (k == 0) - weights[first + k] * dx;
        for (unsigned int k = 0; k < m; ++k)
          for (unsigned int l = 0; l < m; ++l)
            S(k, l) += w * beta[k] * beta[l];
      }
    hessian.reinit(m * dim, m * dim);
    indices.resize(m * dim);
    for (unsigned int k = 0; k < m; ++k)
      for (unsigned int p = 0; p < dim; ++p)
        {
          const unsigned int i = k * dim + p;
          indices[i]           = row(cells[members[first + k]].dof, p);
          for (unsigned int l = 0; l < m; ++l)
            for (unsigned int q = 0; q < dim; ++q)
              {
                const unsigned int j = l * dim + q;
                hessian(i, j) =
                  scalar_product(T[i], T[j]) + (p == q ? alpha * S(k, l) : 0.);
              }
        }
  }


  template <int dim>
  void
  StrainRateOperator<dim>::add_cell(
    const FiniteVolumeGeometry<dim> &geometry,
    const unsigned int               c,
    const double                     eta,
    const double                     alpha,
    TrilinosWrappers::SparseMatrix  &matrix) const
  {
    if (!has_gradient(c))
      return;
    FullMatrix<double>                   local;
    std::vector<types::global_dof_index> indices;
    local_hessian(geometry, c, alpha, local, indices);
    local *= 2 * geometry.cells[c].volume * eta;
    matrix.add(indices, local);
  }


  template <int dim>
  void
  StrainRateOperator<dim>::prepare_assembly(
    const FiniteVolumeGeometry<dim>      &geometry,
    const double                          alpha,
    const TrilinosWrappers::SparseMatrix &matrix,
    const std::vector<char>              &assembled)
  {
    using Index                   = TrilinosWrappers::types::int_type;
    const auto             &cells = geometry.cells;
    const Epetra_CrsMatrix &e     = matrix.trilinos_matrix();
    AssertThrow(e.Filled() && e.StorageOptimized(),
                ExcMessage("StrainRateOperator::prepare_assembly: the matrix "
                           "must be compressed"));
    prepared_nonzeros = e.NumMyNonzeros();
    prepared_values   = prepared_nonzeros > 0 ? e[0] : nullptr;
    hessian_start.assign(cells.size() + 1, 0);
    hessians.clear();
    slots.clear();
    stencil_rows.assign(dim * members.size(), 0);
    twice_volume.assign(cells.size(), 0.);
    FullMatrix<double>                   local;
    std::vector<types::global_dof_index> indices;
    for (unsigned int c = 0; c < cells.size(); ++c)
      {
        hessian_start[c] = hessians.size();
        if (!has_gradient(c) || !assembled[c])
          continue;
        local_hessian(geometry, c, alpha, local, indices);
        twice_volume[c]      = 2 * cells[c].volume;
        const unsigned int k = indices.size();
        std::copy(indices.begin(),
                  indices.end(),
                  stencil_rows.begin() + dim * start[c]);
        for (unsigned int i = 0; i < k; ++i)
          {
            const int r = e.LRID(static_cast<Index>(indices[i]));
            int       n = 0;
            double   *values;
            int      *columns;
            if (r >= 0)
              e.ExtractMyRowView(r, n, values, columns);
            for (unsigned int j = 0; j < k; ++j)
              {
                hessians.push_back(local(i, j));
                if (r < 0)
                  {
                    slots.push_back(-1);
                    continue;
                  }
                // (FillComplete sorts a row by local column index.)
                const int  l  = e.LCID(static_cast<Index>(indices[j]));
                const int *at = std::lower_bound(columns, columns + n, l);
                AssertThrow(l >= 0 && at != columns + n && *at == l,
                            ExcMessage("StrainRateOperator: a stencil entry "
                                       "outside the matrix's pattern"));
                slots.push_back(static_cast<int>(values - prepared_values) +
                                static_cast<int>(at - columns));
              }
          }
      }
    hessian_start[cells.size()] = hessians.size();
  }


  template <int dim>
  void
  StrainRateOperator<dim>::add_prepared_cell(
    const unsigned int              c,
    const double                    eta,
    TrilinosWrappers::SparseMatrix &matrix) const
  {
    if (!has_gradient(c))
      return;
    Epetra_CrsMatrix &e =
      const_cast<Epetra_CrsMatrix &>(matrix.trilinos_matrix());
    double            *values = e.NumMyNonzeros() > 0 ? e[0] : nullptr;
    const std::size_t  first  = hessian_start[c];
    const unsigned int k      = dim * (start[c + 1] - start[c]);
    AssertThrow(values == prepared_values &&
                  e.NumMyNonzeros() == prepared_nonzeros &&
                  hessian_start[c + 1] - first == std::size_t(k) * k,
                ExcMessage("StrainRateOperator::add_prepared_cell: cell " +
                           std::to_string(c) +
                           " was not prepared for this matrix"));
    const auto *rows = stencil_rows.data() + dim * start[c];
    // (The factor as add_cell() forms it, so that the values agree to the
    // last bit.)
    const double scale = twice_volume[c] * eta;
    for (unsigned int i = 0; i < k; ++i)
      {
        const double *h = hessians.data() + first + i * k;
        const int    *s = slots.data() + first + i * k;
        if (s[0] >= 0)
          for (unsigned int j = 0; j < k; ++j)
            values[s[j]] += scale * h[j];
        else
          {
            row_buffer.resize(k);
            for (unsigned int j = 0; j < k; ++j)
              row_buffer[j] = scale * h[j];
            matrix.add(rows[i], k, rows, row_buffer.data(), false, false);
          }
      }
  }


  template class StrainRateOperator<2>;
  template class StrainRateOperator<3>;
} // namespace Sable
