#include <sable/turbulence/turbulence_model.h>

namespace Sable
{
  using namespace dealii;

  /**
   * No turbulence model: nu_t = 0 and no-slip walls, for flows whose
   * boundary layers the mesh resolves (Stokes flow through beds, settling).
   */
  template <int dim>
  class Laminar : public TurbulenceModel<dim>
  {
  public:
    /** Nothing to declare. */
    static void
    declare_parameters(ParameterHandler &)
    {}

    void
    parse_parameters(ParameterHandler &, const RunParameters &) override
    {}

    std::string
    describe() const override
    {
      return "laminar";
    }

    const WallLaw *
    wall_law() const override
    {
      return nullptr;
    }

    void
    set_initial_condition(const FiniteVolumeGeometry<dim> &,
                          State<dim> &state) const override
    {
      std::fill(state.turbulent_energy.begin(),
                state.turbulent_energy.end(),
                0.);
      std::fill(state.dissipation.begin(), state.dissipation.end(), 0.);
    }

    TurbulenceResult
    advance(const double,
            const FiniteVolumeGeometry<dim> &,
            const TurbulenceInput<dim> &,
            State<dim> &) override
    {
      return {};
    }

    void
    eddy_viscosity(const FiniteVolumeGeometry<dim> &geometry,
                   const State<dim> &,
                   std::vector<double> &nu_t) const override
    {
      nu_t.assign(geometry.local_index.size(), 0.);
    }
  };

  SABLE_REGISTER_PLUGIN(TurbulenceModel,
                        Laminar,
                        "laminar",
                        "no model: nu_t = 0, no-slip walls")

  void
  declare_turbulence_parameters(ParameterHandler &prm)
  {
    using Registry = PluginRegistry<TurbulenceModel<2>>;
    prm.enter_subsection("Turbulence");
    prm.declare_entry("Model name",
                      "laminar",
                      Patterns::Selection(Registry::names()),
                      "The turbulence model of the fluid (used when "
                      "Fluid/Enabled = true):" +
                        Registry::descriptions());
    Registry::declare_all(prm);
    prm.leave_subsection();
  }

  template <int dim>
  std::unique_ptr<TurbulenceModel<dim>>
  create_turbulence_model(ParameterHandler &prm, const RunParameters &run)
  {
    using Registry = PluginRegistry<TurbulenceModel<dim>>;
    prm.enter_subsection("Turbulence");
    const std::string name  = prm.get("Model name");
    auto              model = Registry::create(name);
    prm.enter_subsection(Registry::subsection_name(name));
    model->parse_parameters(prm, run);
    prm.leave_subsection();
    prm.leave_subsection();
    return model;
  }

  template std::unique_ptr<TurbulenceModel<2>>
  create_turbulence_model<2>(ParameterHandler &, const RunParameters &);
  template std::unique_ptr<TurbulenceModel<3>>
  create_turbulence_model<3>(ParameterHandler &, const RunParameters &);
} // namespace Sable
