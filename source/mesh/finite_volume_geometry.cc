#include <deal.II/base/mpi.h>
#include <deal.II/base/quadrature_lib.h>
#include <deal.II/dofs/dof_tools.h>
#include <deal.II/fe/fe_values.h>

#include <sable/mesh/finite_volume_geometry.h>

#include <Epetra_CrsMatrix.h>
#include <algorithm>

namespace Sable
{
  using namespace dealii;

  namespace
  {
    /**
     * The unit normal of a face from its vertices, oriented away from the
     * point @p inside. Computed from the shared face object only, so both
     * sides (and all ranks) get the same bits up to the sign.
     */
    template <int dim, class FaceIterator>
    Tensor<1, dim>
    face_normal(const FaceIterator &face, const Point<dim> &inside)
    {
      Tensor<1, dim> n;
      if constexpr (dim == 2)
        {
          const Tensor<1, 2> e = face->vertex(1) - face->vertex(0);
          n[0]                 = e[1];
          n[1]                 = -e[0];
        }
      else
        {
          // Lexicographic vertex order: the diagonals are 0-3 and 1-2.
          n = cross_product_3d(face->vertex(3) - face->vertex(0),
                               face->vertex(2) - face->vertex(1));
        }
      n /= n.norm();
      if ((face->center() - inside) * n < 0)
        n = -n;
      return n;
    }

    /**
     * Volume and centroid of the (bi/tri)linear cell spanned by its
     * vertices, by 2-point Gauss quadrature of the exact Jacobian. A
     * function of the vertices alone (no FEValues caching), so every rank
     * gets the same bits for the same cell.
     */
    template <int dim, class CellIterator>
    void
    multilinear_moments(const CellIterator &cell,
                        double             &volume,
                        Point<dim>         &centroid)
    {
      const double g[2]     = {0.5 - 0.5 / std::sqrt(3.),
                               0.5 + 0.5 / std::sqrt(3.)};
      volume                = 0;
      centroid              = Point<dim>();
      const unsigned int nq = 1u << dim;
      for (unsigned int q = 0; q < nq; ++q)
        {
          double xi[3];
          for (unsigned int d = 0; d < dim; ++d)
            xi[d] = g[(q >> d) & 1];
          Point<dim>     x;
          Tensor<2, dim> J;
          for (unsigned int v = 0; v < nq; ++v)
            {
              double         N = 1;
              Tensor<1, dim> dN;
              for (unsigned int d = 0; d < dim; ++d)
                {
                  const bool   one = (v >> d) & 1;
                  const double f   = one ? xi[d] : 1 - xi[d];
                  N *= f;
                }
              for (unsigned int d = 0; d < dim; ++d)
                {
                  double p = 1;
                  for (unsigned int e = 0; e < dim; ++e)
                    if (e != d)
                      p *= ((v >> e) & 1) ? xi[e] : 1 - xi[e];
                  dN[d] = ((v >> d) & 1) ? p : -p;
                }
              x += N * cell->vertex(v);
              for (unsigned int i = 0; i < dim; ++i)
                for (unsigned int j = 0; j < dim; ++j)
                  J[i][j] += cell->vertex(v)[i] * dN[j];
            }
          const double w = std::abs(determinant(J)) / nq;
          volume += w;
          centroid += w * x;
        }
      centroid /= volume;
    }
  } // namespace

  template <int dim>
  void
  FiniteVolumeGeometry<dim>::reinit(const DoFHandler<dim>         &dof_handler,
                                    const BoundaryConditions<dim> &bc)
  {
    const auto &tria = dof_handler.get_triangulation();
    communicator     = tria.get_communicator();
    owned_dofs       = dof_handler.locally_owned_dofs();
    DoFTools::extract_locally_relevant_dofs(dof_handler, relevant_dofs);

    cells.clear();
    interior_faces.clear();
    boundary_faces.clear();
    local_index.assign(tria.n_active_cells(), -1);

    std::vector<types::global_dof_index> dof(1);
    double                               h_local = 1e300;
    // The cells in the order of the tree (CellId), not of the triangulation's
    // internal indices, which depend on the refinement history: a mesh
    // loaded from a checkpoint then gives the same matrices and sums, bit
    // for bit, as the run that wrote it.
    std::vector<typename DoFHandler<dim>::active_cell_iterator> sorted;
    for (const auto &cell : dof_handler.active_cell_iterators())
      if (cell->is_locally_owned() || cell->is_ghost())
        sorted.push_back(cell);
    std::vector<CellId>       ids(sorted.size());
    std::vector<unsigned int> order(sorted.size());
    for (unsigned int i = 0; i < sorted.size(); ++i)
      {
        ids[i]   = sorted[i]->id();
        order[i] = i;
      }
    std::sort(order.begin(),
              order.end(),
              [&](const unsigned int x, const unsigned int y) {
                return ids[x] < ids[y];
              });
    for (const unsigned int i : order)
      {
        const auto &cell = sorted[i];
        {
          cell->get_dof_indices(dof);
          Cell c;
          c.iterator = cell;
          c.dof      = dof[0];
          c.owned    = cell->is_locally_owned();
          c.position =
            c.owned ? static_cast<int>(owned_dofs.index_within_set(c.dof)) : -1;
          multilinear_moments<dim>(cell, c.volume, c.centroid);
          c.h = cell->minimum_vertex_distance();
          if (c.owned)
            h_local = std::min(h_local, c.h);
          local_index[cell->active_cell_index()] = cells.size();
          cells.push_back(c);
        }
      }
    min_h = Utilities::MPI::min(h_local, tria.get_communicator());
    cell_volume.resize(cells.size());
    cell_h.resize(cells.size());
    cell_owned.resize(cells.size());
    for (unsigned int c = 0; c < cells.size(); ++c)
      {
        cell_volume[c] = cells[c].volume;
        cell_h[c]      = cells[c].h;
        cell_owned[c]  = cells[c].owned;
      }

    // Interfaces, seen from the owned cells.
    // Across a periodic boundary, the neighbour's centroid is seen shifted
    // by the period (along the face normal).
    // face_k and face_n: the face's number in cell k and in cell n.
    auto add_interface = [&](const unsigned int   k,
                             const unsigned int   n,
                             const auto          &face,
                             const unsigned int   face_k,
                             const unsigned int   face_n,
                             const Tensor<1, dim> shift_of_n = {}) {
      const Cell &ck = cells[k], &cn = cells[n];
      // Record once: from a when both are owned, else from the owned side.
      const bool k_first = ck.iterator->id() < cn.iterator->id();
      if (cn.owned && !k_first)
        return;
      InteriorFace f;
      f.a = k_first ? k : n;
      f.b = k_first ? n : k;
      // Centroids as seen from this side of the face.
      const Point<dim>  xk = ck.centroid, xn = cn.centroid + shift_of_n;
      const Point<dim> &xa   = k_first ? xk : xn;
      const Point<dim> &xb   = k_first ? xn : xk;
      f.normal               = face_normal<dim>(face, xa);
      const Tensor<1, dim> d = xb - xa;
      f.distance             = d.norm();
      f.direction            = d / f.distance;
      f.area                 = face->measure();
      f.axis_a               = (k_first ? face_k : face_n) / 2;
      f.axis_b               = (k_first ? face_n : face_k) / 2;
      interior_faces.push_back(f);
    };

    for (unsigned int k = 0; k < cells.size(); ++k)
      {
        if (!cells[k].owned)
          continue;
        const auto &cell = cells[k].iterator;
        for (const unsigned int f : cell->face_indices())
          {
            if (cell->has_periodic_neighbor(f))
              {
                const auto other = cell->periodic_neighbor(f);
                const auto face  = cell->face(f);
                const auto nface =
                  other->face(cell->periodic_neighbor_face_no(f));
                const auto n = face_normal<dim>(face, cells[k].centroid);
                const Tensor<1, dim> shift =
                  ((face->center() - nface->center()) * n) * n;
                if (cell->periodic_neighbor_is_coarser(f) ||
                    !other->has_children())
                  add_interface(k,
                                local_index[other->active_cell_index()],
                                face,
                                f,
                                cell->periodic_neighbor_face_no(f),
                                shift);
                else
                  for (unsigned int s = 0; s < face->n_children(); ++s)
                    add_interface(
                      k,
                      local_index[cell->periodic_neighbor_child_on_subface(f, s)
                                    ->active_cell_index()],
                      face->child(s),
                      f,
                      cell->periodic_neighbor_face_no(f),
                      shift);
                continue;
              }
            if (cell->at_boundary(f))
              {
                BoundaryFace b;
                b.a       = k;
                b.face_no = f;
                b.id      = cell->face(f)->boundary_id();
                b.kind    = bc.kind(b.id);
                b.center  = cell->face(f)->center();
                b.normal  = face_normal<dim>(cell->face(f), cells[k].centroid);
                const Tensor<1, dim> d = b.center - cells[k].centroid;
                b.distance             = d.norm();
                b.direction            = d / b.distance;
                b.area                 = cell->face(f)->measure();
                boundary_faces.push_back(b);
                continue;
              }
            if (cell->neighbor_is_coarser(f))
              {
                const unsigned int n =
                  local_index[cell->neighbor(f)->active_cell_index()];
                add_interface(
                  k, n, cell->face(f), f, cell->neighbor_face_no(f));
              }
            else if (cell->neighbor(f)->has_children())
              {
                for (unsigned int s = 0; s < cell->face(f)->n_children(); ++s)
                  {
                    const auto child = cell->neighbor_child_on_subface(f, s);
                    add_interface(k,
                                  local_index[child->active_cell_index()],
                                  cell->face(f)->child(s),
                                  f,
                                  cell->neighbor_face_no(f));
                  }
              }
            else
              add_interface(k,
                            local_index[cell->neighbor(f)->active_cell_index()],
                            cell->face(f),
                            f,
                            cell->neighbor_face_no(f));
          }
      }

    face_links.resize(interior_faces.size());
    for (unsigned int i = 0; i < interior_faces.size(); ++i)
      face_links[i] = {interior_faces[i].a,
                       interior_faces[i].b,
                       interior_faces[i].area};

    // CSR lists: cell -> interior faces, cell -> boundary faces.
    auto build_csr = [&](auto                       count_and_fill,
                         std::vector<unsigned int> &start,
                         std::vector<unsigned int> &list) {
      start.assign(cells.size() + 1, 0);
      count_and_fill([&](unsigned int c, unsigned int) { ++start[c + 1]; });
      for (unsigned int c = 0; c < cells.size(); ++c)
        start[c + 1] += start[c];
      list.resize(start.back());
      std::vector<unsigned int> pos(start.begin(), start.end() - 1);
      count_and_fill(
        [&](unsigned int c, unsigned int face) { list[pos[c]++] = face; });
    };
    build_csr(
      [&](auto &&visit) {
        for (unsigned int i = 0; i < interior_faces.size(); ++i)
          {
            visit(interior_faces[i].a, i);
            visit(interior_faces[i].b, i);
          }
      },
      cell_face_start,
      cell_faces);
    build_csr(
      [&](auto &&visit) {
        for (unsigned int i = 0; i < boundary_faces.size(); ++i)
          visit(boundary_faces[i].a, i);
      },
      cell_bface_start,
      cell_bfaces);
  }

  template <int dim>
  void
  FiniteVolumeGeometry<dim>::make_sparsity(
    TrilinosWrappers::SparsityPattern &sparsity) const
  {
    sparsity.reinit(owned_dofs, owned_dofs, relevant_dofs, communicator);
    for (const auto &c : cells)
      if (c.owned)
        sparsity.add(c.dof, c.dof);
    for (const auto &f : interior_faces)
      {
        if (cells[f.a].owned)
          sparsity.add(cells[f.a].dof, cells[f.b].dof);
        if (cells[f.b].owned)
          sparsity.add(cells[f.b].dof, cells[f.a].dof);
      }
    sparsity.compress();
  }

  template <int dim>
  typename FiniteVolumeGeometry<dim>::MatrixEntries
  FiniteVolumeGeometry<dim>::locate_entries(
    TrilinosWrappers::SparseMatrix &matrix) const
  {
    const Epetra_CrsMatrix &e = matrix.trilinos_matrix();
    // The entry (row, column) of an owned row, by global indices.
    const auto entry = [&](const types::global_dof_index row,
                           const types::global_dof_index column) {
      const int r = e.LRID(static_cast<int>(row));
      const int c = e.LCID(static_cast<int>(column));
      int       n = 0;
      double   *values;
      int      *columns;
      AssertThrow(r >= 0 && c >= 0 &&
                    e.ExtractMyRowView(r, n, values, columns) == 0,
                  ExcMessage("locate_entries: no row or column for an entry "
                             "of the matrix"));
      for (int k = 0; k < n; ++k)
        if (columns[k] == c)
          return values + k;
      AssertThrow(false,
                  ExcMessage("locate_entries: an entry is not in the "
                             "matrix's pattern"));
      return static_cast<double *>(nullptr);
    };
    MatrixEntries entries;
    entries.ab.assign(interior_faces.size(), nullptr);
    entries.ba.assign(interior_faces.size(), nullptr);
    for (unsigned int i = 0; i < interior_faces.size(); ++i)
      {
        const auto &f = interior_faces[i];
        if (cells[f.a].owned)
          entries.ab[i] = entry(cells[f.a].dof, cells[f.b].dof);
        if (cells[f.b].owned)
          entries.ba[i] = entry(cells[f.b].dof, cells[f.a].dof);
      }
    entries.diagonal.assign(cells.size(), nullptr);
    for (unsigned int c = 0; c < cells.size(); ++c)
      if (cells[c].owned)
        entries.diagonal[c] = entry(cells[c].dof, cells[c].dof);
    return entries;
  }

  template <int dim>
  std::vector<std::pair<unsigned int, Tensor<1, dim>>>
  FiniteVolumeGeometry<dim>::neighbours(const unsigned int c) const
  {
    std::vector<std::pair<unsigned int, Tensor<1, dim>>> result;
    for (unsigned int k = cell_face_start[c]; k < cell_face_start[c + 1]; ++k)
      {
        const auto          &f  = interior_faces[cell_faces[k]];
        const Tensor<1, dim> dx = f.distance * f.direction;
        if (f.a == c)
          result.emplace_back(f.b, dx);
        else
          result.emplace_back(f.a, -dx);
      }
    const auto by_cell = [](const auto &x, const auto &y) {
      return x.first < y.first;
    };
    std::sort(result.begin(), result.end(), by_cell);
    result.erase(std::unique(result.begin(),
                             result.end(),
                             [](const auto &x, const auto &y) {
                               return x.first == y.first;
                             }),
                 result.end());
    return result;
  }

  template class FiniteVolumeGeometry<2>;
  template class FiniteVolumeGeometry<3>;
} // namespace Sable
