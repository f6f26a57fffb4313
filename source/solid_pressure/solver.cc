#include <sable/solid_pressure/solver.h>

namespace Sable
{
  using namespace dealii;

  void
  SolidPressureParameters::declare_parameters(ParameterHandler &prm)
  {
    using Registry = PluginRegistry<SolidPressureSolver<2>>;
    prm.enter_subsection("Solid pressure");
    prm.declare_entry("Solver name",
                      "ipopt",
                      Patterns::Selection(Registry::names()),
                      "The QP solver for p_s:" + Registry::descriptions());
    prm.declare_entry("Tolerance",
                      "1e-6",
                      Patterns::Double(1e-14, 1e-1),
                      "Accepted complementarity residual "
                      "||min(p/p_ref, (Ap-b)/(V phi_max))||_inf "
                      "(dimensionless, p_ref = phi_max rho_s |g| H). A step "
                      "whose QP ends above it is retried with the fallback "
                      "solver, then the run stops with a message.");
    prm.declare_entry("Fallback solver",
                      "none",
                      Patterns::Selection("none|" + Registry::names()),
                      "Solver tried when the chosen one ends above the "
                      "tolerance (none: stop).");
    Registry::declare_all(prm);
    prm.leave_subsection();
  }

  template <int dim>
  std::unique_ptr<SolidPressureSolver<dim>>
  create_solid_pressure_solver(ParameterHandler &prm, const std::string &name)
  {
    using Registry = PluginRegistry<SolidPressureSolver<dim>>;
    auto solver    = Registry::create(name);
    prm.enter_subsection("Solid pressure");
    prm.enter_subsection(Registry::subsection_name(name));
    solver->parse_parameters(prm);
    prm.leave_subsection();
    prm.leave_subsection();
    return solver;
  }

  template std::unique_ptr<SolidPressureSolver<2>>
  create_solid_pressure_solver<2>(ParameterHandler &, const std::string &);
  template std::unique_ptr<SolidPressureSolver<3>>
  create_solid_pressure_solver<3>(ParameterHandler &, const std::string &);
} // namespace Sable
