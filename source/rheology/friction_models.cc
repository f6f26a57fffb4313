#include <deal.II/base/exceptions.h>

#include <sable/rheology/friction_model.h>

#include <cmath>
#include <sstream>

namespace Sable
{
  using namespace dealii;

  namespace
  {
    /** No friction: the grains flow like an inviscid liquid. */
    template <int dim>
    class NoFriction : public FrictionModel<dim>
    {
    public:
      static void
      declare_parameters(ParameterHandler &)
      {}
      void
      parse_parameters(ParameterHandler &) override
      {}
      double
      coefficient(double, double, double, double) const override
      {
        return 0;
      }
      double
      static_coefficient() const override
      {
        return 0;
      }
      std::string
      describe() const override
      {
        return "none (frictionless)";
      }
    };

    /** Constant Coulomb friction: mu = mu_s at every shear rate. */
    template <int dim>
    class CoulombFriction : public FrictionModel<dim>
    {
    public:
      static void
      declare_parameters(ParameterHandler &prm)
      {
        prm.declare_entry("Friction coefficient",
                          "0.5",
                          Patterns::Double(0.),
                          "mu_s = tan of the angle at which a pile or a layer "
                          "on a slope comes to rest (0.5: 26.6 degrees); "
                          "dimensionless.");
      }
      void
      parse_parameters(ParameterHandler &prm) override
      {
        mu_s = prm.get_double("Friction coefficient");
      }
      double
      coefficient(double, double, double, double) const override
      {
        return mu_s;
      }
      double
      static_coefficient() const override
      {
        return mu_s;
      }
      std::string
      describe() const override
      {
        std::ostringstream s;
        s << "Coulomb, mu_s = " << mu_s << " (rest angle "
          << std::atan(mu_s) * 180 / M_PI << " deg)";
        return s.str();
      }

    private:
      double mu_s = 0.5;
    };

    /**
     * The mu(I) rheology of Jop, Forterre & Pouliquen (Nature 441, 2006):
     * mu = mu_s + (mu_2 - mu_s) / (I_0 / I + 1), I = gamma_dot d /
     * sqrt(p_s / rho_s).
     */
    template <int dim>
    class MuIFriction : public FrictionModel<dim>
    {
    public:
      static void
      declare_parameters(ParameterHandler &prm)
      {
        prm.declare_entry("Static friction coefficient",
                          "0.38",
                          Patterns::Double(0.),
                          "mu_s, the friction at vanishing inertial number: a "
                          "pile comes to rest at atan(mu_s) (0.38: 20.8 "
                          "degrees, glass beads of Jop et al. 2006).");
        prm.declare_entry("Limit friction coefficient",
                          "0.64",
                          Patterns::Double(0.),
                          "mu_2 >= mu_s, the friction at large inertial "
                          "number; dimensionless.");
        prm.declare_entry("Reference inertial number",
                          "0.279",
                          Patterns::Double(1e-12),
                          "I_0, the inertial number at which mu is half-way "
                          "between mu_s and mu_2.");
      }
      void
      parse_parameters(ParameterHandler &prm) override
      {
        mu_s = prm.get_double("Static friction coefficient");
        mu_2 = prm.get_double("Limit friction coefficient");
        I_0  = prm.get_double("Reference inertial number");
        AssertThrow(mu_2 >= mu_s,
                    ExcMessage("Friction/Mu(I): the limit friction "
                               "coefficient must be at least the static one."));
      }
      double
      coefficient(const double shear_rate,
                  const double pressure,
                  const double grain_density,
                  const double grain_diameter) const override
      {
        if (pressure <= 0)
          return mu_2;
        const double I =
          shear_rate * grain_diameter / std::sqrt(pressure / grain_density);
        return mu_s + (mu_2 - mu_s) * I / (I_0 + I);
      }
      double
      static_coefficient() const override
      {
        return mu_s;
      }
      std::string
      describe() const override
      {
        std::ostringstream s;
        s << "mu(I), mu_s = " << mu_s << ", mu_2 = " << mu_2
          << ", I_0 = " << I_0 << " (rest angle "
          << std::atan(mu_s) * 180 / M_PI << " deg)";
        return s.str();
      }

    private:
      double mu_s = 0.38, mu_2 = 0.64, I_0 = 0.279;
    };

    /**
     * Schaeffer (1987) as used by ANSYS Fluent: nu = p_s sin(theta) / (2
     * sqrt(I_2D)), i.e. |tau| = sin(theta) p_s. In steady simple shear
     * tau / sigma = sin(theta): a pile rests at atan(sin theta), not at theta.
     */
    template <int dim>
    class SchaefferFriction : public FrictionModel<dim>
    {
    public:
      static void
      declare_parameters(ParameterHandler &prm)
      {
        prm.declare_entry("Angle of internal friction",
                          "30",
                          Patterns::Double(0., 90.),
                          "theta, in degrees. The shear stress is "
                          "sin(theta) p_s, so a pile rests at "
                          "atan(sin(theta)): 26.6 degrees for theta = 30.");
      }
      void
      parse_parameters(ParameterHandler &prm) override
      {
        mu =
          std::sin(prm.get_double("Angle of internal friction") * M_PI / 180);
      }
      double
      coefficient(double, double, double, double) const override
      {
        return mu;
      }
      double
      static_coefficient() const override
      {
        return mu;
      }
      std::string
      describe() const override
      {
        std::ostringstream s;
        s << "Schaeffer, sin(theta) = " << mu << " (rest angle "
          << std::atan(mu) * 180 / M_PI << " deg)";
        return s.str();
      }

    private:
      double mu = 0.5;
    };
  } // namespace
} // namespace Sable

SABLE_REGISTER_PLUGIN(Sable::FrictionModel,
                      Sable::NoFriction,
                      "none",
                      "no friction: the grains flow like an inviscid liquid")
SABLE_REGISTER_PLUGIN(Sable::FrictionModel,
                      Sable::CoulombFriction,
                      "coulomb",
                      "constant friction mu_s; a pile rests at atan(mu_s)")
SABLE_REGISTER_PLUGIN(
  Sable::FrictionModel,
  Sable::MuIFriction,
  "mu(I)",
  "the mu(I) rheology of Jop et al. (2006); a pile rests at atan(mu_s)")
SABLE_REGISTER_PLUGIN(Sable::FrictionModel,
                      Sable::SchaefferFriction,
                      "schaeffer",
                      "Schaeffer (1987) as in ANSYS Fluent, shear stress "
                      "sin(theta) p_s; a pile rests at atan(sin theta)")
