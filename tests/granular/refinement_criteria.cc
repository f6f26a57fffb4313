// The flow criteria of adaptive refinement ("shear" and "strain rate") on a
// box with hanging nodes and on the drum's disc, 1 and 2 ranks, with every
// cell packed:
// - "strain rate" gives h gamma / sqrt(|g| H) on a simple shear of rate
//   gamma, within 1e-12 on every cell (the least-squares gradient is exact
//   on linear fields, also at the boundary and across hanging faces);
// - it is zero (below 1e-12 of Omega h / sqrt(|g| H)) on a rigid rotation
//   about a point off the origin and on a uniform dilation, where "shear"
//   sees the rotation's jumps Omega h (a drum's bed that turns with the
//   wall);
// - with half the cells empty (their velocity another field), every packed
//   cell still gives the shear's exact value (empty neighbours do not
//   count) and the empty cells zero.
// (The meshes are those of the solid-pressure tests.)
#include <sable/mesh/refinement.h>

#include "../solid_pressure/qp_setup.h"

#include <algorithm>

using namespace SableTest;

namespace
{
  /** A criterion from the registry, with its default entries. */
  std::unique_ptr<RefinementCriterion<2>>
  criterion(const std::string &name)
  {
    using Registry = PluginRegistry<RefinementCriterion<2>>;
    ParameterHandler prm;
    Registry::declare_all(prm);
    auto c = Registry::create(name);
    prm.enter_subsection(Registry::subsection_name(name));
    c->parse_parameters(prm);
    prm.leave_subsection();
    return c;
  }

  void
  check(const bool disc, std::ostream &out)
  {
    QPCase                         setup(disc, false);
    const FiniteVolumeGeometry<2> &geometry = setup.geometry;
    const auto                    &cells    = geometry.cells;
    State<2>                      &state    = setup.state;
    const RunParameters           &run      = setup.run;
    // p_ref for H = 0.1 m: the velocity scale sqrt(|g| H).
    const double H           = 0.1;
    const double p_ref       = run.phi_max * run.grain_density * 9.81 * H;
    const double speed       = std::sqrt(9.81 * H);
    const auto   strain_rate = criterion("strain rate");
    const auto   shear       = criterion("shear");

    // v = a + B (x - o) on packed cells.
    const Point<2> o(0.03, -0.02);
    const auto     set_field = [&](const Tensor<2, 2> &B) {
      for (unsigned int c = 0; c < cells.size(); ++c)
        {
          state.phi[c] = run.phi_max;
          state.velocity[c] =
            Tensor<1, 2>({0.2, -0.1}) + B * (cells[c].centroid - o);
        }
    };
    const auto worst = [&](const std::vector<double> &e, auto error) {
      double w = 0;
      for (unsigned int c = 0; c < cells.size(); ++c)
        if (cells[c].owned)
          w = std::max(w, error(c, e[c]));
      return Utilities::MPI::max(w, MPI_COMM_WORLD);
    };

    // A simple shear of rate 2/s.
    const double gamma = 2.;
    Tensor<2, 2> B;
    B[0][1] = gamma;
    set_field(B);
    const double shear_error =
      worst(strain_rate->indicator(geometry, state, run, p_ref),
            [&](const unsigned int c, const double e) {
              const double exact = gamma * cells[c].h / speed;
              return std::abs(e - exact) / exact;
            });

    // The rigid rotation (Omega = 1/s) and the uniform dilation.
    double     rotation = 0, dilation = 0, shear_on_rotation = 0;
    const auto relative = [&](const unsigned int c, const double e) {
      return e / (cells[c].h / speed);
    };
    B       = 0;
    B[0][1] = -1., B[1][0] = 1.;
    set_field(B);
    rotation =
      worst(strain_rate->indicator(geometry, state, run, p_ref), relative);
    shear_on_rotation =
      worst(shear->indicator(geometry, state, run, p_ref), relative);
    B       = 0;
    B[0][0] = B[1][1] = 1.;
    set_field(B);
    dilation =
      worst(strain_rate->indicator(geometry, state, run, p_ref), relative);

    // The shear again, with the cells right of the centre empty and moving
    // otherwise: the packed cells must not see them.
    B       = 0;
    B[0][1] = gamma;
    set_field(B);
    for (unsigned int c = 0; c < cells.size(); ++c)
      if (cells[c].centroid[0] > (disc ? 0. : 0.5))
        {
          state.phi[c]      = 0;
          state.velocity[c] = Tensor<1, 2>({100., -50.});
        }
    const auto   e_half = strain_rate->indicator(geometry, state, run, p_ref);
    const double half_error =
      worst(e_half, [&](const unsigned int c, double e) {
        const double exact = gamma * cells[c].h / speed;
        return state.phi[c] > 0 ? std::abs(e - exact) / exact : std::abs(e);
      });

    const bool exact         = shear_error < 1e-12;
    const bool invariant     = rotation < 1e-12;
    const bool dilation_free = dilation < 1e-12;
    const bool shear_sees    = shear_on_rotation > 0.5;
    const bool empty         = half_error < 1e-12;
    out << (disc ? "disc" : "box with hanging nodes") << ":\n"
        << "  strain rate on a simple shear: h gamma / sqrt(|g| H) within "
           "1e-12: "
        << (exact ? "yes" : "no") << '\n'
        << "  strain rate on a rigid rotation below 1e-12 of Omega h / "
           "sqrt(|g| H): "
        << (invariant ? "yes" : "no") << '\n'
        << "  strain rate on a uniform dilation below 1e-12: "
        << (dilation_free ? "yes" : "no") << '\n'
        << "  shear on the rotation at least 0.5 Omega h / sqrt(|g| H): "
        << (shear_sees ? "yes" : "no") << '\n'
        << "  half the cells empty (and moving otherwise): the same on every "
           "packed cell within 1e-12, zero in the empty ones: "
        << (empty ? "yes" : "no") << '\n';
    AssertThrow(exact && invariant && dilation_free && shear_sees && empty,
                ExcMessage("refinement criteria: shear error " +
                           std::to_string(shear_error) + ", rotation " +
                           std::to_string(rotation) + ", dilation " +
                           std::to_string(dilation) + ", shear on rotation " +
                           std::to_string(shear_on_rotation) +
                           ", half-empty error " + std::to_string(half_error)));
  }
} // namespace

int
main(int argc, char **argv)
{
  return run_on_both_meshes(argc, argv, check);
}
