#include <deal.II/base/function_parser.h>

#include <sable/core/parameters.h>
#include <sable/granular/initial_condition.h>

namespace Sable
{
  using namespace dealii;

  void
  InitialConditionParameters::declare_parameters(ParameterHandler &prm)
  {
    using Registry = PluginRegistry<InitialCondition<2>>;
    prm.enter_subsection("Initial condition");
    prm.declare_entry("Model name",
                      "box",
                      Patterns::Selection(Registry::names()),
                      "Where the grains are at t = 0:" +
                        Registry::descriptions());
    prm.declare_entry("Initial velocity",
                      "",
                      Patterns::Anything(),
                      "Velocity of the grains at t = 0, in m/s "
                      "(dim comma-separated components; empty: at rest).");
    prm.declare_entry("Samples per direction",
                      "8",
                      Patterns::Integer(1, 64),
                      "Points per cell and direction on which phi_s is "
                      "averaged at t = 0.");
    Registry::declare_all(prm);
    prm.leave_subsection();
  }

  /** A box [lower, upper] filled at a given solid fraction. */
  template <int dim>
  class BoxRegion : public InitialCondition<dim>
  {
  public:
    /** Declare the entries of subsection "Box". */
    static void
    declare_parameters(ParameterHandler &prm)
    {
      prm.declare_entry("Lower corner",
                        "0,0,0",
                        Patterns::Anything(),
                        "Lower corner of the filled box, in m.");
      prm.declare_entry("Upper corner",
                        "1,0.5,1",
                        Patterns::Anything(),
                        "Upper corner of the filled box, in m.");
      prm.declare_entry("Solid fraction",
                        "0.6",
                        Patterns::Double(0., 1.),
                        "phi_s inside the box (dimensionless).");
    }

    void
    parse_parameters(ParameterHandler &prm) override
    {
      lower = parse_point3(prm.get("Lower corner"), "Lower corner");
      upper = parse_point3(prm.get("Upper corner"), "Upper corner");
      phi   = prm.get_double("Solid fraction");
    }

    double
    solid_fraction(const Point<dim> &x) const override
    {
      for (unsigned int d = 0; d < dim; ++d)
        if (x[d] < lower[d] || x[d] > upper[d])
          return 0;
      return phi;
    }

  private:
    static Point<dim>
    parse_point3(const std::string &s, const std::string &what)
    {
      auto v = Utilities::split_string_list(s);
      AssertThrow(v.size() >= dim,
                  ExcMessage("Initial condition/Box/" + what + " needs " +
                             std::to_string(dim) + " numbers."));
      v.resize(dim);
      std::string joined;
      for (const auto &e : v)
        joined += (joined.empty() ? "" : ",") + e;
      return parse_point<dim>(joined, "Initial condition/Box/" + what);
    }
    Point<dim> lower, upper;
    double     phi = 0.6;
  };

  /** A ball (disc in 2D) filled at a given solid fraction. */
  template <int dim>
  class BallRegion : public InitialCondition<dim>
  {
  public:
    /** Declare the entries of subsection "Ball". */
    static void
    declare_parameters(ParameterHandler &prm)
    {
      prm.declare_entry("Center",
                        "0.5,0.5,0.5",
                        Patterns::Anything(),
                        "Centre of the ball, in m (the first dim values).");
      prm.declare_entry("Radius",
                        "0.1",
                        Patterns::Double(0.),
                        "Radius of the ball, in m.");
      prm.declare_entry("Solid fraction",
                        "0.6",
                        Patterns::Double(0., 1.),
                        "phi_s inside the ball (dimensionless).");
    }

    void
    parse_parameters(ParameterHandler &prm) override
    {
      auto v = Utilities::split_string_list(prm.get("Center"));
      AssertThrow(v.size() >= dim,
                  ExcMessage("Initial condition/Ball/Center needs " +
                             std::to_string(dim) + " numbers."));
      for (unsigned int d = 0; d < dim; ++d)
        center[d] = Utilities::string_to_double(v[d]);
      radius = prm.get_double("Radius");
      phi    = prm.get_double("Solid fraction");
    }

    double
    solid_fraction(const Point<dim> &x) const override
    {
      return x.distance(center) <= radius ? phi : 0.;
    }

  private:
    Point<dim> center;
    double     radius = 0.1, phi = 0.6;
  };

  /** phi_s given by a muParser expression of x, y (, z). */
  template <int dim>
  class FunctionRegion : public InitialCondition<dim>
  {
  public:
    /** Declare the entries of subsection "Function". */
    static void
    declare_parameters(ParameterHandler &prm)
    {
      prm.declare_entry("Expression",
                        "0",
                        Patterns::Anything(),
                        "phi_s(x,y[,z]) as a muParser expression, for "
                        "example 'y < 0.3 ? 0.6 : 0'; clipped to "
                        "[0, phi_max] by the simulator.");
      prm.declare_entry("Constants",
                        "",
                        Patterns::Anything(),
                        "Constants for the expression, as 'a=1, b=2'.");
    }

    void
    parse_parameters(ParameterHandler &prm) override
    {
      std::map<std::string, double> constants;
      for (const auto &c :
           Utilities::split_string_list(prm.get("Constants"), ','))
        {
          const auto kv = Utilities::split_string_list(c, '=');
          AssertThrow(kv.size() == 2,
                      ExcMessage("Initial condition/Function/Constants: <" + c +
                                 "> is not of the form name=value."));
          constants[kv[0]] = Utilities::string_to_double(kv[1]);
        }
      const std::string vars = dim == 2 ? "x,y" : "x,y,z";
      try
        {
          function.initialize(vars, prm.get("Expression"), constants);
        }
      catch (const std::exception &e)
        {
          AssertThrow(false,
                      ExcMessage("Initial condition/Function/Expression: "
                                 "cannot parse <" +
                                 prm.get("Expression") + ">:\n" + e.what()));
        }
    }

    double
    solid_fraction(const Point<dim> &x) const override
    {
      return function.value(x);
    }

  private:
    FunctionParser<dim> function;
  };
} // namespace Sable

SABLE_REGISTER_PLUGIN(Sable::InitialCondition,
                      Sable::BoxRegion,
                      "box",
                      "a box between two corners at a given phi_s")
SABLE_REGISTER_PLUGIN(Sable::InitialCondition,
                      Sable::BallRegion,
                      "ball",
                      "a ball (disc in 2D) at a given phi_s")
SABLE_REGISTER_PLUGIN(Sable::InitialCondition,
                      Sable::FunctionRegion,
                      "function",
                      "phi_s from a muParser expression")
