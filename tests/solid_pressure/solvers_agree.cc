// Ipopt (the reference) and the active-set solver, from its packed-cell and
// from its nested coarse-to-fine cold start, give the same p_s on the same
// QP, on a mesh with hanging nodes and on the disc: max |p_1 - p_2| / p_ref
// below 1e-6 (Ipopt's accuracy after its polish is far better), all
// complementarity residuals below 1e-8.
#include <deal.II/base/parameter_handler.h>

#include <sable/solid_pressure/solver.h>

#include "qp_setup.h"

#include <fstream>
#include <iomanip>

using namespace SableTest;

void
check(const bool disc, std::ostream &out)
{
  QPCase           c(disc, true);
  ParameterHandler prm;
  SolidPressureParameters::declare_parameters(prm);
  auto ipopt  = create_solid_pressure_solver<2>(prm, "ipopt");
  auto active = create_solid_pressure_solver<2>(prm, "active set");
  prm.enter_subsection("Solid pressure");
  prm.enter_subsection("Active set");
  prm.set("Cold start", "nested");
  prm.leave_subsection();
  prm.leave_subsection();
  auto nested = create_solid_pressure_solver<2>(prm, "active set");

  TrilinosWrappers::MPI::Vector p1(c.qp.rhs), p2(c.qp.rhs), p3(c.qp.rhs);
  p1                      = 0;
  p2                      = 0;
  p3                      = 0;
  const QPResult r1       = ipopt->solve(c.qp, p1);
  const QPResult r2       = active->solve(c.qp, p2);
  const QPResult r3       = nested->solve(c.qp, p3);
  auto           distance = [&](const TrilinosWrappers::MPI::Vector &q) {
    TrilinosWrappers::MPI::Vector d(p1);
    d -= q;
    return d.linfty_norm() / c.qp.p_ref;
  };
  const double diff   = distance(p2);
  const double diff_n = distance(p3);
  const bool   ok     = diff < 1e-6 && diff_n < 1e-6 && r1.residual < 1e-8 &&
                  r2.residual < 1e-8 && r3.residual < 1e-8 &&
                  p1.linfty_norm() > 0;
  out << (disc ? "disc" : "box with hanging nodes") << ": "
      << (c.hanging_faces() > 0 ? "hanging faces, " : "")
      << "max p_s / p_ref = " << std::setprecision(6)
      << p1.linfty_norm() / c.qp.p_ref << ", " << c.qp.coarsenings.size()
      << " coarse levels for the nested start\n"
      << "  ipopt and active set (packed and nested starts) agree to 1e-6 "
         "p_ref, residuals < 1e-8: "
      << (ok ? "yes" : "no") << '\n';
  AssertThrow(ok,
              ExcMessage("The solvers disagree: max |dp|/p_ref = " +
                         std::to_string(diff) + " (packed start), " +
                         std::to_string(diff_n) + " (nested), residuals " +
                         std::to_string(r1.residual) + ", " +
                         std::to_string(r2.residual) + " and " +
                         std::to_string(r3.residual)));
}

int
main(int argc, char **argv)
{
  return run_on_both_meshes(argc, argv, check);
}
