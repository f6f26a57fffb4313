#ifndef sable_granular_initial_condition_h
#define sable_granular_initial_condition_h

#include <deal.II/base/parameter_handler.h>
#include <deal.II/base/point.h>
#include <deal.II/base/tensor.h>

#include <sable/core/plugin_registry.h>

namespace Sable
{
  /**
   * Where the grains are at t = 0: a solid fraction as a function of the
   * position. The simulator averages it over each cell (on a sub-grid of
   * points), so a region boundary inside a cell gives a partly filled cell.
   */
  template <int dim>
  class InitialCondition
  {
  public:
    virtual ~InitialCondition() = default;

    /** Read the entries of this plugin. */
    virtual void
    parse_parameters(dealii::ParameterHandler &prm) = 0;

    /** phi_s at @p x (dimensionless). */
    virtual double
    solid_fraction(const dealii::Point<dim> &x) const = 0;
  };

  /** The entries of "Initial condition" common to every plugin. */
  struct InitialConditionParameters
  {
    /** Declare "Initial condition", the plugin choice and each plugin. */
    static void
    declare_parameters(dealii::ParameterHandler &prm);
  };
} // namespace Sable

#endif
