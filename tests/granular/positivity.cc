// The predictor's positivity scaling (a donor's outflows scaled down
// together so that it sends no more than it holds), on the box with hanging
// nodes and on the drum's disc, 1 and 2 ranks, with both reconstructions.
// No run of prm/ or of the other tests reaches it at their CFL numbers, so
// the predictor is called here at a step far above the CFL limit: grains
// that spread from two points at 1 m/s, without gravity, for 0.1 r s (r the
// domain's size: 1-6 cells).
// - The scaling is needed: the upwind fluxes unscaled (from a step 1000x
//   smaller, where no cell comes near sending what it holds; without
//   gravity and a reconstruction the fluxes do not depend on dt) would
//   leave some cell with phi~ below -0.1.
// - With it, phi~ >= 0 in every cell (to 1e-12), also with the limited
//   linear reconstruction, whose limiter skips the faces of scaled donors.
// - The solid volume is unchanged (closed walls) to 1e-12 of it. A flux
//   leaves one cell and enters the other, so on one rank this holds
//   whatever the scaling does; on two it checks that both ranks scale a
//   face between them alike.
#include "../solid_pressure/qp_setup.h"

#include <algorithm>

using namespace SableTest;

namespace
{
  /** phi~ of the owned cells after a predictor step of @p dt. */
  std::vector<double>
  predicted(QPCase &setup, const double dt)
  {
    setup.granular.predict(
      setup.geometry, setup.exchange, setup.state, dt, setup.system);
    return setup.system.predicted_phi;
  }

  /** A predictor with the given reconstruction. */
  void
  set_reconstruction(QPCase &setup, const std::string &reconstruction)
  {
    ParameterHandler prm;
    GranularSolver<2>::declare_parameters(prm);
    prm.enter_subsection("Transport");
    prm.set("Reconstruction", reconstruction);
    prm.leave_subsection();
    setup.granular.parse_parameters(prm);
    setup.granular.initialize(setup.run, setup.bc);
  }

  void
  check(const bool disc, std::ostream &out)
  {
    QPCase      setup(disc, false);
    const auto &cells = setup.geometry.cells;
    // Two sources of outward-moving grains (a cell that sends through all
    // its faces is where the upwind step first goes negative); the disc is
    // centred on the origin and 0.1 m in radius.
    const double   r      = disc ? 0.1 : 1.;
    const Point<2> origin = disc ? Point<2>(-0.45 * r, -0.45 * r) : Point<2>();
    const std::array<Point<2>, 2> sources = {
      {origin + Point<2>(0.3 * r, 0.3 * r),
       origin + Point<2>(0.6 * r, 0.55 * r)}};
    for (unsigned int c = 0; c < cells.size(); ++c)
      {
        const auto        &x = cells[c].centroid;
        const auto        &s = x.distance(sources[0]) < x.distance(sources[1]) ?
                                 sources[0] :
                                 sources[1];
        const Tensor<1, 2> d = x - s;
        setup.state.phi[c]   = 0.3 + 0.2 * hash(x, 4.);
        setup.state.velocity[c] = d.norm() > 0 ? d / d.norm() : d;
        setup.state.pressure[c] = 0;
      }
    setup.run.gravity = {0., 0.};
    const double dt = 0.1 * r, small = dt / 1000;

    // The lowest phi~ and the solid volume after a step of dt, over the
    // owned cells of all ranks.
    const auto lowest_and_volume = [&](const std::vector<double> &phi) {
      double lowest = 1e300, volume = 0;
      for (unsigned int c = 0; c < cells.size(); ++c)
        if (cells[c].owned)
          {
            lowest = std::min(lowest, phi[c]);
            volume += cells[c].volume * phi[c];
          }
      return std::make_pair(Utilities::MPI::min(lowest, MPI_COMM_WORLD),
                            Utilities::MPI::sum(volume, MPI_COMM_WORLD));
    };
    const double volume = lowest_and_volume(setup.state.phi).second;

    out << (disc ? "disc" : "box with hanging nodes") << ":\n";
    for (const std::string reconstruction : {"constant", "limited linear"})
      {
        set_reconstruction(setup, reconstruction);
        const auto phi_small = predicted(setup, small);
        const auto phi_large = predicted(setup, dt);
        // Upwind fluxes do not depend on dt here: dt times them is linear
        // in dt. (The reconstruction's limiter does depend on dt: the
        // constant one shows the need for both.)
        std::vector<double> unscaled(cells.size(), 0.);
        for (unsigned int c = 0; c < cells.size(); ++c)
          unscaled[c] = setup.state.phi[c] -
                        (dt / small) * (setup.state.phi[c] - phi_small[c]);
        const auto [lowest, volume_after] = lowest_and_volume(phi_large);

        const double lowest_unscaled = lowest_and_volume(unscaled).first;
        const bool   needed =
          reconstruction != "constant" || lowest_unscaled < -0.1;
        const bool positive = lowest >= -1e-12;
        const bool conserved =
          std::abs(volume_after - volume) <= 1e-12 * volume;
        out << "  " << reconstruction << ":\n";
        if (reconstruction == "constant")
          out << "    unscaled upwind step would leave phi~ below -0.1: "
              << (needed ? "yes" : "no") << '\n';
        out << "    scaled: phi~ >= 0 in every cell (to 1e-12): "
            << (positive ? "yes" : "no") << '\n'
            << "    solid volume unchanged to 1e-12: "
            << (conserved ? "yes" : "no") << '\n';
        AssertThrow(needed && positive && conserved,
                    ExcMessage("positivity (" + reconstruction +
                               "): lowest unscaled upwind phi~ " +
                               std::to_string(lowest_unscaled) +
                               ", lowest scaled " + std::to_string(lowest) +
                               ", volume change " +
                               std::to_string(volume_after - volume)));
      }
  }
} // namespace

int
main(int argc, char **argv)
{
  return run_on_both_meshes(argc, argv, check);
}
