// The strain-rate form's discrete operator (StrainRateOperator) on a box
// with hanging nodes and on the drum's disc, 1 and 2 ranks:
// - the least-squares strain rate is exact for every linear velocity field
//   (also at the boundary and across hanging faces);
// - its matrix is symmetric positive semidefinite;
// - it does not resist the motions that carry no deviatoric strain rate: the
//   translations, the rigid rotation and the uniform dilation (M v = 0);
// - on a linear field v.Mv (twice its energy) is the exact
//   sum_c 2 V_c eta_c D':D' (the fit's residual vanishes there);
// - the prepared assembly of the friction passes gives add_cell()'s matrix
//   to the bit.
// (The meshes and the hash are those of the solid-pressure tests.)
#include <sable/granular/strain_rate_operator.h>

#include "../solid_pressure/qp_setup.h"

#include <algorithm>

using namespace SableTest;

namespace
{
  /** The velocity field a + B x at every local cell. */
  std::vector<Tensor<1, 2>>
  linear_field(const FiniteVolumeGeometry<2> &geometry,
               const Tensor<1, 2>            &a,
               const Tensor<2, 2>            &B)
  {
    std::vector<Tensor<1, 2>> v;
    for (const auto &cell : geometry.cells)
      v.push_back(a + B * cell.centroid);
    return v;
  }

  TrilinosWrappers::MPI::Vector
  to_vector(const FiniteVolumeGeometry<2>   &geometry,
            const StrainRateOperator<2>     &op,
            const std::vector<Tensor<1, 2>> &v)
  {
    TrilinosWrappers::MPI::Vector x(op.owned, MPI_COMM_WORLD);
    for (unsigned int c = 0; c < geometry.cells.size(); ++c)
      if (geometry.cells[c].owned)
        for (unsigned int d = 0; d < 2; ++d)
          x[op.row(geometry.cells[c].dof, d)] = v[c][d];
    x.compress(VectorOperation::insert);
    return x;
  }

  void
  check(const bool disc, std::ostream &out)
  {
    const QPCase                   setup(disc, false);
    const FiniteVolumeGeometry<2> &geometry = setup.geometry;
    const auto                    &cells    = geometry.cells;

    StrainRateOperator<2> op;
    op.reinit(geometry);
    op.update_stencils(geometry, std::vector<char>(cells.size(), 1));

    // The strain rate of linear fields, exact on every owned cell.
    double       worst_exact = 0;
    unsigned int with        = 0;
    for (unsigned int k = 0; k < 5; ++k)
      {
        Tensor<1, 2> a;
        Tensor<2, 2> B;
        for (unsigned int i = 0; i < 2; ++i)
          {
            a[i] = hash(Point<2>(0.1 * k, 0.3 * i), 7.) - 0.5;
            for (unsigned int j = 0; j < 2; ++j)
              B[i][j] = hash(Point<2>(0.2 * i + 0.1 * k, 0.4 * j), 9.) - 0.5;
          }
        Tensor<2, 2> exact = 0.5 * (B + transpose(B));
        const double t     = 0.5 * trace(exact);
        exact[0][0] -= t;
        exact[1][1] -= t;
        const auto v = linear_field(geometry, a, B);
        for (unsigned int c = 0; c < cells.size(); ++c)
          if (cells[c].owned && op.has_gradient(c))
            {
              with += k == 0;
              worst_exact =
                std::max(worst_exact,
                         (op.deviatoric_strain_rate(c, v) - exact).norm() /
                           B.norm());
            }
      }
    worst_exact = Utilities::MPI::max(worst_exact, MPI_COMM_WORLD);
    const unsigned int owned_cells =
      Utilities::MPI::sum(static_cast<unsigned int>(std::count_if(
                            cells.begin(),
                            cells.end(),
                            [](const auto &cell) { return cell.owned; })),
                          MPI_COMM_WORLD);
    with = Utilities::MPI::sum(with, MPI_COMM_WORLD);

    // The matrix with a pseudo-random viscosity per cell.
    TrilinosWrappers::SparseMatrix matrix(op.sparsity);
    std::vector<double>            eta(cells.size(), 0.);
    for (unsigned int c = 0; c < cells.size(); ++c)
      if (cells[c].owned)
        {
          eta[c] = 0.5 + hash(cells[c].centroid, 3.);
          op.add_cell(geometry, c, eta[c], 0.5, matrix);
        }
    matrix.compress(VectorOperation::add);
    const double norm = matrix.frobenius_norm();

    // The same matrix from the prepared local matrices (the friction
    // passes' path), assembled twice into one matrix as in two passes: equal
    // to the bit, ghost rows included.
    TrilinosWrappers::SparseMatrix prepared(op.sparsity);
    op.prepare_assembly(geometry,
                        0.5,
                        prepared,
                        std::vector<char>(cells.size(), 1));
    for (unsigned int pass = 0; pass < 2; ++pass)
      {
        prepared = 0;
        for (unsigned int c = 0; c < cells.size(); ++c)
          if (cells[c].owned)
            op.add_prepared_cell(c, (pass + 1) * eta[c] / 2, prepared);
        prepared.compress(VectorOperation::add);
      }
    prepared.add(-1., matrix);
    const double prepared_difference = prepared.frobenius_norm();

    TrilinosWrappers::MPI::Vector x(op.owned, MPI_COMM_WORLD), y(x), Mx(x),
      My(x);
    double worst_asym = 0, worst_neg = 0;
    for (unsigned int k = 0; k < 20; ++k)
      {
        for (unsigned int c = 0; c < cells.size(); ++c)
          if (cells[c].owned)
            for (unsigned int d = 0; d < 2; ++d)
              {
                x[op.row(cells[c].dof, d)] =
                  2 * hash(cells[c].centroid, 10. + k + 0.5 * d) - 1;
                y[op.row(cells[c].dof, d)] =
                  2 * hash(cells[c].centroid, 50. + k + 0.5 * d) - 1;
              }
        x.compress(VectorOperation::insert);
        y.compress(VectorOperation::insert);
        matrix.vmult(Mx, x);
        matrix.vmult(My, y);
        worst_asym = std::max(worst_asym,
                              std::abs(y * Mx - x * My) /
                                (norm * x.l2_norm() * y.l2_norm()));
        worst_neg =
          std::max(worst_neg, -(x * Mx) / (norm * x.l2_norm() * x.l2_norm()));
      }

    // The motions without deviatoric strain rate: two translations, the
    // rotation and the dilation about a point off the origin.
    const Point<2> o(0.3, -0.2);
    double         worst_kernel = 0;
    for (unsigned int mode = 0; mode < 4; ++mode)
      {
        Tensor<1, 2> a;
        Tensor<2, 2> B;
        if (mode < 2)
          a[mode] = 1.;
        else if (mode == 2)
          B[0][1] = -1., B[1][0] = 1.;
        else
          B[0][0] = B[1][1] = 1.;
        a -= B * o;
        x = to_vector(geometry, op, linear_field(geometry, a, B));
        matrix.vmult(Mx, x);
        worst_kernel =
          std::max(worst_kernel, Mx.l2_norm() / (norm * x.l2_norm()));
      }

    // The energy of a pure shear, v.Mv = sum_c 2 V_c eta_c D':D'.
    Tensor<2, 2> B;
    B[0][1]      = 1.;
    const auto v = linear_field(geometry, Tensor<1, 2>(), B);
    x            = to_vector(geometry, op, v);
    matrix.vmult(Mx, x);
    double exact_energy = 0;
    for (unsigned int c = 0; c < cells.size(); ++c)
      if (cells[c].owned && op.has_gradient(c))
        {
          const Tensor<2, 2> D = op.deviatoric_strain_rate(c, v);
          exact_energy += 2 * cells[c].volume * eta[c] * scalar_product(D, D);
        }
    exact_energy = Utilities::MPI::sum(exact_energy, MPI_COMM_WORLD);
    const double energy_error = std::abs(x * Mx - exact_energy) / exact_energy;

    const bool exact = worst_exact < 1e-12, sym = worst_asym < 1e-14,
               psd = worst_neg < 1e-14, kernel = worst_kernel < 1e-13,
               energy = energy_error < 1e-12, same = prepared_difference == 0;
    out << (disc ? "disc" : "box with hanging nodes") << ": cells "
        << owned_cells << ", with a gradient " << with << '\n'
        << "  strain rate of 5 linear fields exact within 1e-12: "
        << (exact ? "yes" : "no") << '\n'
        << "  |y.Mx - x.My| / (|M| |x| |y|) < 1e-14 on 20 random pairs: "
        << (sym ? "yes" : "no") << '\n'
        << "  x.Mx / (|M| |x|^2) > -1e-14 on 20 random vectors: "
        << (psd ? "yes" : "no") << '\n'
        << "  |M v| / (|M| |v|) < 1e-13 for translations, rotation, "
           "dilation: "
        << (kernel ? "yes" : "no") << '\n'
        << "  pure shear: v.Mv = sum 2 V eta D':D' within 1e-12: "
        << (energy ? "yes" : "no") << '\n'
        << "  prepared assembly equal to add_cell() to the bit: "
        << (same ? "yes" : "no") << '\n';
    AssertThrow(exact && sym && psd && kernel && energy && same &&
                  with == owned_cells,
                ExcMessage("strain-rate operator: strain-rate error " +
                           std::to_string(worst_exact) + ", asymmetry " +
                           std::to_string(worst_asym) + ", negativity " +
                           std::to_string(worst_neg) + ", kernel " +
                           std::to_string(worst_kernel) + ", energy error " +
                           std::to_string(energy_error) +
                           ", prepared assembly off by " +
                           std::to_string(prepared_difference) + ", cells " +
                           std::to_string(with) + " of " +
                           std::to_string(owned_cells) + " with a gradient"));
  }
} // namespace

int
main(int argc, char **argv)
{
  return run_on_both_meshes(argc, argv, check);
}
