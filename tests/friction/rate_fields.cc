// Friction's warm start as cell fields (FrictionSolver::restore_rates() and
// store_rates(), which carry it through mesh changes and checkpoints), on the
// box with hanging nodes, 1 and 2 ranks:
// - face form: a rate per face axis (a shear layer slips on the faces along
//   it and sticks on the others) goes to the faces and comes back unchanged
//   in every cell, also beside hanging faces (on a Cartesian box a face has
//   the same axis in both its cells: this checks the axes, not which of the
//   two cells' fields a face reads);
// - strain-rate form: the cell's rate comes back on every axis;
// - walls: only the walls with friction (a Coulomb wall, a rough wall with
//   bulk friction; not a rough wall without it) carry a rate, on their own
//   axis, and a rate stored over a weight below 1 (a coarsened cell's
//   volume mean) comes back as the ratio, not diluted.
#include <sable/granular/friction_solver.h>

#include "../solid_pressure/qp_setup.h"

#include <array>

using namespace SableTest;

namespace
{
  constexpr unsigned int dim = 2;

  /** The fields restored, stored again. */
  std::vector<std::vector<double>>
  round_trip(const QPCase                           &setup,
             const std::string                      &form,
             const std::vector<std::vector<double>> &fields,
             const std::string                      &model = "coulomb")
  {
    ParameterHandler prm;
    FrictionSolver<dim>::declare_parameters(prm);
    prm.enter_subsection("Friction");
    prm.set("Model name", model);
    prm.set("Stress form", form);
    prm.leave_subsection();
    FrictionSolver<dim> friction;
    friction.parse_parameters(prm, setup.run, setup.bc);
    friction.reinit(setup.geometry);
    friction.restore_rates(setup.geometry, fields);
    std::vector<std::vector<double>> stored;
    friction.store_rates(setup.geometry, stored);
    return stored;
  }

  void
  check(std::ostream &out)
  {
    QPCase setup(false, false);
    // Left (0) and top (3) slip freely, the right wall (1) is rough, the
    // floor (2) a Coulomb wall.
    ParameterHandler bc_prm;
    BoundaryConditions<dim>::declare_parameters(bc_prm);
    bc_prm.enter_subsection("Boundary conditions");
    bc_prm.set("No slip boundaries", "1");
    bc_prm.set("Wall friction", "2: 0.4");
    bc_prm.leave_subsection();
    setup.bc.parse_parameters(bc_prm);
    setup.geometry.reinit(setup.dof_handler, setup.bc);
    const auto        &geometry = setup.geometry;
    const auto        &cells    = geometry.cells;
    const unsigned int n        = cells.size();

    // Bulk rates 0.3 and 5 1/s on axes 0 and 1; wall slip rates 2 and 7 1/s
    // on axes 0 and 1, stored over a weight of 1/4.
    const double bulk[dim] = {0.3, 5.}, slip[dim] = {2., 7.};
    const double weight = 0.25;
    std::vector<std::vector<double>> fields(FrictionSolver<dim>::n_rate_fields,
                                            std::vector<double>(n, 0.));
    for (unsigned int d = 0; d < dim; ++d)
      {
        fields[d].assign(n, bulk[d]);
        fields[dim + d].assign(n, weight * slip[d]);
        fields[2 * dim + d].assign(n, weight);
      }

    // Which axes of each owned cell touch a wall with friction.
    std::vector<std::array<bool, dim>> walled(n, {{false, false}});
    for (const auto &f : geometry.boundary_faces)
      if (f.id == 1 || f.id == 2)
        walled[f.a][f.face_no / 2] = true;

    const auto face    = round_trip(setup, "face", fields);
    bool       face_ok = true, wall_ok = true;
    for (unsigned int c = 0; c < n; ++c)
      if (cells[c].owned)
        for (unsigned int d = 0; d < dim; ++d)
          {
            face_ok =
              face_ok && std::abs(face[d][c] - bulk[d]) <= 1e-14 * bulk[d];
            const double rate = walled[c][d] ? slip[d] : 0.;
            wall_ok           = wall_ok &&
                      std::abs(face[dim + d][c] - rate) <= 1e-14 * slip[d] &&
                      face[2 * dim + d][c] == (walled[c][d] ? 1. : 0.);
          }

    // Without bulk friction the rough wall carries none: only the floor's
    // Coulomb wall keeps its rate.
    const auto wall_only = round_trip(setup, "face", fields, "none");
    bool       rough_ok  = true;
    for (unsigned int c = 0; c < n; ++c)
      if (cells[c].owned)
        {
          const bool floor = walled[c][1];
          rough_ok         = rough_ok && wall_only[dim][c] == 0. &&
                     wall_only[2 * dim][c] == 0. &&
                     std::abs(wall_only[dim + 1][c] - (floor ? slip[1] : 0.)) <=
                       1e-14 * slip[1];
        }

    // The strain-rate form keeps one rate per cell: a field that varies.
    for (unsigned int c = 0; c < n; ++c)
      fields[0][c] = 1. + hash(cells[c].centroid, 4.);
    const auto strain   = round_trip(setup, "strain rate", fields);
    bool       cells_ok = true;
    for (unsigned int c = 0; c < n; ++c)
      if (cells[c].owned)
        for (unsigned int d = 0; d < dim; ++d)
          cells_ok = cells_ok && strain[d][c] == fields[0][c];

    unsigned int n_walled = 0;
    for (unsigned int c = 0; c < n; ++c)
      n_walled += cells[c].owned && (walled[c][0] || walled[c][1]);
    n_walled = Utilities::MPI::sum(n_walled, MPI_COMM_WORLD);
    face_ok  = Utilities::MPI::min(face_ok ? 1u : 0u, MPI_COMM_WORLD) == 1;
    wall_ok  = Utilities::MPI::min(wall_ok ? 1u : 0u, MPI_COMM_WORLD) == 1;
    cells_ok = Utilities::MPI::min(cells_ok ? 1u : 0u, MPI_COMM_WORLD) == 1;
    rough_ok = Utilities::MPI::min(rough_ok ? 1u : 0u, MPI_COMM_WORLD) == 1;
    out << "box with hanging nodes ("
        << (setup.hanging_faces() > 0 ? "present" : "none")
        << "), cells at a wall with friction " << n_walled << '\n'
        << "  face form: the rate per axis back in every cell within 1e-14: "
        << (face_ok ? "yes" : "no") << '\n'
        << "  walls with friction only, on their axis, undiluted: "
        << (wall_ok ? "yes" : "no") << '\n'
        << "  without bulk friction the rough wall carries none: "
        << (rough_ok ? "yes" : "no") << '\n'
        << "  strain-rate form: the cell's rate back on every axis: "
        << (cells_ok ? "yes" : "no") << '\n';
    AssertThrow(face_ok && wall_ok && rough_ok && cells_ok,
                ExcMessage("friction's rate fields do not round-trip"));
  }
} // namespace

int
main(int argc, char **argv)
{
  // (Not on the disc: its cells have no common axes.)
  Utilities::MPI::MPI_InitFinalize mpi(argc, argv, 1);
  std::ostringstream               out;
  check(out);
  if (Utilities::MPI::this_mpi_process(MPI_COMM_WORLD) == 0)
    std::ofstream("output") << out.str();
  return 0;
}
