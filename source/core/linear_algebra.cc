#include <deal.II/base/exceptions.h>

#include <sable/core/linear_algebra.h>

#include <Epetra_CrsMatrix.h>
#include <Epetra_Import.h>
#include <Epetra_MpiComm.h>
#include <Epetra_Vector.h>
#include <string>
#include <vector>

namespace Sable
{
  using namespace dealii;

  TrilinosWrappers::MPI::Vector
  neighbourhood(const TrilinosWrappers::SparseMatrix &a,
                const TrilinosWrappers::MPI::Vector  &set)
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
          if (values[j] != 0 && column_set[columns[j]] > 0.5)
            {
              out[r] = 1.;
              break;
            }
      }
    return result;
  }


  void
  RestrictedSystem::reinit(const TrilinosWrappers::SparseMatrix &a,
                           const TrilinosWrappers::MPI::Vector  &rows,
                           const TrilinosWrappers::MPI::Vector  &coupled)
  {
    const Epetra_CrsMatrix &e    = a.trilinos_matrix();
    const Epetra_Comm      &comm = e.Comm();
    AssertThrow(e.RowMap().SameAs(rows.trilinos_vector().Map()) &&
                  e.RowMap().SameAs(coupled.trilinos_vector().Map()),
                ExcMessage("RestrictedSystem: the set vectors are not laid "
                           "out as the matrix's rows."));
    const Epetra_Vector &row_kept = *rows.trilinos_vector()(0);
    local_rows.clear();
    for (int r = 0; r < e.NumMyRows(); ++r)
      if (row_kept[r] > 0.5)
        local_rows.push_back(r);
    int n_local = local_rows.size(), n_global = 0, end = 0;
    int status = comm.SumAll(&n_local, &n_global, 1);
    status += comm.ScanSum(&n_local, &end, 1);
    const int offset = end - n_local;
    natural_map      = std::make_unique<Epetra_Map>(n_global, n_local, 0, comm);
    const int ranks = comm.NumProc(), me = comm.MyPID();
    const int share = n_global / ranks + (me < n_global % ranks ? 1 : 0);
    balanced_map    = std::make_unique<Epetra_Map>(n_global, share, 0, comm);
    to_balanced = std::make_unique<Epetra_Export>(*natural_map, *balanced_map);
    balanced_rows = IndexSet(n_global);
    if (share > 0)
      balanced_rows.add_range(balanced_map->MinMyGID(),
                              balanced_map->MaxMyGID() + 1);
    balanced_rows.compress();

    // The new number of every column of a (-1: not kept) and whether it
    // couples, from its owner.
    Epetra_Vector number(e.RowMap());
    number.PutScalar(-1.);
    for (int k = 0; k < n_local; ++k)
      number[local_rows[k]] = offset + k;
    const Epetra_Import to_columns(e.ColMap(), e.RowMap());
    Epetra_Vector       column_number(e.ColMap()), column_coupled(e.ColMap());
    status += column_number.Import(number, to_columns, Insert);
    status +=
      column_coupled.Import(*coupled.trilinos_vector()(0), to_columns, Insert);
    const Epetra_Vector &row_coupled = *coupled.trilinos_vector()(0);
    auto keep = [&](const int r, const int column, const double value) {
      return e.GCID(column) == e.GRID(r) ||
             (row_coupled[r] > 0.5 && column_coupled[column] > 0.5 &&
              value != 0);
    };
    // (One entry more: Epetra's static profile rejects a null array, which
    // an empty vector may give on a rank that keeps no row.)
    std::vector<int> lengths(n_local + 1, 0);
    for (int k = 0; k < n_local; ++k)
      {
        int     n;
        double *values;
        int    *columns;
        e.ExtractMyRowView(local_rows[k], n, values, columns);
        for (int j = 0; j < n; ++j)
          lengths[k] += keep(local_rows[k], columns[j], values[j]);
      }
    Epetra_CrsMatrix    natural(Copy, *natural_map, lengths.data(), true);
    std::vector<int>    kept_columns;
    std::vector<double> kept_values;
    for (int k = 0; k < n_local; ++k)
      {
        const int r = local_rows[k];
        int       n;
        double   *values;
        int      *columns;
        e.ExtractMyRowView(r, n, values, columns);
        kept_columns.clear();
        kept_values.clear();
        for (int j = 0; j < n; ++j)
          if (keep(r, columns[j], values[j]))
            {
              kept_columns.push_back(
                static_cast<int>(column_number[columns[j]]));
              kept_values.push_back(values[j]);
            }
        status += natural.InsertGlobalValues(offset + k,
                                             kept_columns.size(),
                                             kept_values.data(),
                                             kept_columns.data());
      }
    status += natural.FillComplete(*natural_map, *natural_map);
    AssertThrow(status == 0,
                ExcMessage("RestrictedSystem: Epetra error " +
                           std::to_string(status) +
                           " (are the set vectors on the matrix's rows?)"));
    // (Epetra's fused-transfer constructor crashes when a rank keeps no
    // row: the rows move by an ordinary export.)
    Epetra_CrsMatrix balanced(Copy, *balanced_map, 0);
    status += balanced.Export(natural, *to_balanced, Add);
    status += balanced.FillComplete(*balanced_map, *balanced_map);
    AssertThrow(status == 0,
                ExcMessage("RestrictedSystem: Epetra error " +
                           std::to_string(status) + " in the export"));
    restricted.reinit(balanced, true);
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
      x.trilinos_vector().Export(natural, *to_balanced, Insert);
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
      natural.Import(x.trilinos_vector(), *to_balanced, Insert);
    AssertThrow(status == 0,
                ExcMessage("RestrictedSystem::extend: Epetra error " +
                           std::to_string(status)));
    Epetra_Vector &f = *full.trilinos_vector()(0);
    for (unsigned int k = 0; k < local_rows.size(); ++k)
      f[local_rows[k]] = natural[k];
  }
} // namespace Sable
