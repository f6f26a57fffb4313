#ifndef sable_solid_pressure_qp_h
#define sable_solid_pressure_qp_h

#include <deal.II/dofs/dof_handler.h>
#include <deal.II/lac/trilinos_sparse_matrix.h>
#include <deal.II/lac/trilinos_sparsity_pattern.h>
#include <deal.II/lac/trilinos_vector.h>

#include <sable/core/linear_algebra.h>
#include <sable/granular/granular_solver.h>
#include <sable/mesh/finite_volume_geometry.h>

#include <vector>

namespace Sable
{
  /**
   * The solid-pressure problem of one step, on the DG0 numbering:
   * find p >= 0 with A p - b >= 0 and p^T (A p - b) = 0, the optimality
   * conditions of min 1/2 p^T A p - b^T p over p >= 0. A is assembled face by
   * face as a sum of T_f (e_a - e_b)(e_a - e_b)^T with T_f >= 0, so it is
   * symmetric positive semidefinite by construction (doc/theory.md).
   */
  template <int dim>
  class QuadraticProgram
  {
  public:
    /** Set up the sparsity of A for the current mesh. */
    void
    reinit(const dealii::DoFHandler<dim>   &dof_handler,
           const FiniteVolumeGeometry<dim> &geometry);

    /** Assemble A and b from the face transmissibilities of @p system. */
    void
    assemble(const PressureSystem<dim> &system);

    /**
     * The dimensionless complementarity residual
     * || min(p / p_ref, (A p - b) / (V phi_max)) ||_inf over all ranks.
     */
    double
    residual(const dealii::TrilinosWrappers::MPI::Vector &p) const;

    /** The assembled matrix A. */
    dealii::TrilinosWrappers::SparseMatrix matrix;
    /** b, owned entries. */
    dealii::TrilinosWrappers::MPI::Vector rhs;
    /** V phi_max per cell: the scale of A p - b. */
    dealii::TrilinosWrappers::MPI::Vector volume_scale;
    /** The diagonal of A. */
    dealii::TrilinosWrappers::MPI::Vector diagonal;

    /** p_ref = phi_max rho_s |g| H, in Pa. */
    double p_ref = 1;
    /** phi_max. */
    double phi_max = 0.6;

    /** The geometry the problem lives on. */
    const FiniteVolumeGeometry<dim> *geometry = nullptr;

    /** The MPI communicator. */
    MPI_Comm communicator = MPI_COMM_WORLD;

    /** Incremented by every reinit(): solvers drop what they keep per mesh. */
    unsigned int generation = 0;

    /**
     * One level of the nested coarsenings of the cells that a coarse-to-fine
     * start solves on: level l + 1 merges the owned entries of level l
     * (level 0: the cells) whose cells share an ancestor one generation
     * further up, so level 1 joins siblings, level 2 the cells of one
     * grandparent on a uniform mesh, and so on to the coarse mesh (on an
     * adaptive mesh the generations count from each cell, so an aggregate
     * may join cells of different sizes). Aggregates never straddle ranks.
     */
    struct Coarsening
    {
      /** The owned aggregates of this level, globally numbered. */
      dealii::IndexSet owned;
      /** For each owned entry of the finer level, in order, its aggregate. */
      std::vector<dealii::types::global_dof_index> aggregate_of;
    };

    /** The coarsenings from the finest (index 0: the cells' aggregates). */
    std::vector<Coarsening> coarsenings;

  private:
    /** Build the coarsenings of the cells of @p dof_handler. */
    void
    make_coarsenings(const dealii::DoFHandler<dim> &dof_handler);

    dealii::TrilinosWrappers::SparsityPattern sparsity;
    const PressureSystem<dim>                *system = nullptr;
    /** Where assemble() writes A (FiniteVolumeGeometry::locate_entries()). */
    typename FiniteVolumeGeometry<dim>::MatrixEntries entries;
    /**
     * Each local cell's diagonal as assemble() sums it, complete (and used)
     * on the owned cells only. Its storage is kept between calls: a vector
     * the size of the mesh allocated each step costs its page faults.
     */
    std::vector<double> diagonal_sum;
  };

  /**
   * || min(p / p_ref, lambda / volume_scale) ||_inf over all ranks, with
   * lambda = A p - b given: the dimensionless complementarity residual of
   * QuadraticProgram::residual() for any A, b (also a coarse level's).
   */
  double
  complementarity_residual(
    const dealii::TrilinosWrappers::MPI::Vector &p,
    const dealii::TrilinosWrappers::MPI::Vector &lambda,
    const dealii::TrilinosWrappers::MPI::Vector &volume_scale,
    const double                                 p_ref);

  /**
   * The result of one QP solve, as the statistics report it.
   */
  struct QPResult
  {
    unsigned int iterations = 0;
    /** Inner linear-solver iterations summed over the outer ones (CG). */
    unsigned int linear_iterations = 0;
    double       residual          = 0;
    bool         converged         = false;
    /** What the solver did beyond the obvious (polishing, a fallback). */
    std::string note;

    /**
     * Add the iteration counts of an @p earlier solve of the same step (a
     * fallback's first try, an earlier coupling pass) to this result.
     */
    void
    add_iterations_of(const QPResult &earlier)
    {
      iterations += earlier.iterations;
      linear_iterations += earlier.linear_iterations;
    }
  };
} // namespace Sable

#endif
