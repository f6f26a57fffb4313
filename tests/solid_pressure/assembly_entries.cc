// The QP's assembly through the matrix's located entries
// (FiniteVolumeGeometry::locate_entries()) on a mesh with hanging nodes and
// on the disc, 1 and 2 ranks: A equals, to the bit, the same sum of face
// terms added by global indices (TrilinosWrappers::SparseMatrix::add), also
// when it is assembled a second time into the same storage; its diagonal
// vector is A's diagonal and b is the system's right-hand side.
#include "qp_setup.h"

using namespace SableTest;

namespace
{
  /**
   * A by global indices, as the QP's assembly did before it wrote through
   * the located entries.
   */
  void
  add_by_indices(const QPCase &c, TrilinosWrappers::SparseMatrix &m)
  {
    const auto         &cells = c.geometry.cells;
    std::vector<double> diag(cells.size(), 0.);
    for (unsigned int i = 0; i < c.geometry.interior_faces.size(); ++i)
      {
        const auto  &f = c.geometry.interior_faces[i];
        const double T = c.system.interior_transmissibility[i];
        if (T == 0)
          continue;
        diag[f.a] += T;
        diag[f.b] += T;
        if (cells[f.a].owned)
          m.add(cells[f.a].dof, cells[f.b].dof, -T);
        if (cells[f.b].owned)
          m.add(cells[f.b].dof, cells[f.a].dof, -T);
      }
    for (unsigned int j = 0; j < c.geometry.boundary_faces.size(); ++j)
      diag[c.geometry.boundary_faces[j].a] +=
        c.system.boundary_transmissibility[j];
    for (unsigned int k = 0; k < cells.size(); ++k)
      if (cells[k].owned)
        m.add(cells[k].dof,
              cells[k].dof,
              diag[k] > 0 ? diag[k] : cells[k].volume / c.qp.p_ref);
    m.compress(VectorOperation::add);
  }

  void
  check(const bool disc, std::ostream &out)
  {
    QPCase                            c(disc, false);
    TrilinosWrappers::SparsityPattern sparsity;
    c.geometry.make_sparsity(sparsity);
    TrilinosWrappers::SparseMatrix reference(sparsity);
    add_by_indices(c, reference);
    const double norm = reference.frobenius_norm();

    // |A - reference| after the first assembly and after a second one.
    const auto difference = [&]() {
      TrilinosWrappers::SparseMatrix d;
      d.copy_from(c.qp.matrix);
      d.add(-1., reference);
      return d.frobenius_norm();
    };
    const double first = difference();
    c.qp.assemble(c.system);
    const double second = difference();

    double worst_vector = 0;
    for (unsigned int k = 0; k < c.geometry.cells.size(); ++k)
      {
        const auto &cell = c.geometry.cells[k];
        if (!cell.owned)
          continue;
        worst_vector = std::max(
          {worst_vector,
           std::abs(c.qp.diagonal[cell.dof] - reference.diag_element(cell.dof)),
           std::abs(c.qp.rhs[cell.dof] - c.system.rhs[k])});
      }
    worst_vector = Utilities::MPI::max(worst_vector, MPI_COMM_WORLD);

    const bool same = first == 0 && second == 0 && worst_vector == 0;
    out << (disc ? "disc" : "box with hanging nodes") << ":\n"
        << "  A through the located entries equals A added by global "
           "indices, to the bit, twice: "
        << (same && norm > 0 ? "yes" : "no") << '\n';
    AssertThrow(same && norm > 0,
                ExcMessage(
                  "QP assembly: |A - A by indices| = " + std::to_string(first) +
                  " (first), " + std::to_string(second) +
                  " (second), diagonal or rhs off by " +
                  std::to_string(worst_vector) + ", |A| " +
                  std::to_string(norm)));
  }
} // namespace

int
main(int argc, char **argv)
{
  return run_on_both_meshes(argc, argv, check);
}
