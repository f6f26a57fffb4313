#include <deal.II/base/mpi.h>
#include <deal.II/base/timer.h>
#include <deal.II/lac/solver_cg.h>
#include <deal.II/lac/solver_control.h>

#include <sable/granular/friction_solver.h>
#include <sable/granular/granular_solver.h>

#include <Epetra_MultiVector.h>
#include <Teuchos_ParameterList.hpp>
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
    prm.declare_entry("Stress form",
                      "face",
                      Patterns::Selection("face|strain rate"),
                      "How the bulk friction acts. face: a traction mu p_s "
                      "|f| on every face along the velocity jump across it "
                      "(it also resists compression across a face and rigid "
                      "rotation). strain rate: the stress of a granular "
                      "material, tau = mu p_s D'/|D'| in every cell, from a "
                      "least-squares velocity gradient (no resistance to "
                      "rigid motion or to dilation, which p_s owns), with "
                      "all components coupled in one implicit solve per "
                      "pass.");
    prm.declare_entry("Fit residual factor",
                      "0.5",
                      Patterns::Double(0.),
                      "alpha, strain-rate form only: the cell energy also "
                      "holds alpha times the mean squared residual of the "
                      "least-squares gradient (per distance squared), which "
                      "vanishes on linear velocity fields and damps the "
                      "checkerboard modes that a centred gradient does not "
                      "see.");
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
                      "faces that slip (dim CG solves each, one in the "
                      "strain-rate form, with an AMG hierarchy kept across "
                      "passes and steps while the solved rows stay); the "
                      "passes stop when the set no longer changes "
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
    form             = prm.get("Stress form") == "face" ? StressForm::face :
                                                          StressForm::strain_rate;
    alpha            = prm.get_double("Fit residual factor");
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
      s << (form == StressForm::face ? ", face form" : ", strain-rate form")
        << ", implicit, delta = " << delta << " 1/s";
    return s.str();
  }

  template <int dim>
  void
  FrictionSolver<dim>::reinit(const FiniteVolumeGeometry<dim> &geometry)
  {
    if (!active())
      return;
    if (form == StressForm::face)
      {
        geometry.make_sparsity(sparsity);
        matrix.reinit(sparsity);
        entries = geometry.locate_entries(matrix);
      }
    else
      {
        strain_rate.reinit(geometry);
        matrix.reinit(strain_rate.sparsity);
      }
    clear_cache();
    cell_slip.clear();
    cell_rate.clear();
    face_slip.clear();
    wall_slip.clear();
    face_rate.clear();
    wall_rate.clear();
  }

  template <int dim>
  bool
  FrictionSolver<dim>::has_wall_friction(
    const typename FiniteVolumeGeometry<dim>::BoundaryFace &f) const
  {
    return f.kind == BoundaryKind::wall &&
           (bc->no_slip(f.id) ? bulk : bc->wall_friction(f.id) > 0);
  }

  template <int dim>
  void
  FrictionSolver<dim>::store_rates(
    const FiniteVolumeGeometry<dim>  &geometry,
    std::vector<std::vector<double>> &fields) const
  {
    const auto n = geometry.cells.size();
    fields.assign(n_rate_fields, std::vector<double>(n, 0.));
    if (form == StressForm::strain_rate && cell_rate.size() == n)
      for (unsigned int d = 0; d < dim; ++d)
        fields[d] = cell_rate;
    if (form == StressForm::face &&
        face_rate.size() == geometry.interior_faces.size())
      for (unsigned int c = 0; c < n; ++c)
        {
          // The mean over the cell's faces of each axis: a shear layer
          // slips on the faces along it and sticks on the others.
          double       sum[dim + 1]   = {};
          unsigned int count[dim + 1] = {};
          for (unsigned int k = geometry.cell_face_start[c];
               k < geometry.cell_face_start[c + 1];
               ++k)
            {
              const unsigned int i    = geometry.cell_faces[k];
              const auto        &f    = geometry.interior_faces[i];
              const unsigned int axis = c == f.a ? f.axis_a : f.axis_b;
              sum[axis] += face_rate[i];
              ++count[axis];
              sum[dim] += face_rate[i];
              ++count[dim];
            }
          // (An axis without interior faces takes the mean of all, so
          // that it does not dilute its parent's when the cell coarsens.)
          for (unsigned int d = 0; d < dim; ++d)
            fields[d][c] = count[d] > 0   ? sum[d] / count[d] :
                           count[dim] > 0 ? sum[dim] / count[dim] :
                                            0.;
        }
    if (wall_rate.size() == geometry.boundary_faces.size())
      for (unsigned int c = 0; c < n; ++c)
        {
          double       sum[dim]   = {};
          unsigned int count[dim] = {};
          for (unsigned int k = geometry.cell_bface_start[c];
               k < geometry.cell_bface_start[c + 1];
               ++k)
            {
              const unsigned int j = geometry.cell_bfaces[k];
              const auto        &f = geometry.boundary_faces[j];
              if (!has_wall_friction(f))
                continue;
              sum[f.face_no / 2] += wall_rate[j];
              ++count[f.face_no / 2];
            }
          for (unsigned int d = 0; d < dim; ++d)
            if (count[d] > 0)
              {
                fields[dim + d][c]     = sum[d] / count[d];
                fields[2 * dim + d][c] = 1.;
              }
        }
  }

  template <int dim>
  void
  FrictionSolver<dim>::restore_rates(
    const FiniteVolumeGeometry<dim>        &geometry,
    const std::vector<std::vector<double>> &fields)
  {
    if (!active())
      return;
    const auto n = geometry.cells.size();
    AssertThrow(fields.size() == n_rate_fields &&
                  std::all_of(fields.begin(),
                              fields.end(),
                              [n](const auto &x) { return x.size() == n; }),
                ExcMessage("FrictionSolver::restore_rates: the fields are "
                           "not on the current mesh."));
    if (form == StressForm::strain_rate)
      {
        cell_rate = fields[0];
        cell_slip.resize(n);
        for (unsigned int c = 0; c < n; ++c)
          cell_slip[c] = cell_rate[c] > 2 * delta;
      }
    else
      {
        const auto nf = geometry.interior_faces.size();
        face_rate.resize(nf);
        face_slip.resize(nf);
        for (unsigned int i = 0; i < nf; ++i)
          {
            const auto &f = geometry.interior_faces[i];
            face_rate[i]  = (fields[f.axis_a][f.a] + fields[f.axis_b][f.b]) / 2;
            face_slip[i]  = face_rate[i] > 2 * delta;
          }
      }
    // The wall rate over its weight: a coarsened cell's field is the
    // volume mean of its children's, which holds zeros for the children
    // away from the wall, and so does the weight.
    const auto nb = geometry.boundary_faces.size();
    wall_rate.resize(nb);
    wall_slip.resize(nb);
    for (unsigned int j = 0; j < nb; ++j)
      {
        const auto        &f      = geometry.boundary_faces[j];
        const unsigned int d      = f.face_no / 2;
        const double       weight = fields[2 * dim + d][f.a];
        wall_rate[j] = weight > 0 ? fields[dim + d][f.a] / weight : 0.;
        wall_slip[j] = wall_rate[j] > 2 * delta;
      }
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
  void
  FrictionSolver<dim>::PassChange::update(const double r,
                                          char        &slip,
                                          double      &rate,
                                          const bool   counts)
  {
    ratio = std::max(ratio, r / (slip ? std::max(rate, 2 * delta) : 2 * delta));
    const bool now = r > 2 * delta;
    if (slip && now)
      rate_change =
        std::max(rate_change, std::abs(r - rate) / std::max(r, 2 * delta));
    changed += counts && now != static_cast<bool>(slip);
    slip = now;
    rate = r;
  }


  template <int dim>
  void
  FrictionSolver<dim>::PassChange::update_viscosity(const double r,
                                                    char        &slip,
                                                    double      &rate)
  {
    const double lagged = slip ? std::max(rate, 2 * delta) : 2 * delta;
    const double now    = std::max(r, 2 * delta);
    ratio               = std::max(ratio, r / lagged);
    rate_change         = std::max(rate_change, std::abs(now - lagged) / now);
    slip                = r > 2 * delta;
    rate                = r;
  }


  template <int dim>
  Tensor<1, dim>
  FrictionSolver<dim>::wall_slip_velocity(
    const FiniteVolumeGeometry<dim>   &geometry,
    const unsigned int                 j,
    const std::vector<Tensor<1, dim>> &velocity) const
  {
    const auto          &f = geometry.boundary_faces[j];
    const Tensor<1, dim> rel =
      velocity[f.a] - bc->wall_velocity(f.id, f.center);
    return rel - (rel * f.normal) * f.normal;
  }


  template <int dim>
  std::vector<double>
  FrictionSolver<dim>::wall_bounds(
    const FiniteVolumeGeometry<dim>   &geometry,
    const std::vector<double>         &phi,
    const std::vector<double>         &pressure,
    const std::vector<Tensor<1, dim>> &velocity) const
  {
    const double rho     = run.grain_density;
    const double holding = GranularSolver<dim>::holding_fraction * run.phi_max;
    const auto   nb      = geometry.boundary_faces.size();
    std::vector<double> bound(nb, 0.);
    // The wall pressure: p_s extrapolated from the centroid with the
    // normal balance of a wall (no normal acceleration there),
    // dp/dn = rho_s phi_s g.n.
    const Tensor<1, dim> gravity = buoyant_gravity<dim>(run);
    for (unsigned int j = 0; j < nb; ++j)
      {
        const auto &f = geometry.boundary_faces[j];
        if (!has_wall_friction(f) || phi[f.a] <= holding)
          continue;
        // A cell that bears no load at its centroid (a layer of grains one
        // cell deep on a floor, the tongue of a spreading pile) still
        // presses on the floor with its whole weight: its content, packed
        // against the wall, is phi_s / phi_max of the cell deep there, and
        // the centroid extrapolation alone would give half of it.
        const double g_n = gravity * f.direction;
        const double p_wall =
          std::max({0.,
                    pressure[f.a] + rho * phi[f.a] * f.distance * g_n,
                    rho * phi[f.a] * 2. * f.distance * g_n});
        if (p_wall <= 0)
          continue;
        // A Coulomb wall with mu_w, or a rough (no-slip) wall where the
        // material next to it shears with the bulk friction.
        const double mu =
          bc->no_slip(f.id) ?
            model->coefficient(
              wall_slip_velocity(geometry, j, velocity).norm() / f.distance,
              p_wall,
              rho,
              run.grain_diameter) :
            bc->wall_friction(f.id);
        bound[j] = mu * p_wall * f.area;
      }
    return bound;
  }


  template <int dim>
  bool
  FrictionSolver<dim>::settled(const FiniteVolumeGeometry<dim>   &geometry,
                               const std::vector<double>         &wall_bound,
                               const std::vector<Tensor<1, dim>> &velocity,
                               PassChange                        &change,
                               FrictionResult                    &result)
  {
    for (unsigned int j = 0; j < geometry.boundary_faces.size(); ++j)
      if (wall_bound[j] > 0)
        change.update(wall_slip_velocity(geometry, j, velocity).norm() /
                        geometry.boundary_faces[j].distance,
                      wall_slip[j],
                      wall_rate[j],
                      true);
    const MPI_Comm comm = geometry.communicator;
    result.stress_ratio = Utilities::MPI::max(change.ratio, comm);
    return Utilities::MPI::sum(change.changed, comm) == 0 &&
           Utilities::MPI::max(change.rate_change, comm) <= slip_tolerance;
  }


  template <int dim>
  void
  FrictionSolver<dim>::build_amg(
    const std::vector<TrilinosWrappers::MPI::Vector> *centroid)
  {
    // The old hierarchy refers to the old copy: it goes first. (A hang of
    // ML's set-up on 2 ranks in tests/checkpoint/collapse_restart.prm, at
    // step 97, is why the copy is always fresh.)
    amg.reset();
    amg_built_for        = system.builds();
    amg_fresh_iterations = 0;
    amg_stale            = false;
    copy_for_preconditioner(system.matrix(), amg_matrix);
    amg = std::make_unique<TrilinosWrappers::PreconditionAMG>();
    TrilinosWrappers::PreconditionAMG::AdditionalData data;
    data.elliptic = true;
    // The stick coefficients are 1e3-1e5 times the mass terms: a
    // high-contrast operator, whose weak couplings ML's default
    // threshold (1e-4) aggregates across. At 0.05 (0.01-0.2 alike)
    // the column collapse at 8192 cells needs 2.7x fewer CG
    // iterations (14852 against 40842 in 30 steps).
    data.aggregation_threshold = 0.05;
    if (!centroid)
      {
        amg->initialize(amg_matrix, data);
        return;
      }
    // The vector operator: ML aggregates whole cells (dim rows) and
    // interpolates the motions that cost no friction, the translations,
    // rotations and the dilation about the origin, exactly.
    Teuchos::ParameterList              list;
    std::unique_ptr<Epetra_MultiVector> unused;
    data.set_parameters(list, unused, amg_matrix);
    const Epetra_Map  &rows    = amg_matrix.trilinos_matrix().RowMap();
    const int          n_modes = dim == 2 ? 4 : 7;
    Epetra_MultiVector modes(rows, n_modes);
    for (int j = 0; j < rows.NumMyElements(); ++j)
      {
        const unsigned int p = rows.GID(j) % dim;
        Tensor<1, dim>     x;
        for (unsigned int d = 0; d < dim; ++d)
          x[d] = (*centroid)[d].trilinos_vector()[0][j];
        modes[p][j] = 1.;
        // Rotations: e_a x x about each axis (one in 2D).
        if (dim == 2)
          modes[2][j] = p == 0 ? -x[1] : x[0];
        else
          for (unsigned int a = 0; a < 3; ++a)
            {
              const unsigned int b = (a + 1) % 3, c = (a + 2) % 3;
              modes[3 + a][j] = p == b ? -x[c] : p == c ? x[b] : 0.;
            }
        modes[n_modes - 1][j] = x[p];
      }
    list.set("PDE equations", dim);
    list.set("null space: type", "pre-computed");
    list.set("null space: dimension", n_modes);
    list.set("null space: vectors", modes.Values());
    amg->initialize(amg_matrix, list);
  }


  template <int dim>
  void
  FrictionSolver<dim>::update_rows(const TrilinosWrappers::MPI::Vector &coupled)
  {
    // New rows also when the hierarchy goes anyway (the set may have shrunk
    // far inside the old one); after a solve that did not settle, without
    // the layer: the next solve starts afresh too, and the layer would only
    // cost.
    if (rows.size() != coupled.size() ||
        !rows.trilinos_partitioner().SameAs(coupled.trilinos_partitioner()) ||
        !amg || amg_stale || !contains(rows, coupled))
      rows = capped ? coupled : neighbourhood(matrix, coupled, true);
  }


  template <int dim>
  unsigned int
  FrictionSolver<dim>::solve(
    TrilinosWrappers::MPI::Vector                    &x,
    const TrilinosWrappers::MPI::Vector              &rhs,
    bool                                             &fresh,
    const std::vector<TrilinosWrappers::MPI::Vector> *centroid)
  {
    // (The restricted vectors are kept while the system keeps its maps.)
    if (xs.size() == 0 || vectors_of != system.builds())
      {
        xs         = system.vector();
        bs         = system.vector();
        vectors_of = system.builds();
      }
    system.restrict(x, xs);
    system.restrict(rhs, bs);
    const TrilinosWrappers::MPI::Vector     start(xs);
    SolverControl                           control(1000,
                          std::max(linear_tolerance * bs.l2_norm(), 1e-300));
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
                        ExcMessage("The friction solve did not converge: CG "
                                   "residual " +
                                   std::to_string(e.last_residual) + " after " +
                                   std::to_string(e.last_step) +
                                   " iterations. The run stops."));
            xs = start;
            build_amg(centroid);
            fresh = true;
          }
      }
    system.extend(xs, x);
    // (The face form's dim solves of a pass all count as fresh: the most of
    // them is the measure.)
    if (fresh)
      amg_fresh_iterations =
        std::max(amg_fresh_iterations, control.last_step());
    step_iterations += control.last_step();
    ++step_solves;
    return control.last_step();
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
    const MPI_Comm comm = geometry.communicator;
    // Which faces slip is the warm start of the next step while the mesh
    // stays.
    const auto nb = geometry.boundary_faces.size();
    if (wall_slip.size() != nb)
      {
        wall_slip.assign(nb, 0);
        wall_rate.assign(nb, 0.);
      }
    const std::vector<double> wall_bound =
      wall_bounds(geometry, phi, pressure, velocity);
    // A new hierarchy after a friction solve whose passes did not settle
    // (the viscosities still move far: the kept one costs more CG
    // iterations than a set-up) or whose CG solves were slow. Never within
    // a solve but when CG fails: on a small system the set-up is a sparse
    // factorisation, dearer than many iterations (doc/performance.md).
    if (capped ||
        step_iterations > step_solves * (2 * amg_fresh_iterations + 10))
      amg_stale = true;
    step_iterations = step_solves = 0;
    settled_passes                = false;
    if (form == StressForm::face)
      apply_faces(geometry,
                  exchange,
                  phi,
                  pressure,
                  distance,
                  wall_bound,
                  dt,
                  velocity,
                  result);
    else
      apply_cells(
        geometry, exchange, phi, pressure, wall_bound, dt, velocity, result);
    capped = !settled_passes;
    result.linear_iterations =
      Utilities::MPI::max(result.linear_iterations, comm);
    result.wall_time = Utilities::MPI::max(clock.wall_time(), comm);
    return result;
  }


  template <int dim>
  void
  FrictionSolver<dim>::apply_faces(const FiniteVolumeGeometry<dim> &geometry,
                                   GhostExchange<dim>              &exchange,
                                   const std::vector<double>       &phi,
                                   const std::vector<double>       &pressure,
                                   const std::vector<double>       &distance,
                                   const std::vector<double>       &wall_bound,
                                   const double                     dt,
                                   std::vector<Tensor<1, dim>>     &velocity,
                                   FrictionResult                  &result)
  {
    const auto    &cells = geometry.cells;
    const auto     n     = cells.size();
    const auto     nf    = geometry.interior_faces.size();
    const auto     nb    = geometry.boundary_faces.size();
    const double   rho   = run.grain_density;
    const double   empty = GranularSolver<dim>::empty_fraction * run.phi_max;
    const MPI_Comm comm  = geometry.communicator;
    if (face_slip.size() != nf)
      {
        face_slip.assign(nf, 0);
        face_rate.assign(nf, 0.);
      }

    // The bound |t| <= mu p_f |f| of every interior face, relating its
    // traction to the rate r = |v_b - v_a| / d (twice |D'| in simple
    // shear).
    std::vector<double> bound(nf, 0.);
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
    // The implicit coefficient c of a face, traction = c (relative
    // velocity): sticking, c = bound / (2 delta d), stiff, so the face creeps
    // at a rate below 2 delta; slipping, c = bound / |relative velocity of
    // the last pass|, so that the traction is the bound at that slip and,
    // being implicit, can slow the slip but never reverse it.
    auto coefficient =
      [&](const double b, const double d, const bool slip, const double rate) {
        return b / (d * lagged_rate(slip, rate));
      };

    // Only the cells that a face or wall with friction touches are solved
    // for (with a padding layer, update_rows()): the others keep v*
    // (their row is their mass alone), and the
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
    // (coupled is fixed for the passes, and so are the rows.)
    update_rows(coupled);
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
            entries.couple(i, T);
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
        // (The rows not coupled get b = 0: as padding rows of the system
        // they then neither enter CG's tolerance, |b|, nor need iterations.
        // Only owned rows are written: nothing to send, no compress.)
        for (unsigned int c = 0; c < n; ++c)
          if (cells[c].owned)
            {
              *entries.diagonal[c] = diag[c];
              const bool solved    = coupled.begin()[cells[c].position] > 0.5;
              for (unsigned int d = 0; d < dim; ++d)
                rhs[d].begin()[cells[c].position] = solved ? force[c][d] : 0.;
            }
        for (unsigned int d = 0; d < dim; ++d)
          rhs[d].compress(VectorOperation::insert);
        system.reinit(matrix, rows, coupled);
        if (system.size() == 0)
          {
            settled_passes = true;
            break;
          }

        // A hierarchy preconditions the later passes and steps (the
        // matrices differ in the coefficients of the faces that changed
        // state or rate) while the rows stay; it is rebuilt when CG with it
        // fails, and at the start of a step after a capped or slow one
        // (apply()).
        bool fresh = needs_amg();
        if (fresh)
          build_amg();
        for (unsigned int d = 0; d < dim; ++d)
          {
            for (unsigned int c = 0; c < n; ++c)
              if (cells[c].owned)
                x.begin()[cells[c].position] =
                  coupled.begin()[cells[c].position] > 0.5 ? velocity[c][d] :
                                                             0.;
            x.compress(VectorOperation::insert);
            result.linear_iterations += solve(x, rhs[d], fresh);
            // (The padding rows solve m v = 0, to CG's tolerance: the cells
            // not coupled keep v*.)
            for (unsigned int c = 0; c < n; ++c)
              if (cells[c].owned)
                velocity[c][d] = coupled.begin()[cells[c].position] > 0.5 ?
                                   x.begin()[cells[c].position] :
                                   v_star[c][d];
          }
        exchange.update(velocity);

        // The new sets: a sticking face whose traction exceeds the bound
        // slips; a slipping face whose slip rate fell below 2 delta sticks
        // (its stiff traction is then within the bound). The passes end when
        // the sets stay and the slip rates have settled.
        PassChange change{delta};
        for (unsigned int i = 0; i < nf; ++i)
          if (bound[i] > 0)
            {
              const auto &f = geometry.interior_faces[i];
              change.update((velocity[f.b] - velocity[f.a]).norm() / f.distance,
                            face_slip[i],
                            face_rate[i],
                            cells[f.a].owned || cells[f.b].owned);
            }
        if (settled(geometry, wall_bound, velocity, change, result))
          {
            settled_passes = true;
            break;
          }
      }
  }


  template <int dim>
  void
  FrictionSolver<dim>::apply_cells(const FiniteVolumeGeometry<dim> &geometry,
                                   GhostExchange<dim>              &exchange,
                                   const std::vector<double>       &phi,
                                   const std::vector<double>       &pressure,
                                   const std::vector<double>       &wall_bound,
                                   const double                     dt,
                                   std::vector<Tensor<1, dim>>     &velocity,
                                   FrictionResult                  &result)
  {
    using Operator       = StrainRateOperator<dim>;
    const auto  &cells   = geometry.cells;
    const auto   n       = cells.size();
    const auto   nb      = geometry.boundary_faces.size();
    const double rho     = run.grain_density;
    const double empty   = GranularSolver<dim>::empty_fraction * run.phi_max;
    const double holding = GranularSolver<dim>::holding_fraction * run.phi_max;
    const MPI_Comm comm  = geometry.communicator;
    if (cell_slip.size() != n)
      {
        cell_slip.assign(n, 0);
        cell_rate.assign(n, 0.);
      }

    // The gradient of a cell reads the neighbours that carry grains; an
    // empty neighbour's velocity means nothing and it is not dragged along.
    std::vector<char> member(n, 0);
    for (unsigned int c = 0; c < n; ++c)
      member[c] = phi[c] > holding;
    strain_rate.update_stencils(geometry, member);

    // The bound mu p_s of every loaded cell, mu at its rate (|tau| =
    // sqrt(tau : tau / 2) <= mu p_s, a rate sqrt(2 D' : D')).
    std::vector<double> bound(n, 0.);
    for (unsigned int c = 0; c < n && bulk; ++c)
      if (cells[c].owned && pressure[c] > 0 && strain_rate.has_gradient(c))
        {
          const Tensor<2, dim> D =
            strain_rate.deviatoric_strain_rate(c, velocity);
          bound[c] = model->coefficient(std::sqrt(2 * scalar_product(D, D)),
                                        pressure[c],
                                        rho,
                                        run.grain_diameter) *
                     pressure[c];
        }

    // The local matrices of the loaded cells and their places in the
    // matrix, for all passes.
    {
      std::vector<char> loaded(n, 0);
      for (unsigned int c = 0; c < n; ++c)
        loaded[c] = bound[c] > 0;
      strain_rate.prepare_assembly(geometry, alpha, matrix, loaded);
    }

    // The rows solved for: the stencils of the loaded cells (also ghost
    // members, marked by this rank for their owner) and the cells at a
    // wall with friction (and a padding layer, update_rows()); the
    // others keep v*.
    TrilinosWrappers::MPI::Vector x(strain_rate.owned, comm),
      rhs(strain_rate.owned, comm), coupled(strain_rate.owned, comm);
    {
      TrilinosWrappers::MPI::Vector marks;
      marks.reinit(strain_rate.owned, strain_rate.relevant, comm, true);
      std::vector<types::global_dof_index> rows;
      auto                                 mark = [&](const unsigned int c) {
        for (unsigned int d = 0; d < dim; ++d)
          rows.push_back(Operator::row(cells[c].dof, d));
      };
      for (unsigned int c = 0; c < n; ++c)
        if (bound[c] > 0)
          for (const unsigned int k : strain_rate.stencil(c))
            mark(k);
      for (unsigned int j = 0; j < nb; ++j)
        if (wall_bound[j] > 0)
          mark(geometry.boundary_faces[j].a);
      marks.add(rows, std::vector<double>(rows.size(), 1.));
      marks.compress(VectorOperation::add);
      for (unsigned int c = 0; c < n; ++c)
        if (cells[c].owned)
          for (unsigned int d = 0; d < dim; ++d)
            coupled.begin()[dim * cells[c].position + d] =
              marks.begin()[dim * cells[c].position + d] > 0.5 ? 1. : 0.;
      coupled.compress(VectorOperation::insert);
    }
    // (coupled is fixed for the passes, and so are the rows.)
    update_rows(coupled);
    const std::vector<Tensor<1, dim>> v_star(velocity);
    // The centroids of the solved rows, for the AMG's rigid motions.
    std::vector<TrilinosWrappers::MPI::Vector> centroid;
    unsigned int centroid_of = numbers::invalid_unsigned_int;

    for (unsigned int pass = 0; pass < max_passes; ++pass)
      {
        ++result.passes;
        matrix = 0;
        for (unsigned int c = 0; c < n; ++c)
          if (cells[c].owned)
            {
              const double m =
                rho * std::max(phi[c], empty) * cells[c].volume / dt;
              for (unsigned int d = 0; d < dim; ++d)
                {
                  const auto r = Operator::row(cells[c].dof, d);
                  matrix.add(r, r, m);
                  // (b = 0 on the rows not coupled, as in the face form.)
                  const unsigned int k = dim * cells[c].position + d;
                  rhs.begin()[k] =
                    coupled.begin()[k] > 0.5 ? m * v_star[c][d] : 0.;
                }
              // Kacanov: the viscosity of the last pass's rate, so that
              // the stress is mu p_s along the new strain rate where the
              // cell slips, and stiff (rate below 2 delta) where it sticks.
              if (bound[c] > 0)
                strain_rate.add_prepared_cell(c,
                                              bound[c] /
                                                lagged_rate(cell_slip[c],
                                                            cell_rate[c]),
                                              matrix);
            }
        // Walls: k (I - n n) on the tangential slip, exactly (the
        // projection owns the normal velocity).
        for (unsigned int j = 0; j < nb; ++j)
          {
            if (wall_bound[j] <= 0)
              continue;
            const auto  &f = geometry.boundary_faces[j];
            const double k =
              wall_bound[j] /
              (f.distance * lagged_rate(wall_slip[j], wall_rate[j]));
            const Tensor<1, dim> vw = bc->wall_velocity(f.id, f.center);
            for (unsigned int p = 0; p < dim; ++p)
              {
                const auto r = Operator::row(cells[f.a].dof, p);
                for (unsigned int q = 0; q < dim; ++q)
                  matrix.add(r,
                             Operator::row(cells[f.a].dof, q),
                             k * ((p == q) - f.normal[p] * f.normal[q]));
                rhs.begin()[dim * cells[f.a].position + p] +=
                  k * (vw[p] - (vw * f.normal) * f.normal[p]);
              }
          }
        matrix.compress(VectorOperation::add);
        rhs.compress(VectorOperation::insert);
        system.reinit(matrix, rows, coupled, dim);
        if (system.size() == 0)
          {
            settled_passes = true;
            break;
          }

        // The centroids on the system's rows (they also serve a rebuild in
        // solve() when CG fails).
        if (centroid_of != system.builds())
          {
            centroid_of = system.builds();
            centroid.assign(dim, system.vector());
            for (unsigned int d = 0; d < dim; ++d)
              {
                for (unsigned int c = 0; c < n; ++c)
                  if (cells[c].owned)
                    for (unsigned int p = 0; p < dim; ++p)
                      x.begin()[dim * cells[c].position + p] =
                        cells[c].centroid[d];
                x.compress(VectorOperation::insert);
                system.restrict(x, centroid[d]);
              }
          }
        bool fresh = needs_amg();
        if (fresh)
          build_amg(&centroid);
        for (unsigned int c = 0; c < n; ++c)
          if (cells[c].owned)
            for (unsigned int d = 0; d < dim; ++d)
              {
                const unsigned int k = dim * cells[c].position + d;
                x.begin()[k] = coupled.begin()[k] > 0.5 ? velocity[c][d] : 0.;
              }
        x.compress(VectorOperation::insert);
        result.linear_iterations += solve(x, rhs, fresh, &centroid);
        // (The padding rows solve m v = 0, to CG's tolerance: the cells not
        // coupled keep v*.)
        for (unsigned int c = 0; c < n; ++c)
          if (cells[c].owned)
            for (unsigned int d = 0; d < dim; ++d)
              {
                const unsigned int k = dim * cells[c].position + d;
                velocity[c][d] =
                  coupled.begin()[k] > 0.5 ? x.begin()[k] : v_star[c][d];
              }
        exchange.update(velocity);

        PassChange change{delta};
        for (unsigned int c = 0; c < n; ++c)
          if (bound[c] > 0)
            {
              const Tensor<2, dim> D =
                strain_rate.deviatoric_strain_rate(c, velocity);
              change.update_viscosity(std::sqrt(2 * scalar_product(D, D)),
                                      cell_slip[c],
                                      cell_rate[c]);
            }
        if (settled(geometry, wall_bound, velocity, change, result))
          {
            settled_passes = true;
            break;
          }
      }
  }

  template class FrictionSolver<2>;
  template class FrictionSolver<3>;
} // namespace Sable
