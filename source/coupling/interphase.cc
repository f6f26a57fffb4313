#include <sable/coupling/interphase.h>

#include <algorithm>

namespace Sable
{
  using namespace dealii;

  template <int dim>
  void
  Interphase<dim>::declare_parameters(ParameterHandler &prm)
  {
    using Registry = PluginRegistry<DragLaw<2>>;
    prm.enter_subsection("Drag model");
    prm.declare_entry("Model name",
                      "gidaspow",
                      Patterns::Selection(Registry::names()),
                      "The interphase drag law (used when Fluid/Enabled = "
                      "true):" +
                        Registry::descriptions());
    Registry::declare_all(prm);
    prm.leave_subsection();
  }

  template <int dim>
  void
  Interphase<dim>::parse_parameters(ParameterHandler    &prm,
                                    const RunParameters &run_)
  {
    run = run_;
    prm.enter_subsection("Drag model");
    const std::string name = prm.get("Model name");
    drag                   = PluginRegistry<DragLaw<dim>>::create(name);
    prm.enter_subsection(PluginRegistry<DragLaw<dim>>::subsection_name(name));
    drag->parse_parameters(prm);
    prm.leave_subsection();
    prm.leave_subsection();
  }

  template <int dim>
  double
  Interphase<dim>::beta(const double phi_s, const double slip) const
  {
    return drag->coefficient({std::max(phi_s, 0.),
                              slip,
                              run.fluid_density,
                              run.fluid_viscosity,
                              run.grain_diameter});
  }

  template <int dim>
  void
  Interphase<dim>::update_fluid(const FluidSolver<dim> &fluid)
  {
    fluid.cell_averages(fluid_velocity, fluid_pressure, pressure_gradient);
  }

  template <int dim>
  void
  Interphase<dim>::fluid_data(const FiniteVolumeGeometry<dim> &geometry,
                              const State<dim>                &state,
                              FluidCellData<dim>              &data) const
  {
    if (geometry.cells.empty())
      return;
    data.reinit(
      geometry.cells[0].iterator->get_triangulation().n_active_cells());
    for (unsigned int c = 0; c < geometry.cells.size(); ++c)
      {
        if (!geometry.cells[c].owned)
          continue;
        const unsigned int a = geometry.cells[c].iterator->active_cell_index();
        const double       phi = std::clamp(state.phi[c], 0., 1.);
        data.porosity[a]       = 1. - phi;
        data.drag[a] =
          beta(phi, (fluid_velocity[a] - state.velocity[c]).norm());
        data.grain_velocity[a] = state.velocity[c];
        data.solid_rate[a]     = state.solid_rate[c];
      }
  }

  template <int dim>
  void
  Interphase<dim>::granular_forcing(const FiniteVolumeGeometry<dim> &geometry,
                                    const State<dim>                &state,
                                    InterphaseForcing<dim> &forcing) const
  {
    const unsigned int n = geometry.cells.size();
    forcing.drag_rate.assign(n, 0.);
    forcing.stabilisation_rate.assign(n, 0.);
    forcing.fluid_velocity.assign(n, Tensor<1, dim>());
    forcing.pressure.assign(n, 0.);
    forcing.pressure_acceleration.assign(n, Tensor<1, dim>());
    // beta is proportional to phi_s as phi_s -> 0; k = beta / (rho_s phi_s)
    // keeps its dilute limit in (nearly) empty cells, where a trace of
    // grains then moves with the fluid as a single grain would.
    const double floor = 1e-6 * run.phi_max;
    for (unsigned int c = 0; c < n; ++c)
      {
        const unsigned int a = geometry.cells[c].iterator->active_cell_index();
        const double       phi  = std::max(state.phi[c], floor);
        const Tensor<1, dim> vf = fluid_velocity[a];
        forcing.drag_rate[c]    = beta(phi, (vf - state.velocity[c]).norm()) /
                               (run.grain_density * phi);
        // The fluid's answer to a change of v_s, through its pressure
        // (k phi_s / eps) and its velocity (k phi_s / eps), both as in a
        // confined suspension.
        const double eps = std::max(1. - state.phi[c], 1e-3);
        forcing.stabilisation_rate[c] =
          2. * forcing.drag_rate[c] * std::max(state.phi[c], 0.) / eps;
        forcing.fluid_velocity[c] = vf;
        forcing.pressure[c]       = fluid_pressure[a];
        forcing.pressure_acceleration[c] =
          -pressure_gradient[a] / run.grain_density;
      }
  }

  template class Interphase<2>;
  template class Interphase<3>;
} // namespace Sable
