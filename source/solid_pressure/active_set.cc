#include <deal.II/base/array_view.h>
#include <deal.II/base/mpi.h>
#include <deal.II/lac/solver_cg.h>
#include <deal.II/lac/solver_control.h>
#include <deal.II/lac/trilinos_precondition.h>

#include <sable/core/linear_algebra.h>
#include <sable/solid_pressure/solver.h>

#include <array>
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
   * residual is below the tolerance. Warm-started from the last step's p_s
   * and its set: the first guess also keeps every cell where that p_s > 0,
   * so in a steady flow it needs one or two outer iterations. A cold start
   * (p = 0) begins either from the cells the predictor leaves packed or from
   * the solution of the same QP on nested coarsenings of the mesh (Galerkin
   * A_c = R A R^T with R merging sibling cells), solved coarse to fine.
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
      prm.declare_entry(
        "Cold start",
        "packed cells",
        Patterns::Selection("packed cells|nested"),
        "Where a solve from p_s = 0 (the first step, or after the grains "
        "have all left) starts. packed cells: the first set is every cell "
        "the predictor leaves within 0.1% of phi_max, which is where p_s > 0 "
        "in a bed at rest. nested: the QP is first solved on the coarsenings "
        "of the mesh (sibling cells merged, Galerkin matrices), coarsest "
        "first, each solution the start of the next finer; on the coarsest "
        "level from the packed cells. Both give the same p_s; "
        "doc/performance.md compares their cost.");
    }

    void
    parse_parameters(ParameterHandler &prm) override
    {
      max_outer      = prm.get_integer("Maximum outer iterations");
      lin_tol        = prm.get_double("Linear tolerance");
      target         = prm.get_double("Residual target");
      reuse_fraction = prm.get_double("Preconditioner reuse");
      nested         = prm.get("Cold start") == "nested";
    }

    std::string
    describe() const override
    {
      return std::string("active set (primal-dual, AMG-CG inner solves, "
                         "distributed") +
             (nested ? ", nested cold start)" : ")");
    }

    QPResult
    solve(const QuadraticProgram<dim>   &qp,
          TrilinosWrappers::MPI::Vector &p) override
    {
      QPResult result;
      Level    fine;
      fine.matrix       = &qp.matrix;
      fine.rhs          = qp.rhs;
      fine.diagonal     = qp.diagonal;
      fine.volume_scale = qp.volume_scale;
      fine.cache        = &cache;
      if (cache.generation != qp.generation)
        {
          cache.amg.reset();
          cache.mask       = TrilinosWrappers::MPI::Vector();
          cache.set        = TrilinosWrappers::MPI::Vector();
          cache.generation = qp.generation;
        }

      const bool cold = p.linfty_norm() == 0;
      if (cold && nested && !qp.coarsenings.empty())
        {
          // Build the coarse levels (Galerkin), solve the coarsest from its
          // packed cells, and prolong each solution as the next start.
          std::vector<Level> levels(qp.coarsenings.size());
          const Level       *finer = &fine;
          for (unsigned int l = 0; l < levels.size(); ++l)
            {
              coarsen(*finer,
                      qp.coarsenings[l],
                      qp.communicator,
                      qp.p_ref,
                      levels[l]);
              finer = &levels[l];
            }
          std::vector<TrilinosWrappers::MPI::Vector> q(levels.size());
          bool                                       failed = false;
          for (unsigned int l = levels.size(); l-- > 0 && !failed;)
            {
              q[l].reinit(levels[l].rhs);
              if (l + 1 < levels.size())
                levels[l + 1].prolongation.vmult(q[l], q[l + 1]);
              QPResult coarse;
              solve_level(levels[l],
                          qp.p_ref,
                          l + 1 == levels.size() ? FirstSet::packed_cells :
                                                   FirstSet::newton,
                          -1,
                          q[l],
                          coarse);
              result.linear_iterations += coarse.linear_iterations;
              failed = !coarse.note.empty();
            }
          // A coarse level that fails (its CG, or no settled set) only costs
          // the start: the fine level then begins from the packed cells, as
          // it does when the coarse answer is zero.
          if (failed)
            p = 0;
          else
            levels[0].prolongation.vmult(p, q[0]);
          solve_level(fine,
                      qp.p_ref,
                      p.linfty_norm() == 0 ? FirstSet::packed_cells :
                                             FirstSet::newton,
                      target,
                      p,
                      result);
        }
      else
        solve_level(fine,
                    qp.p_ref,
                    cold ? FirstSet::packed_cells : FirstSet::last_set,
                    target,
                    p,
                    result);

      // A converged loop has just measured the residual of this p.
      if (!result.converged)
        {
          result.residual  = residual(fine, qp.p_ref, p);
          result.converged = result.residual <= target;
        }
      if (!result.converged && result.note.empty())
        result.note = "active set did not settle in " +
                      std::to_string(max_outer) + " iterations";
      return result;
    }

    void
    clear_cache() override
    {
      cache.amg.reset();
    }

  private:
    /** The AMG hierarchy kept between steps on the finest level. */
    struct AMGCache
    {
      /**
       * The matrix it was built on (declared first: the hierarchy refers to
       * it, so it must go last), its rows (1: in the system) and the set
       * (1 where free) it had.
       */
      TrilinosWrappers::SparseMatrix                     matrix;
      TrilinosWrappers::MPI::Vector                      mask, set;
      std::unique_ptr<TrilinosWrappers::PreconditionAMG> amg;
      unsigned int                                       generation = 0;
      /** The system of the last outer iteration on this level. */
      RestrictedSystem system;
    };

    /** One level of the QP: the fine one or a Galerkin coarsening. */
    struct Level
    {
      const TrilinosWrappers::SparseMatrix *matrix = nullptr;
      TrilinosWrappers::MPI::Vector         rhs, diagonal, volume_scale;
      /** The coarse matrix R A R^T (coarse levels own theirs). */
      TrilinosWrappers::SparseMatrix coarse_matrix;
      /** From this level to the next finer: R^T, one 1 per fine row. */
      TrilinosWrappers::SparseMatrix prolongation;
      /** Where the AMG hierarchy is kept (finest level only). */
      AMGCache *cache = nullptr;
    };

    /** The level below @p finer by the merging @p coarsening. */
    static void
    coarsen(const Level                                      &finer,
            const typename QuadraticProgram<dim>::Coarsening &coarsening,
            const MPI_Comm                                    comm,
            const double                                      p_ref,
            Level                                            &coarse)
    {
      const IndexSet &fine_owned = finer.rhs.locally_owned_elements();
      TrilinosWrappers::SparsityPattern pattern(fine_owned,
                                                coarsening.owned,
                                                comm,
                                                1);
      unsigned int                      k = 0;
      for (const auto i : fine_owned)
        pattern.add(i, coarsening.aggregate_of[k++]);
      pattern.compress();
      coarse.prolongation.reinit(pattern);
      k = 0;
      for (const auto i : fine_owned)
        coarse.prolongation.set(i, coarsening.aggregate_of[k++], 1.);
      coarse.prolongation.compress(VectorOperation::insert);
      TrilinosWrappers::SparseMatrix ap;
      finer.matrix->mmult(ap, coarse.prolongation);
      coarse.prolongation.Tmmult(coarse.coarse_matrix, ap);
      coarse.matrix = &coarse.coarse_matrix;
      coarse.rhs.reinit(coarsening.owned, comm);
      coarse.volume_scale.reinit(coarse.rhs);
      coarse.diagonal.reinit(coarse.rhs);
      coarse.prolongation.Tvmult(coarse.rhs, finer.rhs);
      coarse.prolongation.Tvmult(coarse.volume_scale, finer.volume_scale);
      // An aggregate without coupling to the rest (a clump of grains in its
      // empty halo, away from walls) has 1^T A 1 = 0 up to round-off: give
      // it the diagonal of an isolated cell, as the fine assembly does.
      TrilinosWrappers::MPI::Vector members(coarse.rhs);
      coarse.prolongation.Tvmult(members, finer.diagonal);
      bool degenerate = false;
      for (const auto i : coarsening.owned)
        if (coarse.coarse_matrix.diag_element(i) <= 1e-10 * members[i])
          {
            coarse.coarse_matrix.set(i, i, coarse.volume_scale[i] / p_ref);
            degenerate = true;
          }
      if (Utilities::MPI::logical_or(degenerate, comm))
        coarse.coarse_matrix.compress(VectorOperation::insert);
      for (const auto i : coarsening.owned)
        coarse.diagonal[i] = coarse.coarse_matrix.diag_element(i);
      coarse.diagonal.compress(VectorOperation::insert);
    }

    /**
     * The dimensionless complementarity residual
     * || min(p / p_ref, (A p - b) / (V phi_max)) ||_inf on @p level.
     */
    static double
    residual(const Level                         &level,
             const double                         p_ref,
             const TrilinosWrappers::MPI::Vector &p)
    {
      TrilinosWrappers::MPI::Vector lambda(level.rhs);
      level.matrix->vmult(lambda, p);
      lambda -= level.rhs;
      return complementarity_residual(p, lambda, level.volume_scale, p_ref);
    }

    /** What the first set guess of solve_level() joins to the Newton one. */
    enum class FirstSet
    {
      /** The (nearly) packed cells: a cold start. */
      packed_cells,
      /** Nothing: a start prolonged from a coarser level. */
      newton,
      /** The cells where the start p > 0: the last step's set. */
      last_set
    };

    /**
     * The outer loop on one level from the start @p p, with the first set
     * @p first. @p stop: the residual at which to stop once the set is
     * unchanged (negative: stop as soon as it is unchanged, for a coarse
     * level's start).
     */
    void
    solve_level(const Level                   &level,
                const double                   p_ref,
                const FirstSet                 first,
                const double                   stop,
                TrilinosWrappers::MPI::Vector &p,
                QPResult                      &result)
    {
      const unsigned int n_local = level.rhs.locally_owned_size();
      const MPI_Comm     comm    = level.rhs.get_mpi_communicator();
      // The loops below read p and the level's vectors by local position.
      AssertThrow(p.trilinos_partitioner().SameAs(
                    level.rhs.trilinos_partitioner()),
                  ExcMessage("active set: p_s is not on the QP's rows"));
      // (free and rhs are written through the local storage only, and lambda
      // by whole-vector operations, so none needs a compress(): that is a
      // collective exchange each time.)
      TrilinosWrappers::MPI::Vector lambda(level.rhs), rhs(level.rhs),
        free(level.rhs);
      // The finest level keeps its system between steps: while its rows stay
      // (those of a kept hierarchy), a new set only refills the values.
      RestrictedSystem  local_system;
      RestrictedSystem &system =
        level.cache ? level.cache->system : local_system;
      AMGCache *const               c = level.cache;
      TrilinosWrappers::MPI::Vector x, b;
      unsigned int                  vectors_of = 0; // builds() of x and b
      for (unsigned int outer = 1; outer <= max_outer; ++outer)
        {
          level.matrix->vmult(lambda, p);
          lambda -= level.rhs;
          // The new guess of P. From a cold start the set would grow by
          // about one cell layer per iteration; begin instead from every
          // cell that the predictor leaves (nearly) packed. From a warm
          // start the first guess is the Newton guess joined with the last
          // step's set (p > 0): just after a release the Newton guess drops
          // the top layer, which the next iteration takes back, and the
          // kept AMG hierarchy, built with that layer, then preconditions a
          // matrix without it (36 CG iterations instead of 16 in the 512^2
          // bed of doc/performance.md, and a second solve).
          //
          // The same pass compares the guess with the set of a kept AMG
          // hierarchy: it is reused while the set changes in few cells (it
          // stays a good preconditioner of the nearby matrix), and rebuilt
          // on a new mesh, a larger change, or when CG fails with it. The
          // system of a hierarchy kept has a layer of cells around its set
          // (with their diagonal only), so that a set that grows by a cell
          // still fits it.
          const bool kept    = c && c->amg;
          double     largest = 0;
          // changes, n_free, differ (from the kept set), outside (its rows)
          std::array<unsigned int, 4> counts{};
          // (Through the local storage: these loops run over every cell in
          // each iteration, and a global-index lookup per entry cost more
          // than the arithmetic.)
          {
            const double *const pp = p.begin(), *const lp = lambda.begin(),
                                *const dp = level.diagonal.begin(),
                                *const bp = level.rhs.begin(),
                                *const vp = level.volume_scale.begin(),
                                *const sp = kept ? c->set.begin() : nullptr,
                                *const mp = kept ? c->mask.begin() : nullptr;
            double *const              fp = free.begin();
            for (unsigned int k = 0; k < n_local; ++k)
              {
                const bool in =
                  pp[k] - lp[k] / dp[k] > 0 ||
                  (outer == 1 && (first == FirstSet::packed_cells ?
                                    bp[k] > -packed_guess * vp[k] :
                                    first == FirstSet::last_set && pp[k] > 0));
                counts[0] += in != (fp[k] > 0.5);
                fp[k] = in ? 1. : 0.;
                counts[1] += in;
                if (in)
                  largest = std::max(largest, dp[k]);
                if (kept)
                  {
                    counts[2] += in != (sp[k] > 0.5);
                    counts[3] += in && !(mp[k] > 0.5);
                  }
              }
          }
          Utilities::MPI::sum(ArrayView<const unsigned int>(counts),
                              comm,
                              ArrayView<unsigned int>(counts));
          const unsigned int changes = counts[0], n_free = counts[1];
          largest = Utilities::MPI::max(largest, comm);
          if (outer > 1 && changes == 0)
            {
              // lambda is A p - b of this p: no second product.
              result.residual =
                complementarity_residual(p, lambda, level.volume_scale, p_ref);
              if (result.residual <= stop || stop < 0)
                {
                  result.converged  = true;
                  result.iterations = outer - 1;
                  break;
                }
            }
          if (n_free == 0)
            {
              p = 0;
              continue;
            }

          const bool reuse = kept && counts[3] == 0 &&
                             counts[2] <= reuse_fraction * level.rhs.size();
          const TrilinosWrappers::MPI::Vector rows =
            reuse ? c->mask : (c ? neighbourhood(*level.matrix, free) : free);
          // Solve (s A) p = s b with s = 1 / max diag(A) over the free rows
          // (an empty cell's diagonal is of another scale): the same p, but
          // entries of order one. ML's aggregation and smoothers are not
          // scale invariant: on the raw matrix (entries ~ dt^2 / rho, 1e-12
          // here) AMG-CG needed 84-179 iterations, growing with the mesh;
          // scaled, 16-19 at every size (doc/performance.md).
          const double scale = largest > 0 ? 1. / largest : 1.;
          system.reinit(*level.matrix, rows, free, 1, scale);
          {
            const double *const fp = free.begin(), *const bp =
                                                     level.rhs.begin();
            double *const rp = rhs.begin();
            for (unsigned int k = 0; k < n_local; ++k)
              rp[k] = fp[k] > 0.5 ? scale * bp[k] : 0.;
          }
          // (New vectors only when the system has new maps.)
          if (x.size() == 0 || vectors_of != system.builds())
            {
              x          = system.vector();
              b          = system.vector();
              vectors_of = system.builds();
            }
          system.restrict(rhs, b);
          system.restrict(p, x);

          std::unique_ptr<TrilinosWrappers::PreconditionAMG> local_amg;
          bool                                               solved = false;
          for (unsigned int attempt = 0; attempt < 2 && !solved; ++attempt)
            {
              if (!reuse || attempt > 0)
                {
                  TrilinosWrappers::PreconditionAMG::AdditionalData data;
                  data.elliptic = true;
                  if (c)
                    {
                      // The old hierarchy refers to the old matrix: it goes
                      // first.
                      c->amg.reset();
                      copy_for_preconditioner(system.matrix(), c->matrix);
                      c->amg =
                        std::make_unique<TrilinosWrappers::PreconditionAMG>();
                      c->amg->initialize(c->matrix, data);
                      // (Constructed, not assigned: deal.II's assignment
                      // keeps the old layout when the size is the same, and
                      // a new partition of the same mesh has the same size.)
                      c->mask = TrilinosWrappers::MPI::Vector(rows);
                      c->set  = TrilinosWrappers::MPI::Vector(free);
                      ++setups;
                    }
                  else
                    {
                      local_amg =
                        std::make_unique<TrilinosWrappers::PreconditionAMG>();
                      local_amg->initialize(system.matrix(), data);
                    }
                }
              const TrilinosWrappers::PreconditionAMG &amg =
                c ? *c->amg : *local_amg;
              SolverControl                           control(2000,
                                    std::max(lin_tol * b.l2_norm(), 1e-300));
              SolverCG<TrilinosWrappers::MPI::Vector> cg(control);
              const TrilinosWrappers::MPI::Vector     start(x);
              try
                {
                  cg.solve(system.matrix(), x, b, amg);
                  solved = true;
                  result.linear_iterations += control.last_step();
                }
              catch (const std::exception &)
                {
                  x = start;
                  if (!reuse || attempt > 0)
                    break;
                }
            }
          if (!solved)
            {
              result.note = "inner CG did not converge";
              break;
            }
          // Outside the set p = 0.
          p = 0;
          system.extend(x, p);
          // (The padding layer's rows hold what CG left there, about 0.)
          {
            const double *const fp = free.begin();
            double *const       pp = p.begin();
            for (unsigned int k = 0; k < n_local; ++k)
              pp[k] = fp[k] > 0.5 ? std::max(pp[k], 0.) : 0.;
          }
          result.iterations = outer;
        }
    }

    unsigned int max_outer = 50;
    /** phi~ >= phi_max (1 - this) counts as packed for a cold start. */
    static constexpr double packed_guess   = 1e-3;
    double                  lin_tol        = 1e-12;
    double                  target         = 1e-10;
    double                  reuse_fraction = 0.02;
    bool                    nested         = false;
    AMGCache                cache;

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
