#include <sable/drag/drag_law.h>

#include <algorithm>
#include <cmath>

namespace Sable
{
  using namespace dealii;

  double
  schiller_naumann_cd_re(const double reynolds)
  {
    return reynolds < 1000 ? 24. * (1. + 0.15 * std::pow(reynolds, 0.687)) :
                             0.44 * reynolds;
  }

  namespace
  {
    /** Porosity, kept away from zero for the powers of the dense laws. */
    double
    porosity(const DragInput &in)
    {
      return std::max(1. - in.solid_fraction, 1e-3);
    }
  } // namespace

  /** A drag law without entries of its own. */
  template <int dim>
  class DragLawWithoutParameters : public DragLaw<dim>
  {
  public:
    /** Nothing to declare. */
    static void
    declare_parameters(ParameterHandler &)
    {}

    void
    parse_parameters(ParameterHandler &) override
    {}
  };

  /**
   * Schiller-Naumann: an isolated sphere, beta = 3/4 C_D Re mu_f phi_s / d^2
   * with Re = rho_f |v_f - v_s| d / mu_f. For dilute suspensions only: it
   * knows nothing of the neighbours.
   */
  template <int dim>
  class SchillerNaumann : public DragLawWithoutParameters<dim>
  {
  public:
    double
    coefficient(const DragInput &in) const override
    {
      const double re = in.fluid_density * in.slip_speed * in.grain_diameter /
                        in.fluid_viscosity;
      return 0.75 * schiller_naumann_cd_re(re) * in.fluid_viscosity *
             in.solid_fraction / (in.grain_diameter * in.grain_diameter);
    }

    std::string
    describe() const override
    {
      return "Schiller-Naumann (isolated sphere)";
    }
  };

  /**
   * Wen and Yu (1966): the Schiller-Naumann sphere at the interstitial
   * Reynolds number Re = eps rho_f |v_f - v_s| d / mu_f, times eps^-2.65, so
   * beta = 3/4 C_D Re mu_f phi_s eps^-2.65 / d^2. In Stokes flow a suspension
   * then settles at v_t eps^4.65 (Richardson-Zaki with n = 4.65).
   */
  template <int dim>
  class WenYu : public DragLawWithoutParameters<dim>
  {
  public:
    double
    coefficient(const DragInput &in) const override
    {
      return wen_yu(in);
    }

    /** The law itself, shared with Gidaspow's dilute branch. */
    static double
    wen_yu(const DragInput &in)
    {
      const double eps = porosity(in);
      const double re  = eps * in.fluid_density * in.slip_speed *
                        in.grain_diameter / in.fluid_viscosity;
      return 0.75 * schiller_naumann_cd_re(re) * in.fluid_viscosity *
             in.solid_fraction * std::pow(eps, -2.65) /
             (in.grain_diameter * in.grain_diameter);
    }

    std::string
    describe() const override
    {
      return "Wen-Yu";
    }
  };

  /**
   * Gidaspow (1994): Ergun's packed-bed law below a porosity of 0.8,
   * beta = 150 phi_s^2 mu_f / (eps d^2) + 1.75 phi_s rho_f |v_f - v_s| / d, and
   * Wen-Yu above. A packed bed at rest under a flow of superficial velocity U
   * then has Ergun's pressure gradient exactly. beta jumps at eps = 0.8, as
   * in the original.
   */
  template <int dim>
  class Gidaspow : public DragLaw<dim>
  {
  public:
    static void
    declare_parameters(ParameterHandler &prm)
    {
      prm.declare_entry("Switch porosity",
                        "0.8",
                        Patterns::Double(0., 1.),
                        "Porosity below which Ergun's law applies and above "
                        "which Wen-Yu's does (dimensionless; 0.8 in "
                        "Gidaspow's book).");
    }

    void
    parse_parameters(ParameterHandler &prm) override
    {
      switch_porosity = prm.get_double("Switch porosity");
    }

    double
    coefficient(const DragInput &in) const override
    {
      const double eps = porosity(in);
      if (eps >= switch_porosity)
        return WenYu<dim>::wen_yu(in);
      const double d = in.grain_diameter;
      return 150. * in.solid_fraction * in.solid_fraction * in.fluid_viscosity /
               (eps * d * d) +
             1.75 * in.solid_fraction * in.fluid_density * in.slip_speed / d;
    }

    std::string
    describe() const override
    {
      return "Gidaspow (Ergun below porosity " +
             std::to_string(switch_porosity).substr(0, 4) + ", Wen-Yu above)";
    }

  private:
    double switch_porosity = 0.8;
  };

  /**
   * Di Felice (1994): the isolated sphere at the superficial slip,
   * C_D = (0.63 + 4.8 / sqrt(Re))^2 with Re = eps rho_f |v_f - v_s| d / mu_f,
   * times eps^-chi with chi = 3.7 - 0.65 exp(-(1.5 - log10 Re)^2 / 2):
   * beta = 3/4 C_D Re mu_f phi_s eps^(1 - chi) / d^2.
   */
  template <int dim>
  class DiFelice : public DragLawWithoutParameters<dim>
  {
  public:
    double
    coefficient(const DragInput &in) const override
    {
      const double eps = porosity(in);
      const double re  = eps * in.fluid_density * in.slip_speed *
                        in.grain_diameter / in.fluid_viscosity;
      const double sq    = 0.63 * std::sqrt(re) + 4.8; // sqrt(C_D Re)
      const double cd_re = sq * sq;
      const double lg    = 1.5 - std::log10(std::max(re, 1e-12));
      const double chi   = 3.7 - 0.65 * std::exp(-0.5 * lg * lg);
      const double d     = in.grain_diameter;
      return 0.75 * cd_re * in.fluid_viscosity * in.solid_fraction *
             std::pow(eps, 1. - chi) / (d * d);
    }

    std::string
    describe() const override
    {
      return "Di Felice";
    }
  };
} // namespace Sable

SABLE_REGISTER_PLUGIN(Sable::DragLaw,
                      Sable::SchillerNaumann,
                      "schiller naumann",
                      "isolated sphere, for dilute suspensions")
SABLE_REGISTER_PLUGIN(Sable::DragLaw,
                      Sable::WenYu,
                      "wen yu",
                      "sphere at the interstitial slip times eps^-2.65")
SABLE_REGISTER_PLUGIN(Sable::DragLaw,
                      Sable::Gidaspow,
                      "gidaspow",
                      "Ergun below porosity 0.8, Wen-Yu above")
SABLE_REGISTER_PLUGIN(Sable::DragLaw,
                      Sable::DiFelice,
                      "di felice",
                      "sphere at the superficial slip times eps^-chi(Re)")
