#include <deal.II/base/mpi.h>
#include <deal.II/base/timer.h>
#include <deal.II/lac/solver_cg.h>
#include <deal.II/lac/solver_control.h>

#include <sable/granular/friction_solver.h>
#include <sable/granular/granular_solver.h>

#include <algorithm>
#include <cmath>
#include <sstream>

namespace Sable
{
  using namespace dealii;

  template <int dim>
  void
  FrictionSolver<dim>::declare_parameters(ParameterHandler &prm)
  {
    prm.enter_subsection("Friction");
    prm.declare_entry("Model name",
                      "none",
                      Patterns::Selection(
                        PluginRegistry<FrictionModel<dim>>::names()),
                      "The frictional stress of the granular phase, |tau| = "
                      "mu p_s:" +
                        PluginRegistry<FrictionModel<dim>>::descriptions());
    prm.declare_entry("Regularisation rate",
                      "0.001",
                      Patterns::Double(1e-12),
                      "delta, in 1/s: a face (or wall) that sticks carries "
                      "its traction t like a viscous material of viscosity "
                      "mu p_s / (2 delta), so material loaded below its "
                      "bound creeps at a shear rate of at most 2 delta "
                      "(t / mu p_s); smaller is closer to Coulomb and "
                      "stiffer (it is implicit, so dt does not depend on "
                      "it).");
    prm.declare_entry("Maximum stick-slip iterations",
                      "30",
                      Patterns::Integer(1, 1000),
                      "At most this many passes per step over the set of "
                      "faces that slip (one AMG set-up and dim CG solves "
                      "each); the passes stop when the set no longer changes "
                      "(usually after one pass at rest, a few when a pile "
                      "starts or stops). Where it flows, the slip rates "
                      "converge slowly; what is left carries over to the "
                      "next step (a lagged viscosity). The statistics carry "
                      "the count and the largest traction over its bound.");
    prm.declare_entry("Slip rate tolerance",
                      "0.001",
                      Patterns::Double(0.),
                      "The passes also wait until no slipping face changes "
                      "its slip rate by more than this fraction between "
                      "passes.");
    prm.declare_entry("Linear solver tolerance",
                      "1e-8",
                      Patterns::Double(1e-16, 1.),
                      "Relative residual of the CG solves.");
    PluginRegistry<FrictionModel<dim>>::declare_all(prm);
    prm.leave_subsection();
  }

  template <int dim>
  void
  FrictionSolver<dim>::parse_parameters(ParameterHandler              &prm,
                                        const RunParameters           &run_,
                                        const BoundaryConditions<dim> &bc_)
  {
    run = run_;
    bc  = &bc_;
    prm.enter_subsection("Friction");
    model_name       = prm.get("Model name");
    delta            = prm.get_double("Regularisation rate");
    max_passes       = prm.get_integer("Maximum stick-slip iterations");
    slip_tolerance   = prm.get_double("Slip rate tolerance");
    linear_tolerance = prm.get_double("Linear solver tolerance");
    model            = PluginRegistry<FrictionModel<dim>>::create(model_name);
    prm.enter_subsection(
      PluginRegistry<FrictionModel<dim>>::subsection_name(model_name));
    model->parse_parameters(prm);
    prm.leave_subsection();
    prm.leave_subsection();
    bulk = model_name != "none";
    wall = false;
    for (const unsigned int id : bc->named_ids())
      wall = wall || bc->wall_friction(id) > 0;
  }

  template <int dim>
  std::string
  FrictionSolver<dim>::describe() const
  {
    std::ostringstream s;
    s << model->describe();
    if (active())
      s << ", implicit, delta = " << delta << " 1/s";
    return s.str();
  }

  template <int dim>
  void
  FrictionSolver<dim>::reinit(const FiniteVolumeGeometry<dim> &geometry)
  {
    if (!active())
      return;
    geometry.make_sparsity(sparsity);
    matrix.reinit(sparsity);
    face_slip.clear();
    wall_slip.clear();
    face_rate.clear();
    wall_rate.clear();
  }

  template <int dim>
  double
  FrictionSolver<dim>::face_pressure(const FiniteVolumeGeometry<dim> &geometry,
                                     const unsigned int               i,
                                     const std::vector<double>       &pressure,
                                     const std::vector<double>       &distance)
  {
    const auto  &f  = geometry.interior_faces[i];
    const double pa = pressure[f.a], pb = pressure[f.b];
    if (std::abs(distance[i] - f.distance) > 1e-12 * f.distance)
      {
        // A free surface inside the cell without pressure: interpolate to
        // p = 0 at the surface, as the pressure correction does.
        const double d_packed =
          geometry.distance_on_side(f, pa >= pb ? f.a : f.b);
        return std::max(pa, pb) * (distance[i] - d_packed) / distance[i];
      }
    // Linear between the centroids: the share of a's distance weights b.
    const double da = geometry.distance_on_side(f, f.a);
    return (pa * (f.distance - da) + pb * da) / f.distance;
  }

  template <int dim>
  FrictionResult
  FrictionSolver<dim>::apply(const FiniteVolumeGeometry<dim> &geometry,
                             GhostExchange<dim>              &exchange,
                             const std::vector<double>       &phi,
                             const std::vector<double>       &pressure,
                             const std::vector<double>       &distance,
                             const double                     dt,
                             std::vector<Tensor<1, dim>>     &velocity)
  {
    const Timer    clock;
    FrictionResult result;
    if (!active())
      return result;
    const auto  &cells   = geometry.cells;
    const auto   n       = cells.size();
    const auto   nf      = geometry.interior_faces.size();
    const auto   nb      = geometry.boundary_faces.size();
    const double rho     = run.grain_density;
    const double holding = GranularSolver<dim>::holding_fraction * run.phi_max;
    const double empty   = GranularSolver<dim>::empty_fraction * run.phi_max;
    const MPI_Comm comm  = geometry.communicator;

    // Which faces slip is the warm start of the next step while the mesh
    // stays.
    if (face_slip.size() != nf || wall_slip.size() != nb)
      {
        face_slip.assign(nf, 0);
        wall_slip.assign(nb, 0);
        face_rate.assign(nf, 0.);
        wall_rate.assign(nb, 0.);
      }

    // The bound |t| <= mu p_f |f| of every face and wall. An interior face
    // relates its traction to the rate
    // r = |v_b - v_a| / d (twice |D'| in simple shear); a wall to the slip
    // rate |v - v_w|_t / d.
    std::vector<double> bound(nf, 0.), wall_bound(nb, 0.);
    for (unsigned int i = 0; i < nf && bulk; ++i)
      {
        const auto  &f  = geometry.interior_faces[i];
        const double pf = face_pressure(geometry, i, pressure, distance);
        if (pf <= 0)
          continue;
        const Tensor<1, dim> jump = velocity[f.b] - velocity[f.a];
        const double         r    = jump.norm() / f.distance;
        bound[i] =
          model->coefficient(r, pf, rho, run.grain_diameter) * pf * f.area;
      }
    auto wall_slip_velocity = [&](const unsigned int j) {
      const auto          &f = geometry.boundary_faces[j];
      const Tensor<1, dim> rel =
        velocity[f.a] - bc->wall_velocity(f.id, f.center);
      return Tensor<1, dim>(rel - (rel * f.normal) * f.normal);
    };
    // The wall pressure: p_s extrapolated from the centroid with the
    // normal balance of a wall (no normal acceleration there),
    // dp/dn = rho_s phi_s g.n.
    const Tensor<1, dim> gravity = buoyant_gravity<dim>(run);
    for (unsigned int j = 0; j < nb; ++j)
      {
        const auto &f = geometry.boundary_faces[j];
        if (f.kind != BoundaryKind::wall || phi[f.a] <= holding)
          continue;
        // (A single layer of grains on a floor bears no load at its
        // centroid but presses on the floor with its weight.)
        const double p_wall =
          std::max(0.,
                   pressure[f.a] +
                     rho * phi[f.a] * f.distance * (gravity * f.direction));
        if (p_wall <= 0)
          continue;
        const Tensor<1, dim> slip = wall_slip_velocity(j);
        // A Coulomb wall with mu_w, or a rough (no-slip) wall where the
        // material next to it shears with the bulk friction.
        double mu = 0;
        if (bc->no_slip(f.id))
          {
            if (!bulk)
              continue;
            mu = model->coefficient(slip.norm() / f.distance,
                                    p_wall,
                                    rho,
                                    run.grain_diameter);
          }
        else
          mu = bc->wall_friction(f.id);
        wall_bound[j] = mu * p_wall * f.area;
      }
    // The implicit coefficient c of a face, traction = c (relative
    // velocity): sticking, c = bound / (2 delta d), stiff, so the face creeps
    // at a rate below 2 delta; slipping, c = bound / |relative velocity of
    // the last pass|, so that the traction is the bound at that slip and,
    // being implicit, can slow the slip but never reverse it.
    auto coefficient =
      [&](const double b, const double d, const bool slip, const double rate) {
        return b / (d * (slip ? std::max(rate, 2 * delta) : 2 * delta));
      };

    // Only the cells that a face or wall with friction touches are solved
    // for: the others keep v* (their row is their mass alone), and the
    // system of the rest is spread evenly over the ranks, so that an empty
    // half of a drum costs nothing here.
    TrilinosWrappers::MPI::Vector x(geometry.owned_dofs, comm), rhs[dim],
      coupled(geometry.owned_dofs, comm);
    for (unsigned int d = 0; d < dim; ++d)
      rhs[d].reinit(geometry.owned_dofs, comm);
    {
      std::vector<char> touched(n, 0);
      for (unsigned int i = 0; i < nf; ++i)
        if (bound[i] > 0)
          touched[geometry.interior_faces[i].a] =
            touched[geometry.interior_faces[i].b] = 1;
      for (unsigned int j = 0; j < nb; ++j)
        if (wall_bound[j] > 0)
          touched[geometry.boundary_faces[j].a] = 1;
      double *const mark = coupled.begin();
      for (unsigned int c = 0; c < n; ++c)
        if (cells[c].owned && touched[c])
          mark[cells[c].position] = 1.;
      coupled.compress(VectorOperation::insert);
    }
    const std::vector<Tensor<1, dim>> v_star(velocity);

    for (unsigned int pass = 0; pass < max_passes; ++pass)
      {
        ++result.passes;
        matrix = 0;
        std::vector<double>         diag(n, 0.);
        std::vector<Tensor<1, dim>> force(n);
        for (unsigned int c = 0; c < n; ++c)
          if (cells[c].owned)
            {
              diag[c]  = rho * std::max(phi[c], empty) * cells[c].volume / dt;
              force[c] = diag[c] * v_star[c];
            }
        for (unsigned int i = 0; i < nf; ++i)
          {
            if (bound[i] <= 0)
              continue;
            const auto  &f = geometry.interior_faces[i];
            const double T =
              coefficient(bound[i], f.distance, face_slip[i], face_rate[i]);
            diag[f.a] += T;
            diag[f.b] += T;
            if (cells[f.a].owned)
              matrix.add(cells[f.a].dof, cells[f.b].dof, -T);
            if (cells[f.b].owned)
              matrix.add(cells[f.b].dof, cells[f.a].dof, -T);
          }
        // Walls act on the tangential slip only: implicit in the whole
        // relative velocity with the normal part put back (the projection
        // owns the normal velocity).
        for (unsigned int j = 0; j < nb; ++j)
          {
            if (wall_bound[j] <= 0)
              continue;
            const auto          &f   = geometry.boundary_faces[j];
            const double         k   = coefficient(wall_bound[j],
                                         f.distance,
                                         wall_slip[j],
                                         wall_rate[j]);
            const Tensor<1, dim> vw  = bc->wall_velocity(f.id, f.center);
            const Tensor<1, dim> rel = velocity[f.a] - vw;
            diag[f.a] += k;
            force[f.a] += k * (vw + (rel * f.normal) * f.normal);
          }
        for (unsigned int c = 0; c < n; ++c)
          if (cells[c].owned)
            {
              matrix.add(cells[c].dof, cells[c].dof, diag[c]);
              for (unsigned int d = 0; d < dim; ++d)
                rhs[d].begin()[cells[c].position] = force[c][d];
            }
        matrix.compress(VectorOperation::add);
        for (unsigned int d = 0; d < dim; ++d)
          rhs[d].compress(VectorOperation::insert);
        system.reinit(matrix, coupled, coupled);
        if (system.size() == 0)
          break;

        // The hierarchy of the first pass preconditions the later ones (the
        // matrices differ only in the coefficients of the faces that changed
        // state); it is rebuilt when CG fails with it.
        bool fresh = false;
        auto build = [&]() {
          amg.reset();
          amg_matrix.copy_from(system.matrix());
          amg = std::make_unique<TrilinosWrappers::PreconditionAMG>();
          TrilinosWrappers::PreconditionAMG::AdditionalData data;
          data.elliptic = true;
          // The stick coefficients are 1e3-1e5 times the mass terms: a
          // high-contrast operator, whose weak couplings ML's default
          // threshold (1e-4) aggregates across. At 0.05 (0.01-0.2 alike)
          // the column collapse at 8192 cells needs 2.7x fewer CG
          // iterations (14852 against 40842 in 30 steps).
          data.aggregation_threshold = 0.05;
          amg->initialize(amg_matrix, data);
          fresh = true;
        };
        if (pass == 0)
          build();

        for (unsigned int d = 0; d < dim; ++d)
          {
            for (unsigned int c = 0; c < n; ++c)
              if (cells[c].owned)
                x.begin()[cells[c].position] = velocity[c][d];
            x.compress(VectorOperation::insert);
            TrilinosWrappers::MPI::Vector xs = system.vector(),
                                          bs = system.vector();
            system.restrict(x, xs);
            system.restrict(rhs[d], bs);
            const TrilinosWrappers::MPI::Vector     start(xs);
            SolverControl                           control(1000,
                                  std::max(linear_tolerance * bs.l2_norm(),
                                           1e-300));
            SolverCG<TrilinosWrappers::MPI::Vector> cg(control);
            for (;;)
              {
                try
                  {
                    cg.solve(system.matrix(), xs, bs, *amg);
                    break;
                  }
                catch (const SolverControl::NoConvergence &e)
                  {
                    AssertThrow(!fresh,
                                ExcMessage(
                                  "The friction solve did not converge: CG "
                                  "residual " +
                                  std::to_string(e.last_residual) + " after " +
                                  std::to_string(e.last_step) +
                                  " iterations. The run stops."));
                    xs = start;
                    build();
                  }
              }
            result.linear_iterations += control.last_step();
            system.extend(xs, x);
            for (unsigned int c = 0; c < n; ++c)
              if (cells[c].owned)
                velocity[c][d] = x.begin()[cells[c].position];
          }
        exchange.update(velocity);

        // The new sets: a sticking face whose traction exceeds the bound
        // slips; a slipping face whose slip rate fell below 2 delta sticks
        // (its stiff traction is then within the bound). The passes end when
        // the sets stay and the slip rates have settled.
        unsigned int changed = 0;
        double       ratio = 0, rate_change = 0;
        auto         update = [&](const double b,
                          const double d,
                          const double r,
                          char        &slip,
                          double      &rate,
                          const bool   counts) {
          const double t = coefficient(b, d, slip, rate) * d * r;
          ratio          = std::max(ratio, t / b);
          const bool now = slip ? r > 2 * delta : t > b;
          if (slip && now)
            rate_change = std::max(rate_change,
                                   std::abs(r - rate) / std::max(r, 2 * delta));
          changed += counts && now != static_cast<bool>(slip);
          slip = now;
          rate = r;
        };
        for (unsigned int i = 0; i < nf; ++i)
          if (bound[i] > 0)
            {
              const auto &f = geometry.interior_faces[i];
              update(bound[i],
                     f.distance,
                     (velocity[f.b] - velocity[f.a]).norm() / f.distance,
                     face_slip[i],
                     face_rate[i],
                     cells[f.a].owned || cells[f.b].owned);
            }
        for (unsigned int j = 0; j < nb; ++j)
          if (wall_bound[j] > 0)
            {
              const auto &f = geometry.boundary_faces[j];
              update(wall_bound[j],
                     f.distance,
                     wall_slip_velocity(j).norm() / f.distance,
                     wall_slip[j],
                     wall_rate[j],
                     true);
            }
        result.stress_ratio = Utilities::MPI::max(ratio, comm);
        if (Utilities::MPI::sum(changed, comm) == 0 &&
            Utilities::MPI::max(rate_change, comm) <= slip_tolerance)
          break;
      }
    result.linear_iterations =
      Utilities::MPI::max(result.linear_iterations, comm);
    result.wall_time = Utilities::MPI::max(clock.wall_time(), comm);
    return result;
  }

  template class FrictionSolver<2>;
  template class FrictionSolver<3>;
} // namespace Sable
