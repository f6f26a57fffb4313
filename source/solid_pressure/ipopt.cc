#include <deal.II/base/mpi.h>
#include <deal.II/lac/dynamic_sparsity_pattern.h>
#include <deal.II/lac/precondition.h>
#include <deal.II/lac/solver_cg.h>
#include <deal.II/lac/solver_control.h>
#include <deal.II/lac/sparse_matrix.h>
#include <deal.II/lac/sparsity_pattern.h>
#include <deal.II/lac/vector.h>

#include <sable/solid_pressure/solver.h>

#include <IpIpoptApplication.hpp>
#include <IpSolveStatistics.hpp>
#include <IpTNLP.hpp>

#include <algorithm>
#include <cmath>

namespace Sable
{
  using namespace dealii;

  namespace
  {
    /**
     * The scaled QP min 1/2 q^T A q - b^T q, q >= 0, in compressed rows, on
     * one rank.
     */
    struct SerialQP
    {
      unsigned int              n = 0;
      std::vector<unsigned int> row_start, column;
      std::vector<double>       value, b;
      void
      vmult(const double *x, double *y) const
      {
        for (unsigned int i = 0; i < n; ++i)
          {
            double s = 0;
            for (unsigned int k = row_start[i]; k < row_start[i + 1]; ++k)
              s += value[k] * x[column[k]];
            y[i] = s;
          }
      }
    };

    /** Ipopt's view of a SerialQP: exact gradient and (constant) Hessian. */
    class QPProblem : public Ipopt::TNLP
    {
    public:
      QPProblem(const SerialQP &qp, std::vector<double> &x)
        : qp(qp)
        , x(x)
      {}

      bool
      get_nlp_info(Ipopt::Index   &n,
                   Ipopt::Index   &m,
                   Ipopt::Index   &nnz_jac_g,
                   Ipopt::Index   &nnz_h_lag,
                   IndexStyleEnum &index_style) override
      {
        n         = qp.n;
        m         = 0;
        nnz_jac_g = 0;
        nnz_h_lag = 0;
        for (unsigned int i = 0; i < qp.n; ++i)
          for (unsigned int k = qp.row_start[i]; k < qp.row_start[i + 1]; ++k)
            if (qp.column[k] <= i)
              ++nnz_h_lag;
        index_style = C_STYLE;
        return true;
      }

      bool
      get_bounds_info(Ipopt::Index   n,
                      Ipopt::Number *x_l,
                      Ipopt::Number *x_u,
                      Ipopt::Index,
                      Ipopt::Number *,
                      Ipopt::Number *) override
      {
        for (Ipopt::Index i = 0; i < n; ++i)
          {
            x_l[i] = 0;
            x_u[i] = 2e19;
          }
        return true;
      }

      bool
      get_starting_point(Ipopt::Index n,
                         bool,
                         Ipopt::Number *x0,
                         bool,
                         Ipopt::Number *,
                         Ipopt::Number *,
                         Ipopt::Index,
                         bool,
                         Ipopt::Number *) override
      {
        for (Ipopt::Index i = 0; i < n; ++i)
          x0[i] = std::max(x[i], 0.);
        return true;
      }

      bool
      eval_f(Ipopt::Index         n,
             const Ipopt::Number *q,
             bool,
             Ipopt::Number &f) override
      {
        std::vector<double> Aq(n);
        qp.vmult(q, Aq.data());
        f = 0;
        for (Ipopt::Index i = 0; i < n; ++i)
          f += q[i] * (0.5 * Aq[i] - qp.b[i]);
        return true;
      }

      bool
      eval_grad_f(Ipopt::Index         n,
                  const Ipopt::Number *q,
                  bool,
                  Ipopt::Number *g) override
      {
        qp.vmult(q, g);
        for (Ipopt::Index i = 0; i < n; ++i)
          g[i] -= qp.b[i];
        return true;
      }

      bool
      eval_g(Ipopt::Index,
             const Ipopt::Number *,
             bool,
             Ipopt::Index,
             Ipopt::Number *) override
      {
        return true;
      }

      bool
      eval_jac_g(Ipopt::Index,
                 const Ipopt::Number *,
                 bool,
                 Ipopt::Index,
                 Ipopt::Index,
                 Ipopt::Index *,
                 Ipopt::Index *,
                 Ipopt::Number *) override
      {
        return true;
      }

      bool
      eval_h(Ipopt::Index,
             const Ipopt::Number *,
             bool,
             Ipopt::Number obj_factor,
             Ipopt::Index,
             const Ipopt::Number *,
             bool,
             Ipopt::Index,
             Ipopt::Index  *iRow,
             Ipopt::Index  *jCol,
             Ipopt::Number *values) override
      {
        unsigned int e = 0;
        for (unsigned int i = 0; i < qp.n; ++i)
          for (unsigned int k = qp.row_start[i]; k < qp.row_start[i + 1]; ++k)
            if (qp.column[k] <= i)
              {
                if (values == nullptr)
                  {
                    iRow[e] = i;
                    jCol[e] = qp.column[k];
                  }
                else
                  values[e] = obj_factor * qp.value[k];
                ++e;
              }
        return true;
      }

      void
      finalize_solution(Ipopt::SolverReturn,
                        Ipopt::Index         n,
                        const Ipopt::Number *q,
                        const Ipopt::Number *,
                        const Ipopt::Number *,
                        Ipopt::Index,
                        const Ipopt::Number *,
                        const Ipopt::Number *,
                        Ipopt::Number,
                        const Ipopt::IpoptData *,
                        Ipopt::IpoptCalculatedQuantities *) override
      {
        for (Ipopt::Index i = 0; i < n; ++i)
          x[i] = q[i];
      }

    private:
      const SerialQP      &qp;
      std::vector<double> &x;
    };
  } // namespace

  /**
   * Ipopt (interior point, MUMPS inside) on the QP gathered to rank 0:
   * exact Hessian, variables scaled by p_ref, objective scaled by 1/||b||,
   * exact bounds (bound_relax_factor = 0), started from the last p_s. Its
   * answer is polished: one CG solve on the set where p > 0, kept when it is
   * feasible and has a smaller residual.
   */
  template <int dim>
  class IpoptSolver : public SolidPressureSolver<dim>
  {
  public:
    /** Declare the entries of subsection "Ipopt". */
    static void
    declare_parameters(ParameterHandler &prm)
    {
      prm.declare_entry("Tolerance",
                        "1e-10",
                        Patterns::Double(1e-16, 1.),
                        "Ipopt's tol on the scaled problem (dimensionless).");
      prm.declare_entry("Maximum iterations",
                        "200",
                        Patterns::Integer(1),
                        "Ipopt's max_iter.");
      prm.declare_entry("Polish",
                        "true",
                        Patterns::Bool(),
                        "Refine Ipopt's answer by one solve on its active "
                        "set (kept only when feasible and better).");
    }

    void
    parse_parameters(ParameterHandler &prm) override
    {
      tol      = prm.get_double("Tolerance");
      max_iter = prm.get_integer("Maximum iterations");
      polish   = prm.get_bool("Polish");
    }

    std::string
    describe() const override
    {
      return "ipopt (interior point; the QP is gathered to rank 0)";
    }

    QPResult
    solve(const QuadraticProgram<dim>   &qp,
          TrilinosWrappers::MPI::Vector &p) override
    {
      const MPI_Comm     comm = qp.communicator;
      const unsigned int n    = qp.rhs.size();

      // Gather the owned rows (global numbering) to rank 0.
      std::vector<types::global_dof_index> rc;
      std::vector<double>                  val, rows_b, rows_v, rows_p;
      std::vector<types::global_dof_index> rows;
      for (const auto i : qp.geometry->owned_dofs)
        {
          rows.push_back(i);
          rows_b.push_back(qp.rhs[i]);
          rows_v.push_back(qp.volume_scale[i]);
          rows_p.push_back(p[i]);
          for (auto it = qp.matrix.begin(i); it != qp.matrix.end(i); ++it)
            if (it->value() != 0)
              {
                rc.push_back(i);
                rc.push_back(it->column());
                val.push_back(it->value());
              }
        }
      const auto all_rc   = Utilities::MPI::gather(comm, rc);
      const auto all_val  = Utilities::MPI::gather(comm, val);
      const auto all_rows = Utilities::MPI::gather(comm, rows);
      const auto all_b    = Utilities::MPI::gather(comm, rows_b);
      const auto all_v    = Utilities::MPI::gather(comm, rows_v);
      const auto all_p    = Utilities::MPI::gather(comm, rows_p);

      std::vector<double> q(n, 0.);
      int                 status = 0, iterations = 0;
      std::string         note;
      if (Utilities::MPI::this_mpi_process(comm) == 0)
        {
          SerialQP s;
          s.n = n;
          s.b.assign(n, 0.);
          std::vector<double> scale(n, 1.);
          double              mean_scale = 0;
          for (unsigned int r = 0; r < all_rows.size(); ++r)
            for (unsigned int k = 0; k < all_rows[r].size(); ++k)
              {
                s.b[all_rows[r][k]]   = all_b[r][k];
                scale[all_rows[r][k]] = all_v[r][k];
                q[all_rows[r][k]]     = all_p[r][k] / qp.p_ref;
                mean_scale += all_v[r][k] / n;
              }
          // Compressed rows, scaled: A p_ref / s, b / s.
          std::vector<std::vector<std::pair<unsigned int, double>>> rowlist(n);
          for (unsigned int r = 0; r < all_rc.size(); ++r)
            for (unsigned int k = 0; k < all_val[r].size(); ++k)
              rowlist[all_rc[r][2 * k]].emplace_back(all_rc[r][2 * k + 1],
                                                     all_val[r][k] * qp.p_ref /
                                                       mean_scale);
          s.row_start.assign(n + 1, 0);
          for (unsigned int i = 0; i < n; ++i)
            {
              std::sort(rowlist[i].begin(), rowlist[i].end());
              s.row_start[i + 1] = s.row_start[i] + rowlist[i].size();
              for (const auto &e : rowlist[i])
                {
                  s.column.push_back(e.first);
                  s.value.push_back(e.second);
                }
            }
          double bmax = 0;
          for (double &bi : s.b)
            {
              bi /= mean_scale;
              bmax = std::max(bmax, std::abs(bi));
            }

          if (std::none_of(s.b.begin(), s.b.end(), [](const double x) {
                return x > 0;
              }))
            {
              // Nothing is over-packed: p = 0 is the solution.
              std::fill(q.begin(), q.end(), 0.);
              status = 1;
            }
          else
            {
              Ipopt::SmartPtr<Ipopt::IpoptApplication> app =
                IpoptApplicationFactory();
              app->Options()->SetNumericValue("tol", tol);
              app->Options()->SetIntegerValue("max_iter", max_iter);
              app->Options()->SetIntegerValue("print_level", 0);
              app->Options()->SetStringValue("sb", "yes");
              app->Options()->SetNumericValue("bound_relax_factor", 0.);
              app->Options()->SetStringValue("hessian_constant", "yes");
              app->Options()->SetStringValue("mu_strategy", "adaptive");
              app->Options()->SetNumericValue("obj_scaling_factor",
                                              1. / std::max(bmax, 1e-300));
              AssertThrow(app->Initialize() == Ipopt::Solve_Succeeded,
                          ExcMessage("Ipopt could not be initialised."));
              Ipopt::SmartPtr<Ipopt::TNLP> problem = new QPProblem(s, q);
              const Ipopt::ApplicationReturnStatus ret =
                app->OptimizeTNLP(problem);
              if (Ipopt::IsValid(app->Statistics()))
                iterations = app->Statistics()->IterationCount();
              status = (ret == Ipopt::Solve_Succeeded ||
                        ret == Ipopt::Solved_To_Acceptable_Level) ?
                         1 :
                         (ret == Ipopt::Diverging_Iterates ? -2 : -1);
              if (status < 0)
                note = "ipopt status " + std::to_string(int(ret));
              if (polish && status > 0)
                polish_on_active_set(s, scale, mean_scale, q, note);
            }
        }
      status     = Utilities::MPI::broadcast(comm, status, 0);
      iterations = Utilities::MPI::broadcast(comm, iterations, 0);
      note       = Utilities::MPI::broadcast(comm, note, 0);
      q          = Utilities::MPI::broadcast(comm, q, 0);

      for (const auto i : qp.geometry->owned_dofs)
        p[i] = std::max(q[i], 0.) * qp.p_ref;
      p.compress(VectorOperation::insert);

      QPResult result;
      result.iterations = iterations;
      result.residual   = qp.residual(p);
      result.converged  = status > 0;
      result.note       = status == -2 ?
                            "the QP is unbounded: grains are pushed into a "
                            "closed region that is already packed" :
                            note;
      return result;
    }

  private:
    /**
     * Solve A_II q_I = b_I on I = {q > 0} (CG, SSOR) and keep it when
     * q_I >= 0 and A q - b >= 0 off I, and its residual is smaller.
     */
    void
    polish_on_active_set(const SerialQP            &s,
                         const std::vector<double> &scale,
                         const double               mean_scale,
                         std::vector<double>       &q,
                         std::string               &note) const
    {
      const unsigned int n    = s.n;
      const double       qmax = *std::max_element(q.begin(), q.end());
      if (qmax <= 0)
        return;
      auto residual = [&](const std::vector<double> &y) {
        std::vector<double> Ay(n);
        s.vmult(y.data(), Ay.data());
        double r = 0;
        for (unsigned int i = 0; i < n; ++i)
          r = std::max(
            r,
            std::abs(std::min(y[i], (Ay[i] - s.b[i]) * mean_scale / scale[i])));
        return r;
      };
      // Primal-dual active-set steps from Ipopt's answer: P = {q - lambda /
      // diag > 0}, solve A_PP q_P = b_P with q = 0 elsewhere, until P stays.
      std::vector<double> diag(n, 1.);
      for (unsigned int i = 0; i < n; ++i)
        for (unsigned int k = s.row_start[i]; k < s.row_start[i + 1]; ++k)
          if (s.column[k] == i)
            diag[i] = s.value[k];
      std::vector<bool>   in(n, false);
      std::vector<double> candidate(q), Aq(n);
      for (unsigned int pass = 0; pass < 20; ++pass)
        {
          s.vmult(candidate.data(), Aq.data());
          bool changed = false;
          for (unsigned int i = 0; i < n; ++i)
            {
              const bool now =
                candidate[i] - (Aq[i] - s.b[i]) / diag[i] > 1e-14 * qmax;
              changed = changed || now != in[i];
              in[i]   = now;
            }
          if (!changed && pass > 0)
            break;
          std::vector<int> index(n, -1);
          unsigned int     m = 0;
          for (unsigned int i = 0; i < n; ++i)
            if (in[i])
              index[i] = m++;
          std::fill(candidate.begin(), candidate.end(), 0.);
          if (m == 0)
            continue;
          DynamicSparsityPattern dsp(m, m);
          for (unsigned int i = 0; i < n; ++i)
            if (index[i] >= 0)
              for (unsigned int k = s.row_start[i]; k < s.row_start[i + 1]; ++k)
                if (index[s.column[k]] >= 0)
                  dsp.add(index[i], index[s.column[k]]);
          SparsityPattern sp;
          sp.copy_from(dsp);
          SparseMatrix<double> A(sp);
          Vector<double>       x(m), rhs(m);
          for (unsigned int i = 0; i < n; ++i)
            if (index[i] >= 0)
              {
                rhs[index[i]] = s.b[i];
                x[index[i]]   = q[i];
                for (unsigned int k = s.row_start[i]; k < s.row_start[i + 1];
                     ++k)
                  if (index[s.column[k]] >= 0)
                    A.set(index[i], index[s.column[k]], s.value[k]);
              }
          try
            {
              SolverControl            control(10 * m + 100,
                                    1e-14 * std::max(rhs.l2_norm(), 1e-300));
              SolverCG<Vector<double>> cg(control);
              PreconditionSSOR<>       ssor;
              ssor.initialize(A, 1.2);
              cg.solve(A, x, rhs, ssor);
            }
          catch (...)
            {
              note = "polish skipped (CG did not converge)";
              return;
            }
          for (unsigned int i = 0; i < n; ++i)
            if (index[i] >= 0)
              // Round-off leaves -1e-17 where the exact answer is 0.
              candidate[i] = std::max(x[index[i]], 0.);
        }
      if (residual(candidate) < residual(q))
        q = candidate;
      else
        note = "polish rejected";
    }

    double       tol      = 1e-10;
    unsigned int max_iter = 200;
    bool         polish   = true;
  };
} // namespace Sable

SABLE_REGISTER_PLUGIN(Sable::SolidPressureSolver,
                      Sable::IpoptSolver,
                      "ipopt",
                      "interior point (Ipopt 3.11, MUMPS), gathered to rank "
                      "0, polished on its active set; the reference")
