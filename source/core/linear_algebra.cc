#include <deal.II/base/exceptions.h>

#include <sable/core/linear_algebra.h>

#include <Epetra_CrsMatrix.h>
#include <Epetra_Import.h>
#include <Epetra_MpiComm.h>
#include <Epetra_Vector.h>
#include <algorithm>
#include <string>
#include <vector>

namespace Sable
{
  using namespace dealii;

  void
  copy_for_preconditioner(const TrilinosWrappers::SparseMatrix &matrix,
                          TrilinosWrappers::SparseMatrix       &copy)
  {
    copy.clear();
    copy.copy_from(matrix);
  }

  TrilinosWrappers::MPI::Vector
  neighbourhood(const TrilinosWrappers::SparseMatrix &a,
                const TrilinosWrappers::MPI::Vector  &set,
                const bool                            by_pattern)
  {
    const Epetra_CrsMatrix &e = a.trilinos_matrix();
    Epetra_Vector           column_set(e.ColMap());
    const int status = column_set.Import(*set.trilinos_vector()(0),
                                         Epetra_Import(e.ColMap(), e.RowMap()),
                                         Insert);
    AssertThrow(status == 0,
                ExcMessage("neighbourhood: Epetra error " +
                           std::to_string(status)));
    TrilinosWrappers::MPI::Vector result(set);
    const Epetra_Vector          &in  = *set.trilinos_vector()(0);
    Epetra_Vector                &out = *result.trilinos_vector()(0);
    for (int r = 0; r < e.NumMyRows(); ++r)
      {
        if (in[r] > 0.5)
          continue;
        int     n;
        double *values;
        int    *columns;
        e.ExtractMyRowView(r, n, values, columns);
        for (int j = 0; j < n; ++j)
          if ((by_pattern || values[j] != 0) && column_set[columns[j]] > 0.5)
            {
              out[r] = 1.;
              break;
            }
      }
    return result;
  }


  bool
  contains(const TrilinosWrappers::MPI::Vector &superset,
           const TrilinosWrappers::MPI::Vector &set)
  {
    AssertThrow(superset.trilinos_partitioner().SameAs(
                  set.trilinos_partitioner()),
                ExcMessage("contains: the vectors have different layouts"));
    const double *const big = superset.begin(), *const small = set.begin();
    int outside = 0;
    for (unsigned int k = 0; k < set.locally_owned_size(); ++k)
      outside += small[k] > 0.5 && !(big[k] > 0.5);
    return Utilities::MPI::sum(outside, set.get_mpi_communicator()) == 0;
  }


  void
  RestrictedSystem::reinit(const TrilinosWrappers::SparseMatrix &a,
                           const TrilinosWrappers::MPI::Vector  &rows,
                           const TrilinosWrappers::MPI::Vector  &coupled,
                           const unsigned int                    block_size,
                           const double                          scale)
  {
    const Epetra_CrsMatrix &e = a.trilinos_matrix();
    AssertThrow(e.RowMap().SameAs(rows.trilinos_vector().Map()) &&
                  e.RowMap().SameAs(coupled.trilinos_vector().Map()),
                ExcMessage("RestrictedSystem: the set vectors are not laid "
                           "out as the matrix's rows."));
    const Epetra_Vector &row_kept = *rows.trilinos_vector()(0);
    int same = block_size == block && same_structure(e, row_kept) ? 1 : 0, all;
    e.Comm().MinAll(&same, &all, 1);
    if (all == 0)
      {
        block = block_size;
        build_structure(e, row_kept);
        ++structure_builds;
      }
    fill_values(e, *coupled.trilinos_vector()(0), scale);
  }


  namespace
  {
    /** Whether @p map holds the global indices @p gids on this rank, in
     * this order (a local test: Epetra's SameAs is collective). */
    bool
    same_elements(const Epetra_BlockMap &map, const std::vector<int> &gids)
    {
      return map.NumMyElements() == int(gids.size()) &&
             std::equal(gids.begin(), gids.end(), map.MyGlobalElements());
    }
  } // namespace


  bool
  RestrictedSystem::same_structure(const Epetra_CrsMatrix &e,
                                   const Epetra_Vector    &row_kept) const
  {
    if (!built || !same_elements(e.RowMap(), pattern_rows) ||
        !same_elements(e.ColMap(), pattern_cols))
      return false;
    // The same kept rows, and the same columns in each (the refill reads
    // only those rows of a).
    unsigned int k = 0;
    for (int r = 0; r < e.NumMyRows(); ++r)
      if (row_kept[r] > 0.5)
        {
          if (k == local_rows.size() || local_rows[k] != r)
            return false;
          int     n;
          double *values;
          int    *columns;
          e.ExtractMyRowView(r, n, values, columns);
          if (n != pattern_start[k + 1] - pattern_start[k] ||
              !std::equal(columns,
                          columns + n,
                          pattern_columns.data() + pattern_start[k]))
            return false;
          ++k;
        }
    return k == local_rows.size();
  }


  void
  RestrictedSystem::build_structure(const Epetra_CrsMatrix &e,
                                    const Epetra_Vector    &row_kept)
  {
    const Epetra_Comm &comm = e.Comm();
    // Not valid until the end (should anything below throw).
    built = false;
    // The pattern of a, to recognise it the next time.
    pattern_rows.assign(e.RowMap().MyGlobalElements(),
                        e.RowMap().MyGlobalElements() +
                          e.RowMap().NumMyElements());
    pattern_cols.assign(e.ColMap().MyGlobalElements(),
                        e.ColMap().MyGlobalElements() +
                          e.ColMap().NumMyElements());
    pattern_start.assign(1, 0);
    pattern_columns.clear();
    local_rows.clear();
    for (int r = 0; r < e.NumMyRows(); ++r)
      if (row_kept[r] > 0.5)
        {
          int     n;
          double *values;
          int    *columns;
          e.ExtractMyRowView(r, n, values, columns);
          pattern_columns.insert(pattern_columns.end(), columns, columns + n);
          pattern_start.push_back(pattern_columns.size());
          local_rows.push_back(r);
        }
    int n_local = local_rows.size(), n_global = 0, end = 0;
    // Whole blocks on every rank (a block is one owner's cell).
    int whole = n_local % block == 0 ? 1 : 0, all_whole = 0;
    comm.MinAll(&whole, &all_whole, 1);
    AssertThrow(all_whole == 1,
                ExcMessage("RestrictedSystem: the kept rows of a rank are "
                           "not whole blocks of " +
                           std::to_string(block) + " rows."));
    int status = comm.SumAll(&n_local, &n_global, 1);
    status += comm.ScanSum(&n_local, &end, 1);
    const int offset = end - n_local;
    natural_map      = std::make_unique<Epetra_Map>(n_global, n_local, 0, comm);
    AssertThrow(n_global % block == 0,
                ExcMessage("RestrictedSystem: the kept rows are not whole "
                           "blocks of " +
                           std::to_string(block) + " rows."));
    const int ranks = comm.NumProc(), me = comm.MyPID(),
              blocks = n_global / block;
    const int share  = block * (blocks / ranks + (me < blocks % ranks ? 1 : 0));
    balanced_map     = std::make_unique<Epetra_Map>(n_global, share, 0, comm);
    // (Every move below is an Epetra_Import, run backwards where the data go
    // the other way: a plan whose source map is linear is built without a
    // directory of the target, and a forward Import moved the same vector up
    // to 3x faster than the Export of the same move on 2 ranks.)
    from_natural = std::make_unique<Epetra_Import>(*balanced_map, *natural_map);
    balanced_rows = IndexSet(n_global);
    if (share > 0)
      balanced_rows.add_range(balanced_map->MinMyGID(),
                              balanced_map->MaxMyGID() + 1);
    balanced_rows.compress();

    // The new number of every column of a (-1: not kept), from its owner.
    Epetra_Vector number(e.RowMap());
    number.PutScalar(-1.);
    for (int k = 0; k < n_local; ++k)
      number[local_rows[k]] = offset + k;
    to_columns = std::make_unique<Epetra_Import>(e.ColMap(), e.RowMap());
    Epetra_Vector column_number(e.ColMap());
    status += column_number.Import(number, *to_columns, Insert);

    // Every entry of a between kept rows is kept (with the value zero where
    // the rows do not couple), so that the pattern depends on the rows only
    // and a new set on the same rows just refills the values. The entries
    // are numbered in the order of the kept rows (0..n_entries-1 over all
    // ranks); the matrix is first built with these numbers as its values,
    // so that after the move to the balanced rows each rank knows which
    // entry every place of its storage holds.
    entry_start.assign(1, 0);
    entry_position.clear();
    entry_column.clear();
    entry_diagonal.clear();
    for (int k = 0; k < n_local; ++k)
      {
        int     n;
        double *values;
        int    *columns;
        e.ExtractMyRowView(local_rows[k], n, values, columns);
        for (int j = 0; j < n; ++j)
          if (column_number[columns[j]] >= 0)
            {
              entry_position.push_back(j);
              entry_column.push_back(columns[j]);
              entry_diagonal.push_back(e.GCID(columns[j]) ==
                                       e.GRID(local_rows[k]));
            }
        entry_start.push_back(entry_position.size());
      }
    int n_entries = entry_position.size(), entries_end = 0;
    status += comm.ScanSum(&n_entries, &entries_end, 1);
    const int entry_offset = entries_end - n_entries;
    // (One entry more: Epetra's static profile rejects a null array, which
    // an empty vector may give on a rank that keeps no row.)
    std::vector<int> lengths(n_local + 1, 0);
    for (int k = 0; k < n_local; ++k)
      lengths[k] = entry_start[k + 1] - entry_start[k];
    Epetra_CrsMatrix    natural(Copy, *natural_map, lengths.data(), true);
    std::vector<int>    kept_columns;
    std::vector<double> ids;
    for (int k = 0; k < n_local; ++k)
      {
        kept_columns.clear();
        ids.clear();
        for (int t = entry_start[k]; t < entry_start[k + 1]; ++t)
          {
            kept_columns.push_back(
              static_cast<int>(column_number[entry_column[t]]));
            ids.push_back(entry_offset + t);
          }
        status += natural.InsertGlobalValues(offset + k,
                                             kept_columns.size(),
                                             ids.data(),
                                             kept_columns.data());
      }
    status += natural.FillComplete(*natural_map, *natural_map);
    AssertThrow(status == 0,
                ExcMessage("RestrictedSystem: Epetra error " +
                           std::to_string(status) +
                           " (are the set vectors on the matrix's rows?)"));
    // (Epetra's fused-transfer constructor crashes when a rank keeps no
    // row: the rows move by an ordinary import.)
    Epetra_CrsMatrix balanced(Copy, *balanced_map, 0);
    status += balanced.Import(natural, *from_natural, Insert);
    status += balanced.FillComplete(*balanced_map, *balanced_map);
    AssertThrow(status == 0,
                ExcMessage("RestrictedSystem: Epetra error " +
                           std::to_string(status) + " moving the rows"));
    // deal.II's copy keeps the storage order of its source.
    restricted.reinit(balanced, false);
    // (One more: a non-null array for a rank that keeps no row.)
    std::vector<int> held(balanced.NumMyNonzeros() + 1);
    for (int j = 0; j < balanced.NumMyNonzeros(); ++j)
      held[j] = static_cast<int>(balanced[0][j]);
    // Where no row moves and the storage keeps the order of the kept
    // entries (on one rank, or a set already balanced), the refill writes
    // straight into the matrix: no move and no copy of the values (and no
    // maps for them).
    int in_place = balanced.NumMyNonzeros() == n_entries ? 1 : 0, all = 0;
    for (int j = 0; in_place && j < n_entries; ++j)
      in_place = held[j] == entry_offset + j;
    comm.MinAll(&in_place, &all, 1);
    entries_in_place = all == 1;
    natural_entries.reset();
    balanced_entries.reset();
    from_natural_entries.reset();
    natural_values.reset();
    balanced_values.reset();
    if (!entries_in_place)
      {
        natural_entries  = std::make_unique<Epetra_Map>(-1, n_entries, 0, comm);
        balanced_entries = std::make_unique<Epetra_Map>(
          -1, balanced.NumMyNonzeros(), held.data(), 0, comm);
        from_natural_entries =
          std::make_unique<Epetra_Import>(*balanced_entries, *natural_entries);
        natural_values  = std::make_unique<Epetra_Vector>(*natural_entries);
        balanced_values = std::make_unique<Epetra_Vector>(*balanced_entries);
      }
    built = true;
  }


  void
  RestrictedSystem::fill_values(const Epetra_CrsMatrix &e,
                                const Epetra_Vector    &row_coupled,
                                const double            scale)
  {
    Epetra_Vector column_coupled(e.ColMap());
    const int status = column_coupled.Import(row_coupled, *to_columns, Insert);
    AssertThrow(status == 0,
                ExcMessage("RestrictedSystem: Epetra error " +
                           std::to_string(status) + " moving the coupled set"));
    Epetra_CrsMatrix &m =
      const_cast<Epetra_CrsMatrix &>(restricted.trilinos_matrix());
    Assert(m.StorageOptimized() &&
             (!entries_in_place || entry_start.back() == m.NumMyNonzeros()),
           ExcInternalError());
    // Where the kept entries go, in their natural order: the matrix's own
    // storage when it holds them in that order, else the vector they are
    // moved from.
    double *const destination = !entries_in_place ? natural_values->Values() :
                                m.NumMyNonzeros() > 0 ? m[0] :
                                                        nullptr;
    for (unsigned int k = 0; k < local_rows.size(); ++k)
      {
        const int r = local_rows[k];
        int       n;
        double   *values;
        e.ExtractMyRowView(r, n, values);
        // A row outside the coupled set keeps its diagonal only.
        if (row_coupled[r] > 0.5)
          for (int t = entry_start[k]; t < entry_start[k + 1]; ++t)
            destination[t] =
              entry_diagonal[t] || column_coupled[entry_column[t]] > 0.5 ?
                scale * values[entry_position[t]] :
                0.;
        else
          for (int t = entry_start[k]; t < entry_start[k + 1]; ++t)
            destination[t] =
              entry_diagonal[t] ? scale * values[entry_position[t]] : 0.;
      }
    if (entries_in_place)
      return;
    Epetra_Vector &balanced = *balanced_values;
    const int      moved =
      balanced.Import(*natural_values, *from_natural_entries, Insert);
    AssertThrow(moved == 0,
                ExcMessage("RestrictedSystem: Epetra error " +
                           std::to_string(moved) + " moving the values"));
    Assert(balanced.MyLength() == m.NumMyNonzeros(), ExcInternalError());
    if (m.NumMyNonzeros() > 0)
      std::copy(&balanced[0], &balanced[0] + m.NumMyNonzeros(), m[0]);
  }


  TrilinosWrappers::MPI::Vector
  RestrictedSystem::vector() const
  {
    const auto &comm =
      dynamic_cast<const Epetra_MpiComm &>(balanced_map->Comm());
    return TrilinosWrappers::MPI::Vector(balanced_rows, comm.Comm());
  }


  void RestrictedSystem::restrict(const TrilinosWrappers::MPI::Vector &full,
                                  TrilinosWrappers::MPI::Vector       &x) const
  {
    Epetra_Vector        natural(*natural_map);
    const Epetra_Vector &f = *full.trilinos_vector()(0);
    for (unsigned int k = 0; k < local_rows.size(); ++k)
      natural[k] = f[local_rows[k]];
    const int status =
      x.trilinos_vector().Import(natural, *from_natural, Insert);
    AssertThrow(status == 0,
                ExcMessage("RestrictedSystem::restrict: Epetra error " +
                           std::to_string(status)));
  }


  void
  RestrictedSystem::extend(const TrilinosWrappers::MPI::Vector &x,
                           TrilinosWrappers::MPI::Vector       &full) const
  {
    Epetra_Vector natural(*natural_map);
    const int     status =
      natural.Export(x.trilinos_vector(), *from_natural, Insert);
    AssertThrow(status == 0,
                ExcMessage("RestrictedSystem::extend: Epetra error " +
                           std::to_string(status)));
    Epetra_Vector &f = *full.trilinos_vector()(0);
    for (unsigned int k = 0; k < local_rows.size(); ++k)
      f[local_rows[k]] = natural[k];
  }
} // namespace Sable
