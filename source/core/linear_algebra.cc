#include <deal.II/base/exceptions.h>

#include <sable/core/linear_algebra.h>

#include <Epetra_CrsMatrix.h>
#include <Epetra_Import.h>
#include <Epetra_Vector.h>
#include <string>
#include <vector>

namespace Sable
{
  using namespace dealii;

  // On the Epetra rows, with the set imported to the column map for the
  // off-rank columns; the pattern is rebuilt, the maps stay.
  void
  mask_matrix(const TrilinosWrappers::SparseMatrix &a,
              const TrilinosWrappers::MPI::Vector  &free,
              TrilinosWrappers::SparseMatrix       &m)
  {
    const Epetra_CrsMatrix &e = a.trilinos_matrix();
    Epetra_Vector           column_free(e.ColMap());
    int                  status = column_free.Import(*free.trilinos_vector()(0),
                                    Epetra_Import(e.ColMap(), e.RowMap()),
                                    Insert);
    const Epetra_Vector &row_free = *free.trilinos_vector()(0);
    // Whether entry k of local row r stays.
    auto keep = [&](const int r, const int column, const double value) {
      return e.GCID64(column) == e.GRID64(r) ||
             (row_free[r] > 0.5 && column_free[column] > 0.5 && value != 0);
    };
    std::vector<int> lengths(e.NumMyRows(), 0);
    for (int r = 0; r < e.NumMyRows(); ++r)
      {
        int     n;
        double *values;
        int    *columns;
        e.ExtractMyRowView(r, n, values, columns);
        for (int k = 0; k < n; ++k)
          lengths[r] += keep(r, columns[k], values[k]);
      }
    Epetra_CrsMatrix masked(Copy, e.RowMap(), e.ColMap(), lengths.data(), true);
    std::vector<int> kept_columns;
    std::vector<double> kept_values;
    for (int r = 0; r < e.NumMyRows(); ++r)
      {
        int     n;
        double *values;
        int    *columns;
        e.ExtractMyRowView(r, n, values, columns);
        kept_columns.clear();
        kept_values.clear();
        for (int k = 0; k < n; ++k)
          if (keep(r, columns[k], values[k]))
            {
              kept_columns.push_back(columns[k]);
              kept_values.push_back(values[k]);
            }
        status += masked.InsertMyValues(r,
                                        kept_columns.size(),
                                        kept_values.data(),
                                        kept_columns.data());
      }
    status += masked.FillComplete(e.DomainMap(), e.RangeMap());
    AssertThrow(status == 0,
                ExcMessage("mask_matrix: Epetra error " +
                           std::to_string(status) +
                           " (is the set vector on the matrix's rows?)"));
    m.reinit(masked, true);
  }
} // namespace Sable
