#include <deal.II/base/mpi.h>
#include <deal.II/lac/solver_cg.h>
#include <deal.II/lac/solver_control.h>
#include <deal.II/lac/trilinos_precondition.h>

#include <sable/solid_pressure/solver.h>

#include <memory>

namespace Sable
{
  using namespace dealii;

  /**
   * Primal-dual active set (a semismooth Newton method for
   * min(p, A p - b) = 0, as in deal.II step-41), distributed: each outer
   * iteration guesses the set P where p > 0 from p - (A p - b)/diag(A) > 0,
   * solves A_PP p_P = b_P with p = 0 elsewhere by CG preconditioned with
   * Trilinos ML AMG, and stops when the set no longer changes and the
   * residual is below the tolerance. Warm-started from the last step's p_s,
   * so in a steady flow it needs one or two outer iterations; a cold start
   * (p = 0) begins from the cells the predictor leaves packed.
   */
  template <int dim>
  class ActiveSetSolver : public SolidPressureSolver<dim>
  {
  public:
    /** Declare the entries of subsection "Active set". */
    static void
    declare_parameters(ParameterHandler &prm)
    {
      prm.declare_entry("Maximum outer iterations",
                        "50",
                        Patterns::Integer(1),
                        "Active-set updates before giving up.");
      prm.declare_entry("Linear tolerance",
                        "1e-12",
                        Patterns::Double(0., 1.),
                        "Relative tolerance of the inner CG solves.");
      prm.declare_entry("Preconditioner reuse",
                        "0.02",
                        Patterns::Double(0., 1.),
                        "Keep the AMG hierarchy while the active set differs "
                        "from the one it was built for in at most this "
                        "fraction of the cells (0: rebuild every time).");
      prm.declare_entry("Residual target",
                        "1e-10",
                        Patterns::Double(0., 1.),
                        "Complementarity residual at which the outer loop "
                        "stops once the set is unchanged (dimensionless).");
    }

    void
    parse_parameters(ParameterHandler &prm) override
    {
      max_outer      = prm.get_integer("Maximum outer iterations");
      lin_tol        = prm.get_double("Linear tolerance");
      target         = prm.get_double("Residual target");
      reuse_fraction = prm.get_double("Preconditioner reuse");
    }

    std::string
    describe() const override
    {
      return "active set (primal-dual, AMG-CG inner solves, distributed)";
    }

    QPResult
    solve(const QuadraticProgram<dim>   &qp,
          TrilinosWrappers::MPI::Vector &p) override
    {
      const auto    &geometry = *qp.geometry;
      const MPI_Comm comm     = qp.communicator;
      QPResult       result;

      TrilinosWrappers::MPI::Vector lambda(qp.rhs), rhs(qp.rhs),
        ghosted(geometry.owned_dofs, geometry.relevant_dofs, comm);
      std::vector<bool> mask(geometry.cells.size(), false);

      // From a cold start (p = 0) the set would grow by about one cell layer
      // per iteration; start instead from every cell that the predictor
      // leaves (nearly) packed, which is where p > 0 in a packed bed.
      const bool cold = p.linfty_norm() == 0;

      for (unsigned int outer = 1; outer <= max_outer; ++outer)
        {
          qp.matrix.vmult(lambda, p);
          lambda -= qp.rhs;
          // The new guess of P, with the ghost entries of the indicator.
          TrilinosWrappers::MPI::Vector indicator(qp.rhs);
          for (const auto i : geometry.owned_dofs)
            indicator[i] =
              (p[i] - lambda[i] / qp.diagonal[i] > 0 ||
                   (cold && outer == 1 &&
                    qp.rhs[i] > -packed_guess * qp.volume_scale[i]) ?
                 1. :
                 0.);
          indicator.compress(VectorOperation::insert);
          ghosted              = indicator;
          unsigned int changes = 0;
          for (unsigned int c = 0; c < geometry.cells.size(); ++c)
            {
              const bool in = ghosted[geometry.cells[c].dof] > 0.5;
              if (geometry.cells[c].owned && in != mask[c])
                ++changes;
              mask[c] = in;
            }
          changes = Utilities::MPI::sum(changes, comm);
          if (outer > 1 && changes == 0)
            {
              result.residual = qp.residual(p);
              if (result.residual <= target)
                {
                  result.converged  = true;
                  result.iterations = outer - 1;
                  break;
                }
            }

          qp.assemble_masked(mask, active_matrix);
          // Solve (s A) p = s b with s = 1 / max diag(A) over the free rows
          // (an empty cell's diagonal is of another scale): the same p, but
          // entries of order one. ML's aggregation and smoothers are not
          // scale invariant: on the raw matrix (entries ~ dt^2 / rho, 1e-12
          // here) AMG-CG needed 84-179 iterations, growing with the mesh;
          // scaled, 16-19 at every size (doc/performance.md).
          const double largest = qp.largest_diagonal(mask);
          const double scale   = largest > 0 ? 1. / largest : 1.;
          active_matrix *= scale;
          unsigned int n_active = 0;
          for (unsigned int c = 0; c < geometry.cells.size(); ++c)
            if (geometry.cells[c].owned)
              {
                const auto i = geometry.cells[c].dof;
                rhs[i]       = mask[c] ? scale * qp.rhs[i] : 0.;
                n_active += mask[c];
              }
          rhs.compress(VectorOperation::insert);
          n_active = Utilities::MPI::sum(n_active, comm);
          if (n_active == 0)
            {
              p = 0;
              continue;
            }
          // Reuse the AMG hierarchy while the set changes in few cells (it
          // stays a good preconditioner of the nearby matrix); rebuild it on
          // a new mesh, a larger change, or when CG fails with it.
          unsigned int changed_since_setup = 0;
          if (amg && amg_generation == qp.generation)
            for (unsigned int c = 0; c < geometry.cells.size(); ++c)
              changed_since_setup +=
                geometry.cells[c].owned && mask[c] != amg_mask[c];
          changed_since_setup = Utilities::MPI::sum(changed_since_setup, comm);
          const bool reuse =
            amg && amg_generation == qp.generation &&
            changed_since_setup <= reuse_fraction * qp.rhs.size();
          bool solved = false;
          for (unsigned int attempt = 0; attempt < 2 && !solved; ++attempt)
            {
              if (!reuse || attempt > 0)
                {
                  amg_matrix.copy_from(active_matrix);
                  amg = std::make_unique<TrilinosWrappers::PreconditionAMG>();
                  TrilinosWrappers::PreconditionAMG::AdditionalData data;
                  data.elliptic = true;
                  amg->initialize(amg_matrix, data);
                  amg_mask       = mask;
                  amg_generation = qp.generation;
                  ++setups;
                }
              SolverControl                           control(2000,
                                    std::max(lin_tol * rhs.l2_norm(), 1e-300));
              SolverCG<TrilinosWrappers::MPI::Vector> cg(control);
              const TrilinosWrappers::MPI::Vector     start(p);
              try
                {
                  cg.solve(active_matrix, p, rhs, *amg);
                  solved = true;
                }
              catch (const std::exception &)
                {
                  p = start;
                  if (!reuse || attempt > 0)
                    break;
                }
            }
          if (!solved)
            {
              result.note = "inner CG did not converge";
              break;
            }
          for (const auto i : geometry.owned_dofs)
            p[i] = std::max(static_cast<double>(p[i]), 0.);
          p.compress(VectorOperation::insert);
          result.iterations = outer;
        }
      result.residual = qp.residual(p);
      if (!result.converged)
        result.converged = result.residual <= target;
      if (!result.converged && result.note.empty())
        result.note = "active set did not settle in " +
                      std::to_string(max_outer) + " iterations";
      return result;
    }

    void
    clear_cache() override
    {
      amg.reset();
      amg_mask.clear();
    }

  private:
    unsigned int max_outer = 50;
    /** phi~ >= phi_max (1 - this) counts as packed for a cold start. */
    static constexpr double        packed_guess = 1e-3;
    double                         lin_tol      = 1e-12;
    double                         target       = 1e-10;
    TrilinosWrappers::SparseMatrix active_matrix;
    double                         reuse_fraction = 0.02;
    /** The AMG hierarchy, the matrix it was built on, and for which set. */
    std::unique_ptr<TrilinosWrappers::PreconditionAMG> amg;
    TrilinosWrappers::SparseMatrix                     amg_matrix;
    std::vector<bool>                                  amg_mask;
    unsigned int                                       amg_generation = 0;

  public:
    /** Number of AMG set-ups so far (for the benchmark). */
    unsigned int setups = 0;
  };
} // namespace Sable

SABLE_REGISTER_PLUGIN(Sable::SolidPressureSolver,
                      Sable::ActiveSetSolver,
                      "active set",
                      "primal-dual active set with AMG-CG, distributed, "
                      "warm-started")
