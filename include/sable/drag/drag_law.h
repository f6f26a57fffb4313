#ifndef sable_drag_drag_law_h
#define sable_drag_drag_law_h

#include <deal.II/base/parameter_handler.h>

#include <sable/core/plugin_registry.h>

#include <string>

namespace Sable
{
  /**
   * The flow regime of the interphase drag at one point: what a drag law
   * needs to give the momentum exchange coefficient beta.
   */
  struct DragInput
  {
    /** Solid volume fraction phi_s (the porosity is 1 - phi_s). */
    double solid_fraction;
    /** |v_f - v_s|, the interstitial slip speed, in m/s. */
    double slip_speed;
    /** rho_f, in kg/m^3. */
    double fluid_density;
    /** mu_f, in Pa s. */
    double fluid_viscosity;
    /** d_s, in m. */
    double grain_diameter;
  };

  /**
   * An interphase drag law: the coefficient beta (kg/(m^3 s)) of the force
   * per unit volume F_sf = beta (v_s - v_f) on the fluid (and -F_sf on the
   * grains). Every law is written with C_D Re, which stays finite as the slip
   * goes to zero, so beta has its Stokes limit at rest. Chosen with
   * "Drag model/Model name".
   */
  template <int dim>
  class DragLaw
  {
  public:
    virtual ~DragLaw() = default;

    /** Read the entries of this law from its own subsection. */
    virtual void
    parse_parameters(dealii::ParameterHandler &prm) = 0;

    /** beta for @p in, in kg/(m^3 s); zero where there are no grains. */
    virtual double
    coefficient(const DragInput &in) const = 0;

    /** One line for the banner. */
    virtual std::string
    describe() const = 0;
  };

  /**
   * The standard drag coefficient of a sphere times its Reynolds number,
   * C_D Re = 24 (1 + 0.15 Re^0.687) below Re = 1000 and 0.44 Re above
   * (Schiller and Naumann 1933).
   */
  double
  schiller_naumann_cd_re(const double reynolds);
} // namespace Sable

#endif
