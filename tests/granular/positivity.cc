// The predictor's positivity scaling (a donor's outflows scaled down
// together so that it sends no more than it holds), on the box with hanging
// nodes and on the drum's disc, 1 and 2 ranks. No run of prm/ or of the
// other tests reaches it at their CFL numbers, so the predictor is called
// here at a step far above the CFL limit: grains that spread from two
// points at 1 m/s, without gravity, for 0.1 s (several cells).
// - The scaling is needed: the upwind fluxes unscaled (from a step 1000x
//   smaller, where no cell comes near sending what it holds; without
//   gravity the fluxes do not depend on dt) would leave some cell with
//   phi~ below -0.1.
// - With it, phi~ >= 0 in every cell (to 1e-12).
// - The solid volume is unchanged (closed walls) to 1e-12 of it.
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
    setup.granular.initialize(setup.run, setup.bc);

    const double dt = 0.1 * r, small = dt / 1000;
    const auto   phi_small = predicted(setup, small);
    const auto   phi_large = predicted(setup, dt);

    double lowest_unscaled = 1e300, lowest = 1e300;
    double volume = 0, volume_after = 0;
    for (unsigned int c = 0; c < cells.size(); ++c)
      if (cells[c].owned)
        {
          const double phi = setup.state.phi[c];
          // Upwind fluxes do not depend on dt here: dt times them is
          // linear in dt.
          lowest_unscaled = std::min(lowest_unscaled,
                                     phi - (dt / small) * (phi - phi_small[c]));
          lowest          = std::min(lowest, phi_large[c]);
          volume += cells[c].volume * phi;
          volume_after += cells[c].volume * phi_large[c];
        }
    lowest_unscaled = Utilities::MPI::min(lowest_unscaled, MPI_COMM_WORLD);
    lowest          = Utilities::MPI::min(lowest, MPI_COMM_WORLD);
    volume          = Utilities::MPI::sum(volume, MPI_COMM_WORLD);
    volume_after    = Utilities::MPI::sum(volume_after, MPI_COMM_WORLD);

    const bool needed    = lowest_unscaled < -0.1;
    const bool positive  = lowest >= -1e-12;
    const bool conserved = std::abs(volume_after - volume) <= 1e-12 * volume;
    out << (disc ? "disc" : "box with hanging nodes") << ":\n"
        << "  unscaled upwind step would leave phi~ below -0.1: "
        << (needed ? "yes" : "no") << '\n'
        << "  scaled: phi~ >= 0 in every cell (to 1e-12): "
        << (positive ? "yes" : "no") << '\n'
        << "  solid volume unchanged to 1e-12: " << (conserved ? "yes" : "no")
        << '\n';
    AssertThrow(needed && positive && conserved,
                ExcMessage("positivity: lowest unscaled phi~ " +
                           std::to_string(lowest_unscaled) +
                           ", lowest scaled " + std::to_string(lowest) +
                           ", volume change " +
                           std::to_string(volume_after - volume)));
  }
} // namespace

int
main(int argc, char **argv)
{
  return run_on_both_meshes(argc, argv, check);
}
