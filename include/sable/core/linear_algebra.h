#ifndef sable_core_linear_algebra_h
#define sable_core_linear_algebra_h

#include <deal.II/lac/trilinos_sparse_matrix.h>
#include <deal.II/lac/trilinos_vector.h>

#include <Epetra_CrsMatrix.h>
#include <Epetra_Import.h>
#include <Epetra_Map.h>
#include <Epetra_Vector.h>
#include <memory>
#include <vector>

namespace Sable
{
  /**
   * The rows of @p set (owned entries, 1 or 0) and the rows that @p a
   * couples to them by a nonzero entry (with @p by_pattern, by any entry of
   * its pattern, zero or not): one layer of the matrix's graph around a
   * set (one cell layer for a face stencil), as 1 or 0.
   */
  dealii::TrilinosWrappers::MPI::Vector
  neighbourhood(const dealii::TrilinosWrappers::SparseMatrix &a,
                const dealii::TrilinosWrappers::MPI::Vector  &set,
                const bool by_pattern = false);

  /**
   * Whether every row of @p set (owned entries, 1 or 0) is also one of
   * @p superset. Collective.
   */
  bool
  contains(const dealii::TrilinosWrappers::MPI::Vector &superset,
           const dealii::TrilinosWrappers::MPI::Vector &set);

  /**
   * Make @p copy a fresh copy of @p matrix, for a preconditioner built on
   * it. Always a new pattern, never an update in place: deal.II's
   * copy_from() decides on each rank alone whether the old pattern still
   * fits, ranks that decide differently hand ML inconsistent maps, and
   * ML's set-up then waits forever (seen on 2 ranks in the friction solve
   * and possible in the active set's kept hierarchy). Collective.
   */
  void
  copy_for_preconditioner(const dealii::TrilinosWrappers::SparseMatrix &matrix,
                          dealii::TrilinosWrappers::SparseMatrix       &copy);

  /**
   * A symmetric matrix restricted to a set of its rows (and the same
   * columns), renumbered 0..n-1 and spread evenly over the ranks: the
   * system of an active-set step of the solid-pressure QP, whose rows are
   * the cells that bear load. The mesh partition balances cells; the grains
   * that carry the QP's work may sit on one rank (a bed in the lower half of
   * a box is the first half of the space-filling curve), and a product,
   * smoother sweep or vector update over the rows of empty cells costs as
   * much as over a grain cell's. Here the work follows the rows kept, and
   * each rank gets the same number of them.
   *
   * Rows in @p rows but not in @p coupled keep only their diagonal, so that
   * a preconditioner built for the system of a larger set (same rows) still
   * applies to the smaller one.
   *
   * The pattern holds every entry of the matrix between kept rows (zero
   * where they do not couple) and is rebuilt only when the rows or the
   * matrix's pattern change: the outer iterations of an active-set solve,
   * the steps that keep an AMG hierarchy, and the stick-slip passes of a
   * friction solve only refill the values. (Building it is the costly part:
   * two matrices assembled and moved between ranks.) The entries kept as
   * zero cost in products and smoother sweeps: a padding layer's rows carry
   * a full stencil of zeros; ML's aggregation drops them (its thresholds
   * compare |a_ij| with the diagonals).
   */
  class RestrictedSystem
  {
  public:
    /**
     * Builds the system of @p a on @p rows (owned entries of a vector on
     * the rows of @p a, 1 or 0), with the couplings between rows where
     * @p coupled is 1. @p coupled must be 0 outside @p rows. Collective.
     * When the rows and the pattern of @p a on them are those of the last
     * call, only the values are refilled; otherwise the pattern, the maps
     * and the matrix object are new. With @p block_size > 1 the rows come
     * in blocks of that many consecutive rows (the components of a vector
     * unknown, kept or dropped together), and every rank gets whole blocks
     * (ML's vector AMG needs its local rows in whole blocks). The values
     * are those of @p a times @p scale (scaled as they are copied: a
     * scaling afterwards would be another sweep over them).
     */
    void
    reinit(const dealii::TrilinosWrappers::SparseMatrix &a,
           const dealii::TrilinosWrappers::MPI::Vector  &rows,
           const dealii::TrilinosWrappers::MPI::Vector  &coupled,
           const unsigned int                            block_size = 1,
           const double                                  scale      = 1.);

    /**
     * The restricted matrix. Callers may change its values (not its
     * pattern); the next reinit() overwrites them (a scaling is cheaper
     * given to reinit()).
     */
    dealii::TrilinosWrappers::SparseMatrix &
    matrix()
    {
      return restricted;
    }

    /** A zero vector on the rows of the restricted matrix. */
    dealii::TrilinosWrappers::MPI::Vector
    vector() const;

    /** The entries of @p full on the kept rows, into @p x. */
    void restrict(const dealii::TrilinosWrappers::MPI::Vector &full,
                  dealii::TrilinosWrappers::MPI::Vector       &x) const;

    /** @p x into the kept rows of @p full; its other entries stay. */
    void
    extend(const dealii::TrilinosWrappers::MPI::Vector &x,
           dealii::TrilinosWrappers::MPI::Vector       &full) const;

    /**
     * How many times reinit() has built a new pattern and new maps. While
     * it is unchanged, vectors from vector() keep the layout of the matrix's
     * rows, so callers may keep theirs.
     */
    unsigned int
    builds() const
    {
      return structure_builds;
    }

    /** Number of rows kept, over all ranks. */
    int
    size() const
    {
      return balanced_map ? balanced_map->NumGlobalElements() : 0;
    }

  private:
    unsigned int structure_builds = 0;

    /** Whether @p e has the pattern and @p row_kept the rows of the last
     * build (on this rank). */
    bool
    same_structure(const Epetra_CrsMatrix &e,
                   const Epetra_Vector    &row_kept) const;

    /** The pattern of the restricted matrix and the maps that move it. */
    void
    build_structure(const Epetra_CrsMatrix &e, const Epetra_Vector &row_kept);

    /**
     * The values of the restricted matrix from @p e and @p coupled, times
     * @p scale.
     */
    void
    fill_values(const Epetra_CrsMatrix &e,
                const Epetra_Vector    &coupled,
                const double            scale);

    /**
     * The pattern of a at the last build: the global indices of its rows
     * and columns on this rank, and the starts and local columns of its
     * kept rows.
     */
    std::vector<int> pattern_rows, pattern_cols, pattern_start, pattern_columns;
    /** Columns of a from its rows' owners. */
    std::unique_ptr<Epetra_Import> to_columns;
    /**
     * The kept entries of each kept row (entry_start[k] to
     * entry_start[k+1]), as their place in a's row, their local column in
     * a, and whether they are the diagonal.
     */
    std::vector<int>  entry_start, entry_position, entry_column;
    std::vector<char> entry_diagonal;
    /** The kept entries in that order, and where the restricted matrix
     * stores them (on the balanced rows, in its storage order); not built
     * when entries_in_place. */
    std::unique_ptr<Epetra_Map>    natural_entries, balanced_entries;
    std::unique_ptr<Epetra_Import> from_natural_entries;
    /**
     * Whether the restricted matrix stores, on every rank, exactly that
     * rank's kept entries in their order (no row moved): the refill then
     * writes into it directly.
     */
    bool entries_in_place = false;
    /** Whether the members below describe a complete build. */
    bool built = false;
    /** Rows per block of the last build. */
    unsigned int block = 1;
    /** The values on both (kept between refills). */
    std::unique_ptr<Epetra_Vector> natural_values, balanced_values;
    /** The kept rows in the order of the ranks that own their cells. */
    std::unique_ptr<Epetra_Map> natural_map;
    /** The same numbering, an equal share on each rank. */
    std::unique_ptr<Epetra_Map> balanced_map;
    /** From the natural to the balanced rows (and back, in reverse). */
    std::unique_ptr<Epetra_Import> from_natural;
    /** Local row of @p a of each locally kept row. */
    std::vector<int>                       local_rows;
    dealii::IndexSet                       balanced_rows;
    dealii::TrilinosWrappers::SparseMatrix restricted;
  };
} // namespace Sable

#endif
