#include <deal.II/base/mpi.h>

#include <sable/granular/granular_solver.h>

#include <algorithm>
#include <cmath>
#include <sstream>

namespace Sable
{
  using namespace dealii;

  template <int dim>
  void
  GranularSolver<dim>::declare_parameters(ParameterHandler &prm)
  {
    prm.enter_subsection("Transport");
    prm.declare_entry(
      "Reconstruction",
      "constant",
      Patterns::Selection("constant|limited linear"),
      "How phi_s is taken on a face for the flux that transports it. "
      "constant: the upwind cell's value (first order: a free surface "
      "smears over a few cells, and runouts and angles move with the "
      "resolution). limited linear: the upwind cell's value plus its "
      "least-squares gradient of phi_s times the offset to the face, limited "
      "(Barth-Jespersen) so that no face value leaves the range of the cell "
      "and its face neighbours; its flux is added to the upwind one by "
      "flux-corrected transport (Zalesak), so that no cell's prediction "
      "leaves the range of its neighbourhood (and phi_s >= 0). Second order "
      "in space where phi_s is smooth, first order at its extrema; the step "
      "stays forward Euler. A packed bed at rest stays an exact "
      "equilibrium.");
    prm.declare_entry(
      "Friction coupling",
      "after projection",
      Patterns::Selection("after projection|impulse in predictor"),
      "How friction and the solid pressure share a step. after projection: "
      "friction acts on the corrected velocity after the QP, and phi_s is "
      "transported with the fluxes of the projection, before friction acts. "
      "Material that only friction holds then still moves by about "
      "|g| dt^2 in each step: a creep at a speed of order |g| dt "
      "(doc/theory.md). impulse in predictor: the predictor also carries "
      "a friction impulse J = dt a, a being friction's change of the last "
      "step's corrected velocity divided by that step's dt, so that the "
      "fluxes the QP constrains and the transport uses already hold what "
      "friction holds; friction then acts on the corrected velocity "
      "without J, and what it changes there, over dt, is the next a. One QP "
      "and one friction solve per step, as after projection (more with "
      "Maximum coupling passes).");
    prm.declare_entry(
      "Maximum coupling passes",
      "1",
      Patterns::Integer(1, 1000),
      "With Friction coupling = impulse in predictor: at most this many "
      "passes of predictor, QP and friction per step, each starting from "
      "the J of the pass before, until J changes by less than the Coupling "
      "tolerance. 1: J lags one step. The statistics carry the passes and "
      "the change of J in the last one.");
    prm.declare_entry(
      "Coupling tolerance",
      "0.01",
      Patterns::Double(0),
      "With Maximum coupling passes > 1: the passes stop when no cell's J "
      "changes by more than this fraction of |g| dt (of 1 mm/s^2 times dt "
      "without gravity).");
    prm.leave_subsection();
  }

  template <int dim>
  void
  GranularSolver<dim>::parse_parameters(ParameterHandler &prm)
  {
    prm.enter_subsection("Transport");
    reconstruction = prm.get("Reconstruction") == "limited linear" ?
                       Reconstruction::limited_linear :
                       Reconstruction::constant;
    coupling       = prm.get("Friction coupling") == "impulse in predictor" ?
                       FrictionCoupling::impulse_in_predictor :
                       FrictionCoupling::after_projection;
    max_coupling_passes = prm.get_integer("Maximum coupling passes");
    coupling_tolerance  = prm.get_double("Coupling tolerance");
    prm.leave_subsection();
  }

  template <int dim>
  std::string
  GranularSolver<dim>::describe_coupling() const
  {
    if (coupling == FrictionCoupling::after_projection)
      return "friction after the projection" +
             (max_coupling_passes > 1 ?
                std::string("; Maximum coupling passes = ") +
                  std::to_string(max_coupling_passes) +
                  " is ignored (it applies to the impulse in the predictor)" :
                std::string());
    std::ostringstream s;
    s << "friction impulse in the predictor, at most " << max_coupling_passes
      << " pass(es) per step";
    if (max_coupling_passes > 1)
      s << " (until J changes by less than " << coupling_tolerance
        << " |g| dt)";
    return s.str();
  }

  template <int dim>
  void
  GranularSolver<dim>::compute_phi_gradients(
    const FiniteVolumeGeometry<dim> &geometry,
    GhostExchange<dim>              &exchange,
    const std::vector<double>       &phi)
  {
    // (Read only by the reconstruction: zeroed for it alone, as a sweep
    // over memory costs as much as the work of a face loop.)
    if (reconstruction == Reconstruction::constant)
      return;
    const auto &cells = geometry.cells;
    phi_gradient.assign(cells.size(), Tensor<1, dim>());
    // A (nearly) empty cell sends nothing, whatever its neighbours hold.
    const double thin = surface_fraction * run.phi_max;
    for (unsigned int c = 0; c < cells.size(); ++c)
      {
        if (!geometry.cell_owned[c] || phi[c] <= thin)
          continue;
        // Least squares over the face neighbours' centroids (exact for a
        // linear phi_s, also across hanging faces and periodic boundaries,
        // whose offsets come from the faces).
        Tensor<2, dim> M;
        Tensor<1, dim> r;
        const auto     begin = geometry.cell_face_start[c];
        const auto     end   = geometry.cell_face_start[c + 1];
        for (unsigned int k = begin; k < end; ++k)
          {
            const auto &f = geometry.interior_faces[geometry.cell_faces[k]];
            const unsigned int   other = (f.a == c ? f.b : f.a);
            const Tensor<1, dim> e     = (f.a == c ? 1. : -1.) * f.direction;
            M += outer_product(e, e);
            r += (phi[other] - phi[c]) / f.distance * e;
          }
        const auto [lo, hi] = neighbour_range(geometry, c, phi);
        const double tr     = trace(M);
        if (tr <= 0 || hi - lo <= 0)
          continue;
        // Directions without neighbours (a cell against walls) get no
        // slope.
        for (unsigned int d = 0; d < dim; ++d)
          M[d][d] += 1e-10 * tr;
        const Tensor<1, dim> g = invert(M) * r;
        // Barth-Jespersen: the largest fraction of the slope that keeps
        // every face value within [lo, hi].
        double alpha = 1;
        for (unsigned int k = begin; k < end; ++k)
          {
            const auto  &f = geometry.interior_faces[geometry.cell_faces[k]];
            const double d = (f.a == c ? 1. : -1.) *
                             geometry.distance_on_side(f, c) *
                             (g * f.direction);
            if (d > 0)
              alpha = std::min(alpha, (hi - phi[c]) / d);
            else if (d < 0)
              alpha = std::min(alpha, (lo - phi[c]) / d);
          }
        phi_gradient[c] = alpha * g;
      }
    exchange.update(phi_gradient);
  }

  template <int dim>
  bool
  GranularSolver<dim>::bears_load(const double p, const double h) const
  {
    return p >
           load_fraction * run.grain_density * run.phi_max * gravity.norm() * h;
  }

  template <int dim>
  std::pair<double, double>
  GranularSolver<dim>::neighbour_range(
    const FiniteVolumeGeometry<dim> &geometry,
    const unsigned int               c,
    const std::vector<double>       &phi) const
  {
    double lo = phi[c], hi = phi[c];
    for (unsigned int k = geometry.cell_face_start[c];
         k < geometry.cell_face_start[c + 1];
         ++k)
      {
        const auto  &f     = geometry.interior_faces[geometry.cell_faces[k]];
        const double other = phi[f.a == c ? f.b : f.a];
        lo                 = std::min(lo, other);
        hi                 = std::max(hi, other);
      }
    return {lo, hi};
  }

  template <int dim>
  double
  GranularSolver<dim>::net_predicted_outflow(
    const FiniteVolumeGeometry<dim> &geometry,
    const unsigned int               c) const
  {
    double out = 0;
    for (unsigned int k = geometry.cell_face_start[c];
         k < geometry.cell_face_start[c + 1];
         ++k)
      {
        const unsigned int i = geometry.cell_faces[k];
        out += (geometry.interior_faces[i].a == c ? 1. : -1.) * flux_pred[i];
      }
    for (unsigned int k = geometry.cell_bface_start[c];
         k < geometry.cell_bface_start[c + 1];
         ++k)
      out += bflux_pred[geometry.cell_bfaces[k]];
    return out;
  }

  template <int dim>
  double
  GranularSolver<dim>::face_value(
    const FiniteVolumeGeometry<dim>                        &geometry,
    const typename FiniteVolumeGeometry<dim>::InteriorFace &f,
    const unsigned int                                      c,
    const std::vector<double>                              &phi) const
  {
    if (reconstruction == Reconstruction::constant)
      return phi[c];
    const double offset =
      (c == f.a ? 1. : -1.) * geometry.distance_on_side(f, c);
    // Clamped against round-off only: the limiter keeps it in range.
    return std::clamp(phi[c] + offset * (phi_gradient[c] * f.direction),
                      0.,
                      std::max(phi[c], run.phi_max));
  }

  template <int dim>
  void
  GranularSolver<dim>::limit_reconstructed_fluxes(
    const FiniteVolumeGeometry<dim> &geometry,
    GhostExchange<dim>              &exchange,
    const std::vector<double>       &phi,
    const std::vector<double>       &donor_factor,
    const double                     dt)
  {
    // Zalesak's flux-corrected transport: the reconstruction's flux is the
    // upwind flux plus an antidiffusive part, and that part is limited so
    // that no cell ends the predictor outside the range of phi_s in its
    // neighbourhood (and its upwind prediction). Forward Euler with the
    // limited reconstruction alone is not bounded at the CFL numbers used
    // here: a block of phi_max / 2 carried obliquely reached phi_max.
    const auto         &cells  = geometry.cells;
    const auto          nfaces = geometry.interior_faces.size();
    const double        empty  = empty_fraction * run.phi_max;
    std::vector<double> anti(nfaces, 0.), reconstructed(nfaces, 0.);
    for (unsigned int i = 0; i < nfaces; ++i)
      {
        const auto &f = geometry.interior_faces[i];
        if (std::max(phi[f.a], phi[f.b]) <= empty)
          continue;
        const unsigned int c = (u_pred[i] > 0 ? f.a : f.b);
        // A donor whose upwind outflow was scaled down to what it holds
        // sends no more: its faces stay as in the upwind scheme, whose net
        // flux keeps the sign of u~.
        if (donor_factor[c] < 1)
          continue;
        reconstructed[i] = face_value(geometry, f, c, phi);
        anti[i]          = (reconstructed[i] - phi[c]) * u_pred[i] * f.area;
      }

    // The fraction of its antidiffusive inflow (r_in) and outflow (r_out)
    // each owned cell can take.
    std::vector<double> r_in(cells.size(), 1.), r_out(cells.size(), 1.);
    for (unsigned int c = 0; c < cells.size(); ++c)
      {
        if (!geometry.cell_owned[c])
          continue;
        double in_anti = 0, out_anti = 0;
        for (unsigned int k = geometry.cell_face_start[c];
             k < geometry.cell_face_start[c + 1];
             ++k)
          {
            const unsigned int i = geometry.cell_faces[k];
            // Antidiffusive flux into c.
            const double gain =
              (geometry.interior_faces[i].a == c ? -1. : 1.) * anti[i];
            (gain > 0 ? in_anti : out_anti) += std::abs(gain);
          }
        // (flux_pred holds the upwind, positivity-scaled fluxes still.)
        const double V = geometry.cell_volume[c];
        const double phi_low =
          phi[c] - dt * net_predicted_outflow(geometry, c) / V;
        auto [lo, hi] = neighbour_range(geometry, c, phi);
        lo            = std::max(0., std::min(lo, phi_low));
        hi            = std::max(hi, phi_low);
        if (in_anti > 0)
          r_in[c] = std::min(1., (hi - phi_low) * V / (dt * in_anti));
        if (out_anti > 0)
          r_out[c] =
            std::min(1., std::max(0., phi_low - lo) * V / (dt * out_anti));
      }
    exchange.update(r_in);
    exchange.update(r_out);

    for (unsigned int i = 0; i < nfaces; ++i)
      {
        if (anti[i] == 0)
          continue;
        const auto &f = geometry.interior_faces[i];
        // A positive anti moves grains from a to b.
        const double C = anti[i] > 0 ? std::min(r_out[f.a], r_in[f.b]) :
                                       std::min(r_in[f.a], r_out[f.b]);
        flux_pred[i] += C * anti[i];
        face_phi[i] += C * (reconstructed[i] - face_phi[i]);
      }
  }

  template <int dim>
  void
  GranularSolver<dim>::initialize(const RunParameters           &run_,
                                  const BoundaryConditions<dim> &bc_)
  {
    run     = run_;
    bc      = &bc_;
    gravity = buoyant_gravity<dim>(run);
  }

  template <int dim>
  double
  GranularSolver<dim>::stable_time_step(
    const FiniteVolumeGeometry<dim> &geometry,
    const State<dim>                &state,
    const MPI_Comm                   comm) const
  {
    double       dt   = run.max_time_step;
    const double gain = gravity.norm() * run.max_time_step;
    for (unsigned int c = 0; c < geometry.cells.size(); ++c)
      if (geometry.cell_owned[c] && state.phi[c] > 0)
        {
          // The face speeds of the next step are at most |v| + |g| dt, or
          // the fluid's speed where the drag pulls the grains along.
          double speed = state.velocity[c].norm() + gain;
          if (forcing)
            speed =
              std::max(speed, forcing->fluid_velocity[c].norm()) +
              forcing->pressure_acceleration[c].norm() * run.max_time_step;
          if (speed > 0)
            dt = std::min(dt, run.cfl_number * geometry.cell_h[c] / speed);
        }
    return Utilities::MPI::min(dt, comm);
  }

  template <int dim>
  void
  GranularSolver<dim>::predict(const FiniteVolumeGeometry<dim> &geometry,
                               GhostExchange<dim>              &exchange,
                               const State<dim>                &state,
                               const double                     dt,
                               PressureSystem<dim>             &system,
                               const bool                       first_pass)
  {
    const auto  &cells  = geometry.cells;
    const double rho    = run.grain_density;
    const double empty  = empty_fraction * run.phi_max;
    const auto   nfaces = geometry.interior_faces.size();
    const auto   nbf    = geometry.boundary_faces.size();

    // The face loops below write every entry of the per-face arrays (also
    // the defaults of the faces they skip): filling them first as well cost
    // a sweep over memory per array.
    u_pred.resize(nfaces);
    surface.resize(nfaces);
    flux_pred.resize(nfaces);
    weight.resize(nfaces);
    distance.resize(nfaces);
    system.interior_transmissibility.resize(nfaces);
    // Without a fluid the drag's relaxation is 1 and the push 0 on every
    // face: not stored (relaxation()).
    relax.resize(forcing ? nfaces : 0);
    fluid_push.resize(forcing ? nfaces : 0);
    face_phi.resize(nfaces);
    bu_pred.assign(nbf, 0.);
    bflux_pred.assign(nbf, 0.);
    system.boundary_transmissibility.assign(nbf, 0.);
    brelax.assign(nbf, 1.);
    // What each cell sends in the predictor (upwind, before the positivity
    // scaling), summed by the face loops as they go.
    upwind_outflow.assign(cells.size(), 0.);
    // Which cells bear load is decided by p^n, also in later passes (which
    // see the p_s of the pass before in the state).
    if (first_pass && maximum_coupling_passes() > 1)
      load_pressure = state.pressure;
    const std::vector<double> &p_n =
      maximum_coupling_passes() > 1 ? load_pressure : state.pressure;
    touched.resize(cells.size());
    loaded.resize(cells.size());
    for (unsigned int c = 0; c < cells.size(); ++c)
      {
        touched[c] = state.phi[c] > 0;
        loaded[c]  = bears_load(p_n[c], geometry.cell_h[c]);
      }
    // The velocity the step starts from: v^n, plus the guess of this step's
    // friction impulse (dt times the last step's friction acceleration)
    // when the predictor carries it.
    if (carries_friction_impulse())
      {
        v_start = state.velocity;
        for (unsigned int c = 0; c < cells.size(); ++c)
          v_start[c] += dt * state.friction_acceleration[c];
      }
    const auto &v0 = start_velocity(state);
    compute_phi_gradients(geometry, exchange, state.phi);

    for (unsigned int i = 0; i < nfaces; ++i)
      {
        const auto  &f    = geometry.interior_faces[i];
        const double pa   = state.phi[f.a];
        const double pb   = state.phi[f.b];
        const double pmax = std::max(pa, pb);
        // Traces of grains on both sides: nothing to move (and nothing to
        // divide by).
        if (pmax <= empty)
          {
            u_pred[i]    = 0;
            flux_pred[i] = 0;
            distance[i]  = 1;
            if (forcing)
              {
                relax[i]      = 1;
                fluid_push[i] = 0;
              }
            face_phi[i] = pb;
            continue;
          }
        touched[f.a] = touched[f.b] = 1;
        // Mass-weighted face velocity plus gravity as the difference of
        // g.x between the centroids.
        const Tensor<1, dim> v = (pa * v0[f.a] + pb * v0[f.b]) / (pa + pb);
        double               u = f.normal * v + dt * (gravity * f.direction);
        if (forcing)
          {
            // Implicit drag toward the fluid, mass-weighted like v, and the
            // fluid pressure as a difference between the centroids (the
            // operator of gravity and of p_s).
            const auto  &F = *forcing;
            const double k =
              (pa * F.drag_rate[f.a] + pb * F.drag_rate[f.b]) / (pa + pb);
            const double ks = (pa * F.stabilisation_rate[f.a] +
                               pb * F.stabilisation_rate[f.b]) /
                              (pa + pb);
            const Tensor<1, dim> vf =
              (pa * F.fluid_velocity[f.a] + pb * F.fluid_velocity[f.b]) /
              (pa + pb);
            fluid_push[i] =
              -(F.pressure[f.b] - F.pressure[f.a]) / (rho * f.distance);
            relax[i] = 1. / (1. + dt * (k + ks));
            u        = (u + dt * k * (f.normal * vf) + dt * fluid_push[i] +
                 dt * ks * (f.normal * v)) *
                relax[i];
          }
        // The upwind cell's phi_s carries the first-order flux; a
        // reconstruction adds its correction below.
        const double up = (u > 0 ? pa : pb);
        // The upwind material's phi_s on the face (the limiter below puts
        // the reconstructed face value there).
        face_phi[i]  = up;
        u_pred[i]    = u;
        flux_pred[i] = up * u * f.area;
        upwind_outflow[flux_pred[i] > 0 ? f.a : f.b] += std::abs(flux_pred[i]);
        // Ghost-fluid free surface: between a cell that bears load (p_s > 0
        // in the last step) and one that does not, p_s = 0 holds at the
        // surface inside the unloaded cell, at the height its fill gives
        // above the face, not at its centroid. The loaded cell then carries
        // the weight of the material above it to second order.
        distance[i]   = f.distance;
        const bool la = loaded[f.a];
        const bool lb = loaded[f.b];
        if (la != lb)
          {
            const double d_loaded =
              geometry.distance_on_side(f, la ? f.a : f.b);
            const double fill = std::min(1., (la ? pb : pa) / run.phi_max);
            distance[i]       = d_loaded + 2. * fill * (f.distance - d_loaded);
          }
      }

    outflow = inflow = 0;
    for (unsigned int j = 0; j < nbf; ++j)
      {
        const auto  &f  = geometry.boundary_faces[j];
        const double pa = state.phi[f.a];
        // The cell's own predicted normal velocity, with the implicit drag.
        double u = f.normal * v0[f.a] + dt * (gravity * f.direction);
        if (forcing)
          {
            const auto  &F  = *forcing;
            const double ks = F.stabilisation_rate[f.a];
            brelax[j]       = 1. / (1. + dt * (F.drag_rate[f.a] + ks));
            u               = (u + dt * f.normal *
                       (F.drag_rate[f.a] * F.fluid_velocity[f.a] +
                        F.pressure_acceleration[f.a] + ks * v0[f.a])) *
                brelax[j];
          }
        switch (f.kind)
          {
            case BoundaryKind::wall:
              bu_pred[j] = u;
              break;
            case BoundaryKind::open:
              if (pa > empty)
                {
                  bu_pred[j] = u;
                  // Nothing enters through an open boundary.
                  bflux_pred[j] = pa * std::max(u, 0.) * f.area;
                  system.boundary_transmissibility[j] =
                    dt * dt * f.area * brelax[j] / (rho * f.distance);
                }
              break;
            case BoundaryKind::inflow:
              touched[f.a]  = 1;
              bflux_pred[j] = bc->inflow_solid_fraction *
                              (bc->inflow_velocity * f.normal) * f.area;
              break;
          }
        if (bflux_pred[j] > 0)
          upwind_outflow[f.a] += bflux_pred[j];
      }

    // Positivity: no cell may send more in the predictor than it holds
    // (upwind transport alone guarantees it only for CFL <= 1/(2 dim)). The
    // outflows of a donor are scaled down together; done before the QP, so
    // the constraint still acts on exactly the fluxes that are transported.
    auto &factor = positivity_factor;
    factor.assign(cells.size(), 1.);
    for (unsigned int c = 0; c < cells.size(); ++c)
      {
        // (A round-off negative content sends nothing.)
        const double content =
          std::max(state.phi[c], 0.) * geometry.cell_volume[c];
        const double out = upwind_outflow[c];
        if (geometry.cell_owned[c] && out > 0 && dt * out > content)
          factor[c] = content / (dt * out);
      }
    exchange.update(factor);
    // Usually no cell is scaled: the sweep over the faces is then skipped
    // (a factor of 1 leaves a flux as it is, to the bit). The ghosts count:
    // a face here whose donor is a ghost is scaled by the factor its owner
    // set.
    if (std::any_of(factor.begin(), factor.end(), [](const double x) {
          return x < 1.;
        }))
      {
        for (unsigned int i = 0; i < nfaces; ++i)
          {
            const auto &f = geometry.face_links[i];
            flux_pred[i] *= factor[flux_pred[i] > 0 ? f.a : f.b];
          }
        for (unsigned int j = 0; j < nbf; ++j)
          if (bflux_pred[j] > 0)
            bflux_pred[j] *= factor[geometry.boundary_faces[j].a];
      }

    if (reconstruction != Reconstruction::constant)
      limit_reconstructed_fluxes(geometry, exchange, state.phi, factor, dt);

    net_outflow.assign(cells.size(), 0.);
    for (unsigned int i = 0; i < nfaces; ++i)
      {
        const auto  &f    = geometry.face_links[i];
        const double pa   = state.phi[f.a];
        const double pb   = state.phi[f.b];
        const double pmax = std::max(pa, pb);
        // (Summed face by face in the order of each cell's own list of
        // faces, so the same sums as net_predicted_outflow() gives, to the
        // bit, without a second sweep over the faces.)
        net_outflow[f.a] += flux_pred[i];
        net_outflow[f.b] -= flux_pred[i];
        if (pmax <= empty)
          {
            surface[i]                          = 0;
            weight[i]                           = 0;
            system.interior_transmissibility[i] = 0;
            continue;
          }
        const double u = u_pred[i];
        // The upwind cell's phi_s, and what the flux carries of it (the
        // same without a reconstruction).
        const double up   = (u > 0 ? pa : pb);
        const double up_f = face_phi[i];
        // The pressure accelerates the material the flux carries. Where the
        // upwind cell is (nearly) empty the face is a free surface and the
        // pressure acts on the material on the other side, so that p_s = 0
        // holds at the surface and A stays definite; the blend is continuous
        // so that a trace of grains does not switch the operator. Whether a
        // face is a free surface is a property of the cells, not of the
        // reconstructed value.
        const double other = (u > 0 ? pb : pa);
        const double blend =
          std::max(0., 1. - up / (surface_fraction * run.phi_max));
        const double pushed = up_f + (std::max(other, up_f) - up_f) * blend;
        // A free surface only where one side holds much more than the other.
        surface[i] = blend * (1. - up / std::max(other, up));
        weight[i]  = pushed / (rho * pmax) * relaxation(i);
        system.interior_transmissibility[i] =
          dt * dt * f.area * weight[i] / distance[i];
      }

    for (unsigned int j = 0; j < nbf; ++j)
      net_outflow[geometry.boundary_faces[j].a] += bflux_pred[j];

    // phi~ and b on the owned cells.
    system.rhs.assign(cells.size(), 0.);
    system.predicted_phi.assign(cells.size(), 0.);
    for (unsigned int c = 0; c < cells.size(); ++c)
      {
        if (!geometry.cell_owned[c])
          continue;
        const double V = geometry.cell_volume[c];
        if (!touched[c])
          {
            system.predicted_phi[c] = state.phi[c];
            system.rhs[c]           = V * (state.phi[c] - run.phi_max);
            continue;
          }
        system.predicted_phi[c] = state.phi[c] - dt * net_outflow[c] / V;
        system.rhs[c]           = V * (system.predicted_phi[c] - run.phi_max);
      }
  }

  template <int dim>
  double
  GranularSolver<dim>::correct_velocities(
    const FiniteVolumeGeometry<dim> &geometry,
    GhostExchange<dim>              &exchange,
    const double                     dt,
    State<dim>                      &state)
  {
    const auto  &cells = geometry.cells;
    const double rho   = run.grain_density;
    const double empty = empty_fraction * run.phi_max;
    const auto  &p     = state.pressure;

    // Corrected fluxes and the final velocity of the material on each face.
    // (Every entry written by the loop: no copy or fill beforehand.)
    const auto nfaces = flux_pred.size();
    flux.resize(nfaces);
    du.resize(nfaces);
    u_material.resize(nfaces);
    for (unsigned int i = 0; i < nfaces; ++i)
      {
        const auto  &f    = geometry.face_links[i];
        const double pmax = std::max(state.phi[f.a], state.phi[f.b]);
        if (pmax <= empty)
          {
            flux[i]       = flux_pred[i];
            du[i]         = 0;
            u_material[i] = 0;
            continue;
          }
        const double dp = -dt * (p[f.b] - p[f.a]) / (rho * pmax * distance[i]);
        flux[i]         = flux_pred[i] + weight[i] * rho * pmax * dp * f.area;
        // The weight carries the drag's relaxation; so does the impulse.
        const double dp_relaxed = dp * relaxation(i);
        // The velocity of the predictor's upwind material after the
        // correction, from the fraction of its predicted flux that is left:
        // between 0 (stopped, or pushed back) and u~.
        du[i]               = dp_relaxed;
        const double f_pred = flux_pred[i];
        const double left   = f_pred != 0 ? flux[i] / f_pred : 1.;
        u_material[i]       = std::clamp(left, 0., 1.) * u_pred[i];
      }
    bflux = bflux_pred;
    std::vector<double> bdu(bu_pred.size(), 0.);
    for (unsigned int j = 0; j < bflux.size(); ++j)
      {
        const auto &f = geometry.boundary_faces[j];
        if (f.kind == BoundaryKind::open && state.phi[f.a] > empty)
          {
            const double d =
              dt * p[f.a] / (rho * state.phi[f.a] * f.distance) * brelax[j];
            bdu[j] = d;
            // The pressure moves the cell's own material out: phi_a d |f|.
            bflux[j] += state.phi[f.a] * d * f.area;
          }
        else if (f.kind == BoundaryKind::wall)
          bdu[j] = bc->wall_velocity(f.id, f.center) * f.normal - bu_pred[j];
      }

    // New velocities before transport: gravity plus the least-squares
    // reconstruction of the face impulses. It is exact for a uniform
    // acceleration, so the impulses that balance gravity cancel it exactly.
    const double g_norm = gravity.norm();
    const auto  &v0     = start_velocity(state);
    // Contact, by the new p_s, as a flag per cell (see predict()).
    loaded.resize(cells.size());
    for (unsigned int c = 0; c < cells.size(); ++c)
      loaded[c] = bears_load(p[c], geometry.cell_h[c]);
    v_new.assign(cells.size(), Tensor<1, dim>());
    for (unsigned int c = 0; c < cells.size(); ++c)
      {
        if (!geometry.cell_owned[c])
          continue;
        v_new[c] = v0[c];
        if (state.phi[c] <= 0)
          continue;
        double k_c = 0, ks_c = 0;
        if (forcing)
          {
            k_c  = forcing->drag_rate[c];
            ks_c = forcing->stabilisation_rate[c];
          }
        else
          v_new[c] += dt * gravity;
        Tensor<2, dim> M;
        Tensor<1, dim> r;
        // The fluid pressure's push as the faces see it, fitted like the
        // impulses, so that the impulses that hold a packed bed against it
        // cancel it in the cell too (also where the bed ends, where a cell
        // average of grad p would not).
        Tensor<1, dim> r_push;
        double         largest = 0;
        for (unsigned int k = geometry.cell_face_start[c];
             k < geometry.cell_face_start[c + 1];
             ++k)
          {
            const unsigned int i = geometry.cell_faces[k];
            const auto        &f = geometry.interior_faces[i];
            // The impulse of a face is borne by the material on both sides:
            // a face to an (almost) empty cell is a free surface and counts
            // (almost) nothing for the dense side; for the thin side it is
            // what it rests on.
            const double w =
              f.area * f.distance *
              std::min(1.,
                       std::min(state.phi[f.a], state.phi[f.b]) / state.phi[c]);
            if (w <= 0)
              continue;
            // The face moves at `final` after the correction. Where the
            // solid pressure acts on either side, material that runs into
            // the face faster than that is stopped there (inelastic contact:
            // a thin layer landing on a bed); material that moves away only
            // feels the pressure impulse. At rest both give the same
            // impulse. Without load on either side there is no contact:
            // grains falling onto slower unloaded ones keep falling into
            // them, and the QP stops them once phi_s reaches phi_max.
            // (Stopped there as well, a layer below phi_max was held off
            // the one beneath it and compacted only by the g dt of each
            // step: dense flows lost their load, and their friction, as dt
            // shrank. doc/theory.md, Time-step dependence.)
            double own = f.normal * v0[c] + dt * (gravity * f.direction);
            if (forcing)
              own = (own + dt * (k_c * (f.normal * forcing->fluid_velocity[c]) +
                                 fluid_push[i] + ks_c * (f.normal * v0[c]))) /
                    (1. + dt * (k_c + ks_c));
            const double final_velocity =
              u_pred[i] + du[i] +
              surface[i] * (u_material[i] - u_pred[i] - du[i]);
            const double gap =
              (c == f.a ? own - final_velocity : final_velocity - own);
            double impulse = du[i];
            if (gap > 0)
              {
                // Without contact the approach keeps at most the speed of a
                // fall through the cell, sqrt(2 |g| h), on faces of every
                // direction: a trace above a slower, heavier cell, which the
                // mass-weighted face velocity does not let through, would
                // otherwise gain g dt each step in place (and set the CFL
                // step). Contact is a load above round-off (the same test
                // as the predictor's, so that an interior-point solver's
                // small positive p is none); without gravity the cap is 0
                // and every approach is stopped, as before. A cell much
                // lighter than the one it runs into joins it (stopped too):
                // the face moves at the heavy side's speed, so the capped
                // approach would stay in place as a speed of a splash that
                // never arrives (kinetic energy that never decays).
                const unsigned int other = (c == f.a ? f.b : f.a);
                const bool         stopped =
                  loaded[f.a] || loaded[f.b] ||
                  state.phi[c] < light_fraction * state.phi[other];
                const double keep =
                  stopped ?
                    0. :
                    std::min(gap, std::sqrt(2. * g_norm * geometry.cell_h[c]));
                impulse = (final_velocity - own) * (1. - keep / gap);
              }
            M += w * outer_product(f.direction, f.direction);
            r += w * impulse * f.direction;
            if (forcing)
              r_push += w * fluid_push[i] * f.direction;
            largest = std::max(largest, std::abs(impulse));
          }
        for (unsigned int k = geometry.cell_bface_start[c];
             k < geometry.cell_bface_start[c + 1];
             ++k)
          {
            const unsigned int j = geometry.cell_bfaces[k];
            const auto        &f = geometry.boundary_faces[j];
            if (f.kind != BoundaryKind::wall)
              continue;
            const double w = f.area * f.distance;
            M += w * outer_product(f.direction, f.direction);
            r += w * bdu[j] * f.direction;
            // A wall's predictor took the cell's own push.
            if (forcing)
              r_push += w * (f.normal * forcing->pressure_acceleration[c]) *
                        f.direction;
            largest = std::max(largest, std::abs(bdu[j]));
          }
        const double tr = trace(M);
        if (forcing)
          {
            // The implicit drag relaxes toward the fluid's velocity.
            Tensor<1, dim> push = forcing->pressure_acceleration[c];
            if (tr > 0)
              {
                Tensor<2, dim> Mr = M;
                for (unsigned int d = 0; d < dim; ++d)
                  Mr[d][d] += 1e-10 * tr;
                push = invert(Mr) * r_push;
              }
            v_new[c] = (v_new[c] + dt * (gravity + push +
                                         k_c * forcing->fluid_velocity[c] +
                                         ks_c * v0[c])) /
                       (1. + dt * (k_c + ks_c));
          }
        if (tr > 0)
          {
            // Regularised so that directions without faces get no impulse.
            for (unsigned int d = 0; d < dim; ++d)
              M[d][d] += 1e-10 * tr;
            // A fit to face values never exceeds them by more than sqrt(dim)
            // when the faces span the space; on a cell where the weighted
            // faces nearly line up the fit is ill-conditioned, and this
            // bound keeps it from inventing an impulse.
            Tensor<1, dim> dv    = invert(M) * r;
            const double   bound = std::sqrt(double(dim)) * largest;
            if (dv.norm() > bound)
              dv *= bound / dv.norm();
            v_new[c] += dv;
          }
      }
    exchange.update(v_new);

    // Friction acts on the corrected velocity, with the new p_s: on a
    // velocity that no longer holds the part the pressure removes, so a
    // pile at rest gains no downhill speed from gravity. When the predictor
    // carried J, friction acts on the corrected velocity without it, and
    // what it changes there is the next J.
    friction_result = FrictionResult();
    if (!friction || !friction->active())
      return 0;
    const bool carried = carries_friction_impulse();
    auto      &a       = state.friction_acceleration;
    if (carried)
      for (unsigned int c = 0; c < cells.size(); ++c)
        v_new[c] -= dt * a[c];
    const std::vector<Tensor<1, dim>> v_free =
      carried ? v_new : std::vector<Tensor<1, dim>>();
    friction_result =
      friction->apply(geometry, exchange, state.phi, p, distance, dt, v_new);
    if (!carried)
      return 0;
    double change = 0;
    for (unsigned int c = 0; c < cells.size(); ++c)
      {
        if (!geometry.cell_owned[c])
          continue;
        const Tensor<1, dim> J = state.phi[c] > holding_fraction * run.phi_max ?
                                   v_new[c] - v_free[c] :
                                   Tensor<1, dim>();
        change                 = std::max(change, (J - dt * a[c]).norm());
        a[c]                   = J / dt;
      }
    exchange.update(a);
    const double scale = (g_norm > 0 ? g_norm : 1e-3) * dt;
    return Utilities::MPI::max(change, geometry.communicator) / scale;
  }

  template <int dim>
  void
  GranularSolver<dim>::transport(const FiniteVolumeGeometry<dim> &geometry,
                                 GhostExchange<dim>              &exchange,
                                 const double                     dt,
                                 State<dim>                      &state)
  {
    const auto  &cells = geometry.cells;
    const double empty = empty_fraction * run.phi_max;

    // Transport of phi_s and of the momentum with the corrected fluxes:
    // each cell's net outflow of both, summed face by face (one sweep over
    // the faces; each cell receives its faces' terms in the order of its own
    // list, interior faces first).
    auto &dphi = phi_outflow;
    auto &dm   = momentum_outflow;
    dphi.assign(cells.size(), 0.);
    dm.assign(cells.size(), Tensor<1, dim>());
    for (unsigned int i = 0; i < flux.size(); ++i)
      {
        const auto          &f       = geometry.face_links[i];
        const double         F       = flux[i];
        const Tensor<1, dim> carried = F * v_new[F > 0 ? f.a : f.b];
        dphi[f.a] += F;
        dm[f.a] += carried;
        dphi[f.b] += -F;
        dm[f.b] += -carried;
      }
    double out_local = 0, in_local = 0;
    for (unsigned int j = 0; j < bflux.size(); ++j)
      {
        const auto        &f = geometry.boundary_faces[j];
        const unsigned int c = f.a;
        // (Boundary faces are those of owned cells only: the totals count
        // each once over the ranks.)
        Assert(geometry.cell_owned[c], ExcInternalError());
        dphi[c] += bflux[j];
        if (!touched[c])
          continue;
        if (f.kind == BoundaryKind::inflow)
          {
            dm[c] += bflux[j] * bc->inflow_velocity;
            in_local -= dt * bflux[j];
          }
        else
          {
            dm[c] += bflux[j] * v_new[c];
            out_local += dt * bflux[j];
          }
      }
    for (unsigned int c = 0; c < cells.size(); ++c)
      {
        if (!geometry.cell_owned[c])
          continue;
        if (!touched[c])
          {
            // Empty, and no face moves grains: it stays empty and at rest.
            state.solid_rate[c] = 0;
            state.velocity[c]   = Tensor<1, dim>();
            continue;
          }
        const double   V       = geometry.cell_volume[c];
        const double   phi_old = state.phi[c];
        const double   phi_new = phi_old - dt * dphi[c] / V;
        Tensor<1, dim> m       = phi_old * v_new[c] - dt * dm[c] / V;
        state.phi[c]           = phi_new;
        state.solid_rate[c]    = (phi_new - phi_old) / dt;
        // In (nearly) empty cells v_s is undefined: divide the momentum with
        // a floor, so that traces of grains carry no velocity of their own.
        state.velocity[c] = m / std::max(phi_new, empty);
      }

    // No-slip walls without friction: the grains next to them take the
    // wall's tangential velocity within the step (with friction the
    // implicit step holds them).
    const bool reset_no_slip = !(friction && friction->handles_no_slip());
    for (unsigned int j = 0;
         reset_no_slip && j < geometry.boundary_faces.size();
         ++j)
      {
        const auto &f = geometry.boundary_faces[j];
        if (f.kind != BoundaryKind::wall || !bc->no_slip(f.id) ||
            state.phi[f.a] <= 0)
          continue;
        const Tensor<1, dim> vw  = bc->wall_velocity(f.id, f.center);
        Tensor<1, dim>       rel = state.velocity[f.a] - vw;
        rel                      = (rel * f.normal) * f.normal;
        state.velocity[f.a]      = vw + rel;
      }

    const MPI_Comm comm = geometry.communicator;
    outflow             = Utilities::MPI::sum(out_local, comm);
    inflow              = Utilities::MPI::sum(in_local, comm);
    exchange.update(state.phi);
    exchange.update(state.velocity);
  }

  template class GranularSolver<2>;
  template class GranularSolver<3>;
} // namespace Sable
