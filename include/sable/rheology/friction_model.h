#ifndef sable_rheology_friction_model_h
#define sable_rheology_friction_model_h

#include <deal.II/base/parameter_handler.h>

#include <sable/core/plugin_registry.h>

#include <string>

namespace Sable
{
  /**
   * The local friction law of the granular phase: the ratio mu = |tau| / p_s
   * of the deviatoric to the solid pressure in steady shear, as a function of
   * the shear rate and the pressure. The stress is tau = mu p_s D'/|D'| with
   * |D'| = sqrt(D':D'/2), so that in simple shear at rate gamma_dot
   * (|D'| = gamma_dot / 2) tau_xy = mu p_s exactly. Chosen with
   * "Friction/Model name"; each model reads its own subsection.
   */
  template <int dim>
  class FrictionModel
  {
  public:
    virtual ~FrictionModel() = default;

    /** Read the entries of this model from its own subsection. */
    virtual void
    parse_parameters(dealii::ParameterHandler &prm) = 0;

    /**
     * mu at shear rate @p shear_rate = 2|D'| (1/s) and solid pressure
     * @p pressure (Pa), for grains of density @p grain_density and diameter
     * @p grain_diameter. Dimensionless, non-negative.
     */
    virtual double
    coefficient(const double shear_rate,
                const double pressure,
                const double grain_density,
                const double grain_diameter) const = 0;

    /** The quasi-static coefficient (at zero shear rate). */
    virtual double
    static_coefficient() const = 0;

    /** One line for the banner. */
    virtual std::string
    describe() const = 0;
  };
} // namespace Sable

#endif
