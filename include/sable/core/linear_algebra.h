#ifndef sable_core_linear_algebra_h
#define sable_core_linear_algebra_h

#include <deal.II/lac/trilinos_sparse_matrix.h>
#include <deal.II/lac/trilinos_vector.h>

namespace Sable
{
  /**
   * Into @p m, @p a with the rows and columns where @p free (owned entries,
   * 1 or 0) is 0 replaced by their diagonal, storing only the diagonal and
   * the nonzero entries kept: symmetric positive semidefinite when @p a is.
   * This is the matrix of an active-set step of the solid-pressure QP; with
   * @p free all 1 it drops the stored zeros of a matrix assembled on a fixed
   * pattern. Either way the row of an empty cell costs one entry, not a
   * stencil, in every product and smoother sweep, so that the work follows
   * the grains (which the partition balances) rather than the cells. The
   * row and column maps stay those of @p a, so a preconditioner built for
   * an earlier @p m still applies.
   */
  void
  mask_matrix(const dealii::TrilinosWrappers::SparseMatrix &a,
              const dealii::TrilinosWrappers::MPI::Vector  &free,
              dealii::TrilinosWrappers::SparseMatrix       &m);
} // namespace Sable

#endif
