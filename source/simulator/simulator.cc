#include <deal.II/base/mpi.h>
#include <deal.II/base/quadrature_lib.h>
#include <deal.II/base/utilities.h>
#include <deal.II/dofs/dof_renumbering.h>
#include <deal.II/fe/fe_values.h>

#include <sable/simulator/simulator.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <limits>
#include <sstream>

namespace Sable
{
  using namespace dealii;

  template <int dim>
  void
  Simulator<dim>::declare_parameters(ParameterHandler &prm)
  {
    RunParameters::declare_parameters(prm);
    {
      using Registry = PluginRegistry<Geometry<2>>;
      prm.enter_subsection("Geometry");
      prm.declare_entry("Model name",
                        "box",
                        Patterns::Selection(Registry::names()),
                        "The domain:" + Registry::descriptions());
      Registry::declare_all(prm);
      prm.leave_subsection();
    }
    BoundaryConditions<2>::declare_parameters(prm);
    InitialConditionParameters::declare_parameters(prm);
    SolidPressureParameters::declare_parameters(prm);
    GranularSolver<2>::declare_parameters(prm);
    FrictionSolver<2>::declare_parameters(prm);
    FluidSolver<2>::declare_parameters(prm);
    Interphase<2>::declare_parameters(prm);
    declare_turbulence_parameters(prm);
    AdaptiveRefinement<2>::declare_parameters(prm);
    declare_postprocessor_parameters(prm);
    CheckpointParameters::declare_parameters(prm);
  }

  template <int dim>
  Simulator<dim>::Simulator(ParameterHandler &prm, const MPI_Comm comm)
    : comm(comm)
    , pcout(std::cout, Utilities::MPI::this_mpi_process(comm) == 0)
    // Only the vertex level balance, which p4est enforces globally: deal.II's
    // island smoothing acts on each rank's part alone and made the adapted
    // mesh depend on the partition (volume_amr: 474 or 477 cells at its first
    // adaptation on 2 ranks, by the partition weights).
    , triangulation(comm,
                    Triangulation<dim>::limit_level_difference_at_vertices)
    , fe(0)
    , dof_handler(triangulation)
    , timer(comm, pcout, TimerOutput::never, TimerOutput::wall_times)
  {
    run_parameters.parse_parameters(prm, dim);

    prm.enter_subsection("Geometry");
    {
      const std::string name = prm.get("Model name");
      geometry               = PluginRegistry<Geometry<dim>>::create(name);
      prm.enter_subsection(
        PluginRegistry<Geometry<dim>>::subsection_name(name));
      geometry->parse_parameters(prm);
      prm.leave_subsection();
    }
    prm.leave_subsection();
    boundary_conditions.parse_parameters(prm);

    prm.enter_subsection("Initial condition");
    {
      const std::string name = prm.get("Model name");
      initial_condition = PluginRegistry<InitialCondition<dim>>::create(name);
      prm.enter_subsection(
        PluginRegistry<InitialCondition<dim>>::subsection_name(name));
      initial_condition->parse_parameters(prm);
      prm.leave_subsection();
      // Empty: at rest, in any dimension.
      auto v = Utilities::split_string_list(prm.get("Initial velocity"));
      if (v.empty())
        v.assign(dim, "0");
      AssertThrow(v.size() >= dim,
                  ExcMessage("Initial condition/Initial velocity needs " +
                             std::to_string(dim) + " components."));
      for (unsigned int d = 0; d < dim; ++d)
        initial_velocity[d] = Utilities::string_to_double(v[d]);
      samples = prm.get_integer("Samples per direction");
    }
    prm.leave_subsection();

    prm.enter_subsection("Solid pressure");
    qp_parameters.solver_name   = prm.get("Solver name");
    qp_parameters.tolerance     = prm.get_double("Tolerance");
    qp_parameters.fallback_name = prm.get("Fallback solver");
    prm.leave_subsection();
    qp_solver =
      create_solid_pressure_solver<dim>(prm, qp_parameters.solver_name);
    if (qp_parameters.fallback_name != "none" &&
        qp_parameters.fallback_name != qp_parameters.solver_name)
      qp_fallback =
        create_solid_pressure_solver<dim>(prm, qp_parameters.fallback_name);

    refinement.parse_parameters(prm);
    if (refinement.grain_cell_weight > 1)
      refinement.attach_partition_weights(triangulation);
    checkpoint_parameters.parse_parameters(prm);
    checkpoints =
      std::make_unique<CheckpointDirectory>(run_parameters.output_directory,
                                            comm);

    prm.enter_subsection("Postprocess");
    for (const auto &name :
         Utilities::split_string_list(prm.get("List of postprocessors")))
      {
        postprocessors.push_back(
          PluginRegistry<Postprocessor<dim>>::create(name));
        postprocessor_names.push_back(name);
        prm.enter_subsection(
          PluginRegistry<Postprocessor<dim>>::subsection_name(name));
        postprocessors.back()->parse_parameters(prm);
        prm.leave_subsection();
      }
    prm.leave_subsection();

    granular.initialize(run_parameters, boundary_conditions);
    granular.parse_parameters(prm);
    friction.parse_parameters(prm, run_parameters, boundary_conditions);
    granular.set_friction(&friction);
    fluid.parse_parameters(prm, run_parameters);
    interphase.parse_parameters(prm, run_parameters);
    turbulence = create_turbulence_model<dim>(prm, run_parameters);
    turbulent  = fluid.enabled() && turbulence->wall_law() != nullptr;
    if (fluid.enabled())
      fluid.set_wall_law(turbulence->wall_law());
    if (fluid.enabled())
      granular.set_forcing(&forcing);
    for (const unsigned int id : boundary_conditions.inflow_boundaries())
      inflow_ids += (inflow_ids.empty() ? "" : ", ") + std::to_string(id);
    output.initialize(run_parameters);
    double gn = 0;
    for (const double g : run_parameters.gravity)
      gn += g * g;
    p_ref = run_parameters.phi_max *
            (run_parameters.grain_density - run_parameters.fluid_density) *
            std::max(std::sqrt(gn), 1e-3) * geometry->height();
    qp.p_ref   = p_ref;
    qp.phi_max = run_parameters.phi_max;
  }

  template <int dim>
  void
  Simulator<dim>::rebuild()
  {
    dof_handler.distribute_dofs(fe);
    // The DoFs in the order of the tree, independent of the refinement
    // history (see FiniteVolumeGeometry::reinit).
    DoFRenumbering::hierarchical(dof_handler);
    fv.reinit(dof_handler, boundary_conditions);
    exchange.reinit(fv, comm);
    qp.reinit(dof_handler, fv);
    friction.reinit(fv);
    pressure_vector.reinit(fv.owned_dofs, comm);
    state.resize(fv.cells.size());
    // The fluid's forces follow once the fields are on the new mesh
    // (refresh_forcing(), by every caller).
    if (fluid.enabled())
      {
        fluid.setup(triangulation, boundary_conditions);
        fluid.finish_mesh_change();
      }
  }

  template <int dim>
  void
  Simulator<dim>::refresh_forcing()
  {
    if (!fluid.enabled())
      return;
    interphase.update_fluid(fluid);
    interphase.granular_forcing(fv, state, forcing);
    interphase.fluid_data(fv, state, fluid_data);
    turbulence->eddy_viscosity(fv, state, fluid_data.eddy_viscosity);
  }

  template <int dim>
  void
  Simulator<dim>::solve_fluid()
  {
    // The cached fluid averages are those of the current solution: every
    // change of it (a step, a mesh change, a load, a retry) refreshes them.
    interphase.fluid_data(fv, state, fluid_data);
    turbulence->eddy_viscosity(fv, state, fluid_data.eddy_viscosity);
    fluid_result = fluid.solve(state.dt, state.time + state.dt, fluid_data);
    if (!fluid_result.converged)
      throw StepFailure(
        "Fluid: the solve did not converge at step " +
        std::to_string(state.step + 1) + " (t = " + six_digits(state.time) +
        " s, dt = " + six_digits(state.dt) + " s): " + fluid_result.note);
    fluid_iterations_max =
      std::max(fluid_iterations_max, fluid_result.linear_iterations);
    interphase.update_fluid(fluid);
    interphase.granular_forcing(fv, state, forcing);
    if (turbulent)
      {
        // k and epsilon follow the new velocity; their nu_t is the next
        // step's (doc/theory.md).
        fluid.turbulence_input(fv, turbulence_input);
        turbulence_input.cell_velocity = &interphase.fluid_cell_velocity();
        turbulence_result =
          turbulence->advance(state.dt, fv, turbulence_input, state);
        if (!turbulence_result.converged)
          throw StepFailure("Turbulence: at step " +
                            std::to_string(state.step + 1) +
                            " (t = " + six_digits(state.time) +
                            " s): " + turbulence_result.note);
        exchange.update(state.turbulent_energy);
        exchange.update(state.dissipation);
      }
  }

  template <int dim>
  void
  Simulator<dim>::write_output()
  {
    if (fluid.enabled())
      {
        // The turbulence fields as cell data, by active cell index.
        const unsigned int n = triangulation.n_active_cells();
        Vector<double>     k(n), epsilon(n), nu_t(n);
        if (turbulent)
          {
            std::vector<double> viscosity;
            turbulence->eddy_viscosity(fv, state, viscosity);
            for (unsigned int c = 0; c < fv.cells.size(); ++c)
              if (fv.cells[c].owned)
                {
                  const unsigned int a =
                    fv.cells[c].iterator->active_cell_index();
                  k[a]       = state.turbulent_energy[c];
                  epsilon[a] = state.dissipation[c];
                  nu_t[a]    = viscosity[a];
                }
          }
        output.write(dof_handler, fv, state, [&](DataOut<dim> &data_out) {
          fluid.add_output(data_out);
          if (turbulent)
            {
              data_out.add_data_vector(k, "k", DataOut<dim>::type_cell_data);
              data_out.add_data_vector(epsilon,
                                       "epsilon",
                                       DataOut<dim>::type_cell_data);
              data_out.add_data_vector(nu_t,
                                       "nu_t",
                                       DataOut<dim>::type_cell_data);
            }
        });
      }
    else
      output.write(dof_handler, fv, state);
  }

  template <int dim>
  void
  Simulator<dim>::set_initial_condition()
  {
    const QIterated<dim> quadrature(QMidpoint<1>(), samples);
    FEValues<dim>        fe_values(fe,
                            quadrature,
                            update_quadrature_points | update_JxW_values);
    double               worst = 0;
    for (unsigned int c = 0; c < fv.cells.size(); ++c)
      {
        state.pressure[c] = 0;
        if (!fv.cells[c].owned)
          continue;
        fe_values.reinit(fv.cells[c].iterator);
        double sum = 0, volume = 0;
        for (unsigned int q = 0; q < quadrature.size(); ++q)
          {
            sum += fe_values.JxW(q) * initial_condition->solid_fraction(
                                        fe_values.quadrature_point(q));
            volume += fe_values.JxW(q);
          }
        state.phi[c] = std::max(sum / volume, 0.);
        worst        = std::max(worst, state.phi[c]);
        state.velocity[c] =
          state.phi[c] > 0 ? initial_velocity : Tensor<1, dim>();
      }
    worst = Utilities::MPI::max(worst, comm);
    AssertThrow(worst <= run_parameters.phi_max * (1 + 1e-12),
                ExcMessage(
                  "Initial condition: phi_s = " + std::to_string(worst) +
                  " exceeds Material/Maximum packing fraction = " +
                  std::to_string(run_parameters.phi_max) + "."));
    if (fluid.enabled())
      turbulence->set_initial_condition(fv, state);
    update_ghosts();
    refresh_forcing();
  }

  template <int dim>
  void
  Simulator<dim>::update_ghosts()
  {
    exchange.update(state.phi);
    exchange.update(state.velocity);
    exchange.update(state.friction_acceleration);
    exchange.update(state.pressure);
    if (turbulent)
      {
        exchange.update(state.turbulent_energy);
        exchange.update(state.dissipation);
      }
  }

  template <int dim>
  void
  Simulator<dim>::restore_friction_rates(
    std::vector<std::vector<double>> &rates)
  {
    if (!friction.active())
      return;
    // (A face reads both its cells' bulk rates; a wall face only its own,
    // owned cell's.)
    for (unsigned int d = 0; d < dim; ++d)
      exchange.update(rates[d]);
    friction.restore_rates(fv, rates);
  }

  template <int dim>
  QPResult
  Simulator<dim>::solve_solid_pressure()
  {
    for (unsigned int c = 0; c < fv.cells.size(); ++c)
      if (fv.cells[c].owned)
        pressure_vector[fv.cells[c].dof] = state.pressure[c];
    pressure_vector.compress(VectorOperation::insert);
    const TrilinosWrappers::MPI::Vector warm = pressure_vector;

    // sum_K (A p)_K only counts the open faces, so without an open boundary
    // the constraint needs sum_K b_K <= 0: the grains must fit in the
    // domain. When inflow overfills a closed domain, say so.
    {
      bool open_local = false;
      for (const auto &f : fv.boundary_faces)
        open_local = open_local || f.kind == BoundaryKind::open;
      const bool open   = Utilities::MPI::logical_or(open_local, comm);
      double     excess = 0, volume = 0;
      for (unsigned int c = 0; c < fv.cells.size(); ++c)
        if (fv.cells[c].owned)
          {
            excess += pressure_system.rhs[c];
            volume += fv.cells[c].volume;
          }
      excess = Utilities::MPI::sum(excess, comm);
      volume = Utilities::MPI::sum(volume, comm);
      AssertThrow(
        open || excess <= 1e-12 * volume * run_parameters.phi_max,
        ExcMessage(
          "Solid pressure: at step " + std::to_string(state.step + 1) +
          " the closed domain is full: the grains need " +
          std::to_string(excess / volume / run_parameters.phi_max * 100) +
          "% more room than phi_max allows" +
          (inflow_ids.empty() ?
             std::string(".") :
             ", fed through the inflow boundaries " + inflow_ids +
               ". Stop the inflow or open a "
               "boundary.")));
    }

    QPResult result = qp_solver->solve(qp, pressure_vector);
    if (result.residual > qp_parameters.tolerance && qp_fallback)
      {
        pcout << "  Solid pressure: " << qp_parameters.solver_name
              << " ended at residual " << result.residual << " (" << result.note
              << "); trying " << qp_parameters.fallback_name << std::endl;
        pressure_vector      = warm;
        const QPResult first = result;
        result               = qp_fallback->solve(qp, pressure_vector);
        result.add_iterations_of(first);
        result.note = "fallback " + qp_parameters.fallback_name;
      }
    if (result.residual > qp_parameters.tolerance)
      throw StepFailure(
        "Solid pressure: the QP did not converge at step " +
        std::to_string(state.step + 1) + " (t = " + six_digits(state.time) +
        " s, dt = " + six_digits(state.dt) + " s): residual " +
        six_digits(result.residual) + " > tolerance " +
        six_digits(qp_parameters.tolerance) +
        (result.note.empty() ? "" : "; " + result.note) +
        (inflow_ids.empty() ?
           std::string() :
           ". The inflow boundaries " + inflow_ids +
             " may be pushing grains into a closed region that is already "
             "packed, which leaves the QP without a solution"));
    for (unsigned int c = 0; c < fv.cells.size(); ++c)
      if (fv.cells[c].owned)
        state.pressure[c] = pressure_vector[fv.cells[c].dof];
    exchange.update(state.pressure);
    return result;
  }

  template <int dim>
  void
  Simulator<dim>::advance()
  {
    const double previous_volume = stats.last("solid_volume");
    {
      TimerOutput::Scope t(timer, "time step");
      const double       stable = granular.stable_time_step(fv, state, comm);
      const double       left   = run_parameters.end_time - state.time;
      state.dt                  = std::min(stable * dt_factor, left);
      // The last step may be short; any other below the minimum means the
      // flow (or the retries) drove dt to nothing.
      if (state.dt < run_parameters.min_time_step &&
          left > run_parameters.min_time_step)
        throw StepFailure(
          "Time stepping: the time step collapsed to " + six_digits(state.dt) +
            " s < Minimum time step = " +
            six_digits(run_parameters.min_time_step) + " s at step " +
            std::to_string(state.step + 1) + " (t = " + six_digits(state.time) +
            " s; the stable step is " + six_digits(stable) +
            " s, the retry factor " + six_digits(dt_factor) + ")" +
            (last_failure.empty() ? std::string() :
                                    "; the last failed step: " + last_failure),
          false);
      state.dt = std::max(state.dt, 1e-14 * run_parameters.max_time_step);
    }
    Timer phase;
    if (fluid.enabled())
      {
        TimerOutput::Scope t(timer, "fluid");
        solve_fluid();
      }
    step_times.fluid = phase.wall_time();
    phase.restart();
    // Predictor, QP and the velocity correction with friction: one pass, or
    // repeated until friction's impulse settles (Transport/Friction
    // coupling).
    QPResult qp_result;
    step_times.transport = step_times.qp = 0;
    coupling_passes                      = 0;
    coupling_change                      = 0;
    // The work of all passes (passes, CG iterations, time); the stress
    // ratio is the last pass's.
    step_friction = FrictionResult();
    for (;;)
      {
        Timer pass;
        {
          TimerOutput::Scope t(timer, "granular predictor");
          granular.predict(fv,
                           exchange,
                           state,
                           state.dt,
                           pressure_system,
                           coupling_passes == 0);
        }
        step_times.transport += pass.wall_time();
        pass.restart();
        {
          TimerOutput::Scope t(timer, "solid pressure QP");
          qp.assemble(pressure_system);
          QPResult r = solve_solid_pressure();
          r.add_iterations_of(qp_result);
          qp_result = r;
        }
        step_times.qp += pass.wall_time();
        pass.restart();
        {
          TimerOutput::Scope t(timer, "correction and transport");
          coupling_change =
            granular.correct_velocities(fv, exchange, state.dt, state);
        }
        FrictionResult fr = granular.last_friction();
        step_times.transport += pass.wall_time() - fr.wall_time;
        fr.add_work_of(step_friction);
        step_friction = fr;
        ++coupling_passes;
        if (coupling_passes >= granular.maximum_coupling_passes() ||
            coupling_change <= granular.coupling_tolerance_value())
          break;
      }
    // What the QP promises for phi^{n+1}: phi~ - (A p) / V, to be compared
    // with the field that the transport really produces.
    std::vector<double> promised(fv.cells.size(), 0.);
    {
      TrilinosWrappers::MPI::Vector Ap(qp.rhs);
      qp.matrix.vmult(Ap, pressure_vector);
      for (unsigned int c = 0; c < fv.cells.size(); ++c)
        if (fv.cells[c].owned)
          promised[c] = pressure_system.predicted_phi[c] -
                        Ap[fv.cells[c].dof] / fv.cells[c].volume;
    }
    phase.restart();
    {
      TimerOutput::Scope t(timer, "correction and transport");
      granular.transport(fv, exchange, state.dt, state);
    }
    step_times.transport += phase.wall_time();
    step_times.friction = step_friction.wall_time;
    transport_mismatch  = 0;
    for (unsigned int c = 0; c < fv.cells.size(); ++c)
      if (fv.cells[c].owned)
        transport_mismatch =
          std::max(transport_mismatch, std::abs(state.phi[c] - promised[c]));
    transport_mismatch = Utilities::MPI::max(transport_mismatch, comm);
    // A test of the retries: a NaN in step N (SABLE_TEST_NAN_AT_STEP=N, on
    // the first try only unless SABLE_TEST_NAN_ALWAYS is set).
    if (const char *n = std::getenv("SABLE_TEST_NAN_AT_STEP"))
      if (static_cast<long>(state.step + 1) == std::atol(n) &&
          (step_retries == 0 || std::getenv("SABLE_TEST_NAN_ALWAYS")))
        for (unsigned int c = 0; c < fv.cells.size(); ++c)
          if (fv.cells[c].owned && state.phi[c] > 0)
            {
              state.velocity[c][0] = std::numeric_limits<double>::quiet_NaN();
              break;
            }

    // A NaN anywhere fails the step before it reaches the output.
    bool finite = true;
    for (unsigned int c = 0; c < fv.cells.size(); ++c)
      if (fv.cells[c].owned)
        finite = finite && std::isfinite(state.phi[c]) &&
                 std::isfinite(state.velocity[c].norm()) &&
                 std::isfinite(state.pressure[c]);
    if (Utilities::MPI::min(finite ? 1 : 0, comm) != 1)
      throw StepFailure("a NaN or Inf appeared in phi_s, v_s or p_s at step " +
                        std::to_string(state.step + 1) +
                        " (t = " + six_digits(state.time) +
                        " s, dt = " + six_digits(state.dt) + " s)");
    state.time += state.dt;
    ++state.step;

    double drift = 0;
    if (refinement.frequency > 0 && state.step % refinement.frequency == 0)
      {
        TimerOutput::Scope t(timer, "mesh refinement");
        if (refinement.mark(triangulation, fv, state, run_parameters, p_ref))
          {
            refinement.record_grains(fv, state);
            // Friction's warm start, as cell fields.
            std::vector<std::vector<double>> rates;
            friction.store_rates(fv, rates);
            std::vector<std::vector<double> *> carried;
            for (auto &field : rates)
              carried.push_back(&field);
            drift = refinement.execute(
              triangulation,
              fv,
              state,
              run_parameters,
              [this]() { rebuild(); },
              [this](State<dim> &) {
                update_ghosts();
                refresh_forcing();
              },
              [this]() {
                if (fluid.enabled())
                  fluid.prepare_for_mesh_change();
              },
              carried);
            restore_friction_rates(rates);
          }
      }
    {
      TimerOutput::Scope t(timer, "statistics and postprocessing");
      record(previous_volume, qp_result, drift);
    }
    if (state.time >= next_output_time - 1e-12 * run_parameters.end_time)
      {
        TimerOutput::Scope t(timer, "output");
        write_output();
        next_output_time += run_parameters.output_interval;
      }
  }

  template <int dim>
  void
  Simulator<dim>::record(const double    previous_volume,
                         const QPResult &qp_result,
                         const double    drift)
  {
    double volume = 0, phimin = 1e300, phimax = -1e300, pmax = 0, vmax = 0;
    for (unsigned int c = 0; c < fv.cells.size(); ++c)
      if (fv.cells[c].owned)
        {
          volume += state.phi[c] * fv.cells[c].volume;
          phimin = std::min(phimin, state.phi[c]);
          phimax = std::max(phimax, state.phi[c]);
          pmax   = std::max(pmax, state.pressure[c]);
          if (state.phi[c] >
              GranularSolver<dim>::holding_fraction * run_parameters.phi_max)
            vmax = std::max(vmax, state.velocity[c].norm());
        }
    volume            = Utilities::MPI::sum(volume, comm);
    phimin            = Utilities::MPI::min(phimin, comm);
    phimax            = Utilities::MPI::max(phimax, comm);
    pmax              = Utilities::MPI::max(pmax, comm);
    vmax              = Utilities::MPI::max(vmax, comm);
    qp_iterations_max = std::max(qp_iterations_max, qp_result.iterations);

    stats.add("step", state.step);
    stats.add("time", state.time);
    stats.add("dt", state.dt);
    stats.add("n_cells", triangulation.n_global_active_cells());
    stats.add("solid_volume", volume);
    stats.add("min_solid_fraction", phimin);
    stats.add("max_solid_fraction", phimax);
    stats.add("max_solid_pressure", pmax);
    stats.add("max_solid_speed", vmax);
    stats.add("qp_iterations", qp_result.iterations);
    stats.add("qp_kkt_residual", qp_result.residual);
    stats.add("qp_linear_iterations", qp_result.linear_iterations);
    stats.add("friction_iterations", state.step ? step_friction.passes : 0);
    stats.add("friction_cg_iterations",
              state.step ? step_friction.linear_iterations : 0);
    stats.add("friction_stress_ratio",
              state.step ? step_friction.stress_ratio : 0.);
    if (granular.carries_friction_impulse())
      {
        stats.add("coupling_passes", state.step ? coupling_passes : 0);
        stats.add("coupling_change", state.step ? coupling_change : 0.);
      }
    stats.add("outflow_volume", state.step ? granular.last_outflow() : 0.);
    stats.add("inflow_volume", state.step ? granular.last_inflow() : 0.);
    stats.add("refinement_volume_drift", drift);
    stats.add("qp_transport_mismatch", state.step ? transport_mismatch : 0.);
    stats.add("step_retries", step_retries);
    stats.add("time_transport", state.step ? step_times.transport : 0.);
    stats.add("time_qp", state.step ? step_times.qp : 0.);
    stats.add("time_friction", state.step ? step_times.friction : 0.);
    if (fluid.enabled())
      {
        stats.add("time_fluid", state.step ? step_times.fluid : 0.);
        stats.add("fluid_iterations",
                  state.step ? fluid_result.linear_iterations : 0);
        stats.add("fluid_inner_iterations",
                  state.step ? fluid_result.inner_iterations : 0);
        stats.add("fluid_residual", state.step ? fluid_result.residual : 0.);
        const double speed = fluid.max_speed();
        stats.add("fluid_max_speed", speed);
        // St = tau_s / tau_f, tau_f = L / V with L the domain height and V
        // the largest fluid speed (paper section 2.3, with the 1/18).
        stats.add("stokes_number",
                  interphase.relaxation_time() * speed / geometry->height());
        // Mean pressure and outward volume flux on every boundary id: the
        // pressure drop and the superficial velocity of a bed (with the
        // porosity the fluid step used).
        for (const auto id : triangulation.get_boundary_ids())
          {
            double area = 0, mean = 0, flux = 0;
            fluid.boundary_integrals(id, fluid_data, area, mean, flux);
            stats.add("fluid_pressure_" + std::to_string(id), mean);
            stats.add("fluid_outflux_" + std::to_string(id), flux);
          }
      }
    if (turbulent)
      {
        turbulence->eddy_viscosity(fv, state, eddy_viscosity);
        const TurbulenceResult &t = turbulence_result;
        stats.add("turbulence_iterations", state.step ? t.iterations : 0);
        stats.add("turbulence_y_plus_min", state.step ? t.y_plus_min : 0.);
        stats.add("turbulence_y_plus_max", state.step ? t.y_plus_max : 0.);
        stats.add("turbulence_viscosity_ratio",
                  state.step ? t.max_viscosity_ratio : 0.);
        stats.add("turbulence_floored_cells", state.step ? t.floored_cells : 0);
      }
    stats.add("wall_time", wall_clock.wall_time());

    // What entered minus what left through the boundary in this step.
    const double exchange_volume =
      state.step ? granular.last_inflow() - granular.last_outflow() : 0.;
    const StepContext<dim> ctx{fv,
                               state,
                               run_parameters,
                               p_ref,
                               volume,
                               state.step ? previous_volume : volume,
                               exchange_volume,
                               qp_result.residual,
                               qp_parameters.tolerance,
                               state.step ? transport_mismatch : 0.,
                               fluid_context(),
                               turbulent ? &eddy_viscosity : nullptr};
    for (auto &p : postprocessors)
      p->execute(ctx, stats);
    stats.end_row();
  }

  template <int dim>
  void
  Simulator<dim>::run()
  {
    const bool root = Utilities::MPI::this_mpi_process(comm) == 0;
    if (root)
      std::filesystem::create_directories(run_parameters.output_directory);
    MPI_Barrier(comm);

    std::string resume_from;
    if (checkpoint_parameters.resume != ResumeMode::no)
      {
        resume_from = checkpoints->latest();
        AssertThrow(!resume_from.empty() ||
                      checkpoint_parameters.resume == ResumeMode::automatic,
                    ExcMessage(
                      "Checkpointing/Resume computation = true, but <" +
                      checkpoints->path() + "> holds no complete checkpoint."));
      }
    // A fresh run replaces the checkpoints of an earlier one once it writes
    // its own; a killed run's incomplete ones go in any case.
    const unsigned int removed = checkpoints->clean(
      resume_from.empty() && checkpoint_parameters.periodic());

    {
      TimerOutput::Scope t(timer, "setup");
      geometry->create_coarse_mesh(triangulation);
      const auto ids   = triangulation.get_boundary_ids();
      auto       named = boundary_conditions.named_ids();
      if (fluid.enabled())
        for (const unsigned int id : fluid.named_ids())
          named.push_back(id);
      for (const unsigned int id : named)
        {
          std::string known;
          for (const auto i : ids)
            known += (known.empty() ? "" : ", ") + std::to_string(i);
          AssertThrow(std::find(ids.begin(), ids.end(), id) != ids.end(),
                      ExcMessage("Boundary conditions: boundary id " +
                                 std::to_string(id) +
                                 " does not exist in this geometry (its ids "
                                 "are " +
                                 known + ")."));
        }
      if (!resume_from.empty())
        resume_from_checkpoint(resume_from);
      else
        {
          triangulation.refine_global(refinement.initial_global_refinement);
          rebuild();
          set_initial_condition();
          // Share the grains, not only the cells, between the ranks.
          if (Utilities::MPI::n_mpi_processes(comm) > 1 &&
              refinement.grain_cell_weight > 1)
            {
              refinement.record_grains(fv, state);
              triangulation.repartition();
              rebuild();
              set_initial_condition();
            }
          for (unsigned int i = 0; i < refinement.initial_adaptive_refinement;
               ++i)
            {
              if (!refinement.mark(
                    triangulation, fv, state, run_parameters, p_ref))
                break;
              refinement.record_grains(fv, state);
              triangulation.execute_coarsening_and_refinement();
              rebuild();
              set_initial_condition();
            }
        }
      // On the mesh the run goes on with, fresh or resumed (whose prm may
      // have changed).
      std::vector<std::pair<unsigned int, Tensor<1, dim>>> faces;
      for (const auto &f : fv.boundary_faces)
        faces.emplace_back(f.id, f.normal);
      boundary_conditions.check_sliding_walls(faces, comm);
    }
    const std::string statistics_file =
      root ? run_parameters.output_directory + "/statistics.csv" : "";
    if (resume_from.empty())
      stats.open(statistics_file);
    else
      stats.resume(statistics_file, state.step);

    pcout << "Sable: " << run_parameters.case_name << '\n'
          << "  dimension " << dim << ", "
          << Utilities::MPI::n_mpi_processes(comm) << " MPI rank(s), "
          << triangulation.n_global_active_cells() << " cells\n"
          << "  solid-pressure QP: " << qp_solver->describe()
          << (qp_fallback ? ", fallback " + qp_fallback->describe() : "")
          << '\n'
          << "  friction: " << friction.describe() << '\n'
          << (friction.active() ?
                "  friction coupling: " + granular.describe_coupling() + '\n' :
                std::string())
          << (fluid.enabled() ?
                "  fluid: porosity-weighted Navier-Stokes (Q2-Q1, " +
                  turbulence->describe() + "), " + fluid.describe() +
                  "; drag " + interphase.describe() +
                  "\n  Stokes number St = tau_s / tau_f: tau_s = rho_s d^2 / "
                  "(18 mu_f) = " +
                  six_digits(interphase.relaxation_time()) +
                  " s (the paper's rho_s d^2 / mu_f without the 1/18 would "
                  "be 18x this), tau_f = H / V_f with H = " +
                  six_digits(geometry->height()) +
                  " m and V_f the largest fluid speed: column "
                  "stokes_number\n" :
                "  Stokes number: no fluid phase in this run (dry grains" +
                  std::string(run_parameters.fluid_density > 0 ?
                                ", hydrostatic buoyancy only" :
                                "") +
                  "), St = infinity\n")
          << "  output: " << run_parameters.output_directory << std::endl;
    if (Utilities::MPI::n_mpi_processes(comm) > 1)
      {
        unsigned int mine = 0;
        for (unsigned int c = 0; c < fv.cells.size(); ++c)
          mine += fv.cells[c].owned && state.phi[c] > 0;
        const auto mm = Utilities::MPI::min_max_avg(double(mine), comm);
        pcout << "  partition: cells with grains per rank " << mm.min << " to "
              << mm.max << " (Mesh refinement/Grain cell weight = "
              << refinement.grain_cell_weight << ")" << std::endl;
      }
    if (!resume_from.empty())
      pcout << "  resumed from " << resume_from << " at step " << state.step
            << ", t = " << state.time << " s" << std::endl;
    if (removed > 0)
      pcout << "  removed " << removed << " checkpoint(s) of an earlier run in "
            << checkpoints->path() << std::endl;

    if (resume_from.empty())
      {
        stats.add("step", 0);
        record(0., QPResult(), 0.);
        write_output();
        next_output_time = run_parameters.output_interval;
      }

    while (state.time < run_parameters.end_time * (1 - 1e-12) &&
           state.step < run_parameters.max_steps)
      {
        // The last good state, to repeat a failed step from.
        const State<dim> good = state;
        if (fluid.enabled())
          fluid.remember();
        std::ostringstream warm_start;
        {
          Archive archive(warm_start);
          friction.serialize(archive);
        }
        for (step_retries = 0;; ++step_retries)
          try
            {
              advance();
              break;
            }
          catch (const StepFailure &failure)
            {
              state = good;
              if (fluid.enabled())
                fluid.restore();
              refresh_forcing();
              {
                std::istringstream in(warm_start.str());
                Archive            archive(in);
                friction.serialize(archive);
              }
              // (Nor what the failed attempt left in friction's cache.)
              friction.clear_cache();
              if (!failure.retry || step_retries >= run_parameters.max_retries)
                give_up(std::string(failure.what()) +
                        (failure.retry ?
                           " and in each of " +
                             std::to_string(run_parameters.max_retries) +
                             " retries with a smaller time step" :
                           std::string()));
              dt_factor *= run_parameters.retry_factor;
              last_failure = failure.what();
              pcout << "  step " << state.step + 1
                    << " failed: " << failure.what() << "; retry "
                    << step_retries + 1 << " of " << run_parameters.max_retries
                    << " with dt x " << dt_factor << std::endl;
            }
        // Good steps earn the time step back.
        dt_factor = std::min(1., 2 * dt_factor);

        if (state.step % run_parameters.progress_interval == 0)
          {
            const double elapsed = wall_clock.wall_time();
            const double left =
              elapsed * std::max(run_parameters.end_time - state.time, 0.) /
              std::max(state.time, 1e-300);
            pcout << "  step " << std::setw(6) << state.step
                  << "  t = " << std::setprecision(4) << state.time
                  << " s  dt = " << state.dt << " s  cells "
                  << triangulation.n_global_active_cells() << "  QP "
                  << stats.last("qp_iterations") << " it, residual "
                  << stats.last("qp_kkt_residual") << "  about "
                  << std::setprecision(3) << left << " s left" << std::endl;
          }
        const bool by_steps = checkpoint_parameters.steps > 0 &&
                              state.step % checkpoint_parameters.steps == 0;
        // Rank 0's clock decides, so that all ranks agree.
        const bool by_wall =
          checkpoint_parameters.wall_seconds > 0 &&
          Utilities::MPI::broadcast(comm,
                                    wall_clock.wall_time() -
                                        last_checkpoint_wall >=
                                      checkpoint_parameters.wall_seconds,
                                    0);
        if (by_steps || by_wall)
          write_checkpoint();
      }
    // The final state, unless the last step just wrote it.
    if (output.last_time() < state.time)
      write_output();
    if (checkpoint_parameters.periodic() &&
        last_checkpoint_step != static_cast<long>(state.step))
      write_checkpoint();
    {
      const double           volume = stats.last("solid_volume");
      const StepContext<dim> ctx{fv,
                                 state,
                                 run_parameters,
                                 p_ref,
                                 volume,
                                 volume,
                                 0.,
                                 stats.last("qp_kkt_residual"),
                                 qp_parameters.tolerance,
                                 stats.last("qp_transport_mismatch"),
                                 fluid_context(),
                                 turbulent ? &eddy_viscosity : nullptr};
      for (auto &p : postprocessors)
        p->end_of_run(ctx);
    }
    if (run_parameters.testing)
      write_testing_output();
    pcout << "Sable: done, " << state.step << " steps to t = " << state.time
          << " s, " << output.n_outputs() << " outputs." << std::endl;
    if (!run_parameters.testing)
      timer.print_wall_time_statistics(comm);
  }

  template <int dim>
  void
  Simulator<dim>::give_up(const std::string &why)
  {
    // The state is the last good one: keep it in the output and in a
    // checkpoint, so the run can be resumed (with a smaller Maximum time
    // step, say) from there.
    if (output.last_time() < state.time)
      write_output();
    std::string where;
    try
      {
        write_checkpoint();
        where = "; a checkpoint of it is in " + checkpoints->path() +
                " (resume with Checkpointing/Resume computation = true)";
      }
    catch (const std::exception &e)
      {
        where = "; writing its checkpoint failed too: " + std::string(e.what());
      }
    AssertThrow(false,
                ExcMessage(
                  why + ". The run stops at t = " + six_digits(state.time) +
                  " s (step " + std::to_string(state.step) +
                  "); the output holds this last good state" + where + "."));
    std::abort(); // not reached
  }

  template <int dim>
  void
  Simulator<dim>::write_testing_output() const
  {
    if (Utilities::MPI::this_mpi_process(comm) != 0)
      return;
    std::ofstream out("output");
    const auto    six = six_digits;
    // Iteration counts as a range: the next power of four (at least 4) above
    // the maximum, so that 1 and 2 ranks, or two machines, agree.
    unsigned int bucket = 4;
    while (bucket < qp_iterations_max)
      bucket *= 4;
    out << "case: " << run_parameters.case_name << '\n'
        << "dimension: " << dim << '\n'
        << "steps: " << state.step << '\n'
        << "time: " << six(state.time) << '\n'
        << "cells: " << triangulation.n_global_active_cells() << '\n'
        << "solid volume: " << six(stats.last("solid_volume")) << '\n'
        << "max solid fraction: " << six(stats.last("max_solid_fraction"))
        << '\n'
        << "qp iterations per step: at most " << bucket << '\n';
    if (fluid.enabled())
      {
        unsigned int fluid_bucket = 4;
        while (fluid_bucket < fluid_iterations_max)
          fluid_bucket *= 4;
        out << "fluid iterations per step: at most " << fluid_bucket << '\n'
            << "max fluid speed: " << six(stats.last("fluid_max_speed"))
            << '\n';
      }
    for (const auto &p : postprocessors)
      p->summary(out);
  }

  void
  run_case(const std::string              &filename,
           const std::vector<std::string> &overrides,
           const MPI_Comm                  comm)
  {
    ParameterHandler prm;
    Simulator<2>::declare_parameters(prm);
    read_parameters(prm, filename, overrides);
    // Let the simulator be destroyed before an error propagates, so that
    // its timers and files close normally.
    std::exception_ptr error;
    auto               run = [&](auto &simulator) {
      try
        {
          simulator.run();
        }
      catch (...)
        {
          error = std::current_exception();
        }
    };
    if (prm.get_integer("Dimension") == 2)
      {
        Simulator<2> simulator(prm, comm);
        run(simulator);
      }
    else
      {
        Simulator<3> simulator(prm, comm);
        run(simulator);
      }
    if (error)
      std::rethrow_exception(error);
  }

  template class Simulator<2>;
  template class Simulator<3>;
} // namespace Sable
