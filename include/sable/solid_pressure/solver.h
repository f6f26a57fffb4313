#ifndef sable_solid_pressure_solver_h
#define sable_solid_pressure_solver_h

#include <deal.II/base/parameter_handler.h>
#include <deal.II/lac/trilinos_vector.h>

#include <sable/core/plugin_registry.h>
#include <sable/solid_pressure/qp.h>

#include <string>

namespace Sable
{
  /**
   * A solver for the solid-pressure QP. Chosen with
   * "Solid pressure/Solver name"; its entries live in the subsection of its
   * name.
   */
  template <int dim>
  class SolidPressureSolver
  {
  public:
    virtual ~SolidPressureSolver() = default;

    /** Read the entries of this solver. */
    virtual void
    parse_parameters(dealii::ParameterHandler &prm) = 0;

    /**
     * Solve @p qp. On entry @p p holds the warm start (the last step's p_s),
     * on exit the solution. Never returns an unconverged p without saying so
     * in the result.
     */
    virtual QPResult
    solve(const QuadraticProgram<dim>           &qp,
          dealii::TrilinosWrappers::MPI::Vector &p) = 0;

    /**
     * Forget what is cached between steps (a preconditioner hierarchy). At a
     * checkpoint the run does this, so that it continues from exactly the
     * data a restart from that checkpoint has.
     */
    virtual void
    clear_cache()
    {}

    /** One line for the banner: what the solver is and where it runs. */
    virtual std::string
    describe() const = 0;
  };

  /** The entries of "Solid pressure" common to all solvers. */
  struct SolidPressureParameters
  {
    /** Declare "Solid pressure" with the solver selection and each solver. */
    static void
    declare_parameters(dealii::ParameterHandler &prm);

    std::string solver_name;
    double      tolerance = 1e-6;
    std::string fallback_name;
  };

  /** Create the solver named in "Solid pressure" and parse its entries. */
  template <int dim>
  std::unique_ptr<SolidPressureSolver<dim>>
  create_solid_pressure_solver(dealii::ParameterHandler &prm,
                               const std::string        &name);
} // namespace Sable

#endif
