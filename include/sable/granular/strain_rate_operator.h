#ifndef sable_granular_strain_rate_operator_h
#define sable_granular_strain_rate_operator_h

#include <deal.II/base/array_view.h>
#include <deal.II/base/index_set.h>
#include <deal.II/base/tensor.h>
#include <deal.II/lac/full_matrix.h>
#include <deal.II/lac/trilinos_sparse_matrix.h>
#include <deal.II/lac/trilinos_sparsity_pattern.h>
#include <deal.II/lac/trilinos_vector.h>

#include <sable/mesh/finite_volume_geometry.h>

#include <vector>

namespace Sable
{
  /**
   * The deviatoric strain rate of the cell velocities, and the matrix of a
   * viscous stress 2 eta D' on it: the discrete operator of a frictional
   * stress tau = mu p_s D'/|D'| treated by Kacanov's method (eta lagged
   * from the last pass).
   *
   * Every owned cell c has a least-squares velocity gradient over the
   * centroids of its face neighbours that carry grains (weights
   * 1/|x_n - x_c|^2, exact for linear fields). The energy of cell c is
   *
   *   V_c eta_c ( D'_c : D'_c + alpha mean_n |v_n - v_c - G_c (x_n - x_c)|^2
   *                                    / |x_n - x_c|^2 ),
   *
   * D'_c = dev sym G_c. Both terms vanish on rigid motions (so a drum's bed
   * turns without friction) and on uniform dilation (which p_s owns); the
   * second, the residual of the fit, vanishes on every linear field and
   * controls the checkerboard modes that a centred gradient does not see.
   * Its Hessian, sum_c 2 V_c eta_c (B_c^T B_c + alpha R_c^T R_c), is
   * symmetric positive semidefinite by construction and couples the dim
   * components of a cell and its neighbours' neighbours (dim x dim blocks
   * on the two-ring of the face graph). The owner of c adds its energy,
   * also into the rows of ghost neighbours.
   *
   * The unknowns are numbered dim * (cell dof) + component, so that a
   * cell's components are consecutive and on its owner.
   */
  template <int dim>
  class StrainRateOperator
  {
  public:
    /**
     * The index sets and the sparsity of @p geometry's mesh (every face
     * neighbour in every stencil, whichever carry grains later).
     */
    void
    reinit(const FiniteVolumeGeometry<dim> &geometry);

    /**
     * The stencils and gradient weights of the owned cells, over the
     * neighbours n with @p member[n] (cells that carry grains). A cell
     * whose members do not span the space (fewer than dim independent
     * directions) has no gradient.
     */
    void
    update_stencils(const FiniteVolumeGeometry<dim> &geometry,
                    const std::vector<char>         &member);

    /** Whether owned cell @p c has a gradient (see update_stencils()). */
    bool
    has_gradient(const unsigned int c) const
    {
      return start[c + 1] > start[c];
    }

    /** The cells of the stencil of owned cell @p c (c first). */
    dealii::ArrayView<const unsigned int>
    stencil(const unsigned int c) const
    {
      return dealii::make_array_view(members.cbegin() + start[c],
                                     members.cbegin() + start[c + 1]);
    }

    /**
     * The deviatoric strain rate dev sym G of owned cell @p c, for cell
     * velocities @p velocity (ghosts valid); zero without a gradient.
     */
    dealii::Tensor<2, dim>
    deviatoric_strain_rate(
      const unsigned int                         c,
      const std::vector<dealii::Tensor<1, dim>> &velocity) const;

    /**
     * Add the Hessian of cell @p c's energy with viscosity @p eta (a
     * viscous stress 2 eta D') and fit-residual factor @p alpha into
     * @p matrix (built on sparsity()).
     */
    void
    add_cell(const FiniteVolumeGeometry<dim>        &geometry,
             const unsigned int                      c,
             const double                            eta,
             const double                            alpha,
             dealii::TrilinosWrappers::SparseMatrix &matrix) const;

    /**
     * Prepare add_prepared_cell() for @p matrix (built on the pattern
     * #sparsity and compressed) and the owned cells with @p assembled[c]:
     * the Hessian of each one's energy per unit viscosity (what add_cell()
     * computes) and where each of its entries sits in the matrix's
     * storage. Call after update_stencils(); valid until the next
     * update_stencils(), a reinit of @p matrix or another geometry. The
     * stencils depend on the mesh and on which cells carry grains, not on
     * the viscosities, so one preparation serves all the passes of a
     * friction solve.
     */
    void
    prepare_assembly(const FiniteVolumeGeometry<dim>              &geometry,
                     const double                                  alpha,
                     const dealii::TrilinosWrappers::SparseMatrix &matrix,
                     const std::vector<char>                      &assembled);

    /**
     * Add the Hessian of owned cell @p c's energy with viscosity @p eta
     * into @p matrix, the one prepare_assembly() was given (and @p c one of
     * its cells, or a cell without a gradient, which adds nothing): the
     * same values as add_cell() with that preparation's alpha, in the same
     * order, but written into the matrix's storage directly (its rows on
     * other ranks through SparseMatrix::add()). This bypasses deal.II's
     * record of the last operation: call compress(VectorOperation::add)
     * afterwards, as after add().
     */
    void
    add_prepared_cell(const unsigned int                      c,
                      const double                            eta,
                      dealii::TrilinosWrappers::SparseMatrix &matrix) const;

    /** The global row of component @p d of the cell with dof @p dof. */
    static dealii::types::global_dof_index
    row(const dealii::types::global_dof_index dof, const unsigned int d)
    {
      return dim * dof + d;
    }

    /** The owned rows (dim per owned cell). */
    dealii::IndexSet owned;
    /** The owned and ghost rows. */
    dealii::IndexSet relevant;
    /** The pattern of the operator plus a mass on every row. */
    dealii::TrilinosWrappers::SparsityPattern sparsity;

  private:
    /**
     * The stencils (CSR over the local cells, empty for ghosts and for
     * cells without a gradient): the cells, their centroids' offsets
     * from c's (zero for c), and the weights g_k with
     * G_c = sum_k v_k (x) g_k.
     */
    std::vector<unsigned int>           start, members;
    std::vector<dealii::Tensor<1, dim>> offsets, weights;

    /**
     * The Hessian of cell @p c's energy per unit viscosity and volume,
     * without the factor 2 V_c (row-major, m dim x m dim for m members),
     * and the global rows of its members' components.
     */
    void
    local_hessian(const FiniteVolumeGeometry<dim>              &geometry,
                  const unsigned int                            c,
                  const double                                  alpha,
                  dealii::FullMatrix<double>                   &hessian,
                  std::vector<dealii::types::global_dof_index> &indices) const;

    /**
     * What prepare_assembly() keeps, per prepared cell (CSR over the local
     * cells, empty for the others): the local Hessians (row-major), the
     * position of each entry in the matrix's values (-1 in a row owned by
     * another rank), and 2 V_c; the stencils' global rows (offsets dim
     * start[c]).
     */
    std::vector<std::size_t>                     hessian_start;
    std::vector<double>                          hessians;
    std::vector<int>                             slots;
    std::vector<dealii::types::global_dof_index> stencil_rows;
    std::vector<double>                          twice_volume;
    /**
     * The storage prepare_assembly() found, checked by every
     * add_prepared_cell() (a matrix reinitialised since would be written
     * through a stale pointer).
     */
    const double *prepared_values   = nullptr;
    int           prepared_nonzeros = 0;
    /** A row of values for a row on another rank. */
    mutable std::vector<double> row_buffer;
  };
} // namespace Sable

#endif
