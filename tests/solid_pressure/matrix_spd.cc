// Invariant 5: the QP matrix A is symmetric and positive semidefinite, on a
// mesh with hanging nodes and on the disc, tested with pseudo-random vectors;
// in a closed domain the constants are its kernel (A 1 = 0).
#include "qp_setup.h"

#include <fstream>
#include <iomanip>

using namespace SableTest;

void
check(const bool disc, std::ostream &out)
{
  QPCase                        c(disc, false);
  const auto                   &A     = c.qp.matrix;
  const double                  normA = A.frobenius_norm();
  TrilinosWrappers::MPI::Vector x(c.qp.rhs), y(c.qp.rhs), Ax(c.qp.rhs),
    Ay(c.qp.rhs);
  double worst_asym = 0, worst_neg = 0;
  for (unsigned int k = 0; k < 20; ++k)
    {
      for (const auto &cell : c.geometry.cells)
        if (cell.owned)
          {
            x[cell.dof] = 2 * hash(cell.centroid, 10. + k) - 1;
            y[cell.dof] = 2 * hash(cell.centroid, 50. + k) - 1;
          }
      x.compress(VectorOperation::insert);
      y.compress(VectorOperation::insert);
      A.vmult(Ax, x);
      A.vmult(Ay, y);
      const double scale = normA * x.l2_norm() * y.l2_norm();
      worst_asym = std::max(worst_asym, std::abs(y * Ax - x * Ay) / scale);
      worst_neg =
        std::max(worst_neg, -(x * Ax) / (normA * x.l2_norm() * x.l2_norm()));
    }
  x = 1.;
  A.vmult(Ax, x);
  const double kernel = Ax.linfty_norm() / A.linfty_norm();

  const bool sym = worst_asym < 1e-14, psd = worst_neg < 1e-14;
  out << (disc ? "disc" : "box with hanging nodes") << ": cells "
      << c.tria.n_global_active_cells() << ", hanging faces "
      << (c.hanging_faces() > 0 ? "present" : "absent") << '\n'
      << "  |y.Ax - x.Ay| / (|A| |x| |y|) < 1e-14 on 20 random pairs: "
      << (sym ? "yes" : "no") << '\n'
      << "  x.Ax / (|A| |x|^2) > -1e-14 on 20 random vectors: "
      << (psd ? "yes" : "no") << '\n'
      << "  |A 1| / |A| < 1e-14 (constants in the kernel, closed domain): "
      << (kernel < 1e-14 ? "yes" : "no") << '\n';
  AssertThrow(sym && psd && kernel < 1e-14,
              ExcMessage("A is not symmetric positive semidefinite: "
                         "asymmetry " +
                         std::to_string(worst_asym * 1e16) + "e-16" +
                         ", negativity " + std::to_string(worst_neg * 1e16) +
                         "e-16" + ", |A 1| " + std::to_string(kernel * 1e16) +
                         "e-16"));
}

int
main(int argc, char **argv)
{
  return run_on_both_meshes(argc, argv, check);
}
