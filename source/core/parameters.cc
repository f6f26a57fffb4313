#include <deal.II/base/exceptions.h>
#include <deal.II/base/utilities.h>

#include <sable/core/parameters.h>

#include <fstream>
#include <sstream>

namespace Sable
{
  using namespace dealii;

  void
  RunParameters::declare_parameters(ParameterHandler &prm)
  {
    prm.declare_entry("Dimension",
                      "2",
                      Patterns::Integer(2, 3),
                      "Space dimension of the run: 2 or 3.");
    prm.declare_entry("Case name",
                      "unnamed",
                      Patterns::Anything(),
                      "A name for the run, printed in the banner.");
    prm.declare_entry("Output directory",
                      "output-sable",
                      Patterns::DirectoryName(),
                      "Folder for the fields and statistics.csv. "
                      "Created if missing; files of an earlier run in it are "
                      "overwritten only when the new run writes them.");
    prm.declare_entry("Testing",
                      "false",
                      Patterns::Bool(),
                      "Write the compact file 'output' in the working "
                      "directory for the test suite: six significant digits, "
                      "no timings, paths or dates.");

    prm.enter_subsection("Time stepping");
    {
      prm.declare_entry("End time",
                        "1",
                        Patterns::Double(0.),
                        "Simulated time at which the run stops, in s.");
      prm.declare_entry("Maximum number of steps",
                        "1000000",
                        Patterns::Integer(0),
                        "The run stops after this many steps.");
      prm.declare_entry("Maximum time step",
                        "1e-3",
                        Patterns::Double(1e-12),
                        "Upper bound on the time step, in s.");
      prm.declare_entry("CFL number",
                        "0.5",
                        Patterns::Double(1e-6, 1.),
                        "dt <= CFL * h / (|v_s| + |g| dt_max) in every cell "
                        "that holds grains (dimensionless, at most 1).");
      prm.declare_entry("Progress interval",
                        "50",
                        Patterns::Integer(1),
                        "A progress line on screen every this many steps.");
      prm.declare_entry("Minimum time step",
                        "1e-9",
                        Patterns::Double(0.),
                        "A time step below this (in s) has collapsed: the "
                        "run ends with a message, a checkpoint and an output "
                        "of the last good state.");
      prm.declare_entry("Maximum step retries",
                        "4",
                        Patterns::Integer(0, 50),
                        "A step that fails (a NaN or Inf in a field, a QP "
                        "that does not converge) is repeated from the last "
                        "good state with a smaller time step up to this many "
                        "times; past it the run ends with a message, a "
                        "checkpoint and an output of the last good state.");
      prm.declare_entry("Retry time step factor",
                        "0.25",
                        Patterns::Double(1e-3, 0.9),
                        "Each retry multiplies the time step by this; every "
                        "good step after it doubles the factor back up to 1.");
    }
    prm.leave_subsection();

    prm.enter_subsection("Material");
    {
      prm.declare_entry("Grain density",
                        "2500",
                        Patterns::Double(1e-6),
                        "Density of the grain material rho_s, in kg/m^3.");
      prm.declare_entry("Grain diameter",
                        "0.001",
                        Patterns::Double(1e-9),
                        "Diameter of the grains d_s, in m (used by the mu(I) "
                        "rheology and by the drag laws).");
      prm.declare_entry("Fluid density",
                        "0",
                        Patterns::Double(0.),
                        "Density of the interstitial fluid rho_f, in kg/m^3. "
                        "Without a fluid solver it only adds the buoyancy "
                        "-phi_s rho_f g of a fluid at hydrostatic rest.");
      prm.declare_entry("Fluid viscosity",
                        "1.8e-5",
                        Patterns::Double(1e-12),
                        "Dynamic viscosity of the fluid mu_f, in Pa s (air "
                        "1.8e-5, water 1e-3): used by the fluid solver, the "
                        "drag laws and the Stokes number.");
      prm.declare_entry("Maximum packing fraction",
                        "0.6",
                        Patterns::Double(0.01, 1.),
                        "phi_max: the grains never pack denser than this "
                        "solid volume fraction (dimensionless).");
      prm.declare_entry("Gravity magnitude",
                        "9.81",
                        Patterns::Double(0.),
                        "|g|, in m/s^2.");
      prm.declare_entry("Gravity direction",
                        "",
                        Patterns::Anything(),
                        "Comma-separated direction of gravity (normalised). "
                        "Empty: -e_y in 2D, -e_z in 3D.");
    }
    prm.leave_subsection();

    prm.enter_subsection("Output");
    {
      prm.declare_entry("Format",
                        "vtu",
                        Patterns::Selection("vtu|hdf5|none"),
                        "Field output: vtu (pvtu per output time plus a .pvd "
                        "index), hdf5 (HDF5 plus an XDMF index), or none.");
      prm.declare_entry("Output interval",
                        "0.1",
                        Patterns::Double(0.),
                        "Simulated time between field outputs, in s (0: every "
                        "step).");
    }
    prm.leave_subsection();
  }

  void
  RunParameters::parse_parameters(ParameterHandler &prm, const unsigned int dim)
  {
    dimension        = prm.get_integer("Dimension");
    case_name        = prm.get("Case name");
    output_directory = prm.get("Output directory");
    testing          = prm.get_bool("Testing");

    prm.enter_subsection("Time stepping");
    end_time          = prm.get_double("End time");
    max_steps         = prm.get_integer("Maximum number of steps");
    max_time_step     = prm.get_double("Maximum time step");
    cfl_number        = prm.get_double("CFL number");
    progress_interval = prm.get_integer("Progress interval");
    min_time_step     = prm.get_double("Minimum time step");
    max_retries       = prm.get_integer("Maximum step retries");
    retry_factor      = prm.get_double("Retry time step factor");
    AssertThrow(min_time_step < max_time_step,
                ExcMessage("Time stepping/Minimum time step = " +
                           std::to_string(min_time_step) +
                           " must be below Maximum time step = " +
                           std::to_string(max_time_step) + "."));
    prm.leave_subsection();

    prm.enter_subsection("Material");
    grain_density               = prm.get_double("Grain density");
    grain_diameter              = prm.get_double("Grain diameter");
    fluid_density               = prm.get_double("Fluid density");
    fluid_viscosity             = prm.get_double("Fluid viscosity");
    phi_max                     = prm.get_double("Maximum packing fraction");
    gravity_magnitude           = prm.get_double("Gravity magnitude");
    const std::string direction = prm.get("Gravity direction");
    gravity.assign(dim, 0.);
    if (Utilities::trim(direction).empty())
      gravity[dim - 1] = -1.;
    else
      gravity = parse_doubles(direction, dim, "Material/Gravity direction");
    double norm = 0;
    for (const double g : gravity)
      norm += g * g;
    AssertThrow(norm > 0,
                ExcMessage("Material/Gravity direction must not be zero."));
    for (double &g : gravity)
      g *= gravity_magnitude / std::sqrt(norm);
    AssertThrow(fluid_density < grain_density,
                ExcMessage("Material/Fluid density must be below the grain "
                           "density: the grains would float."));
    prm.leave_subsection();

    prm.enter_subsection("Output");
    const std::string format = prm.get("Format");
    output_format            = format == "vtu"  ? OutputFormat::vtu :
                               format == "hdf5" ? OutputFormat::hdf5 :
                                                  OutputFormat::none;
    output_interval          = prm.get_double("Output interval");
    prm.leave_subsection();
  }

  void
  read_parameters(ParameterHandler               &prm,
                  const std::string              &filename,
                  const std::vector<std::string> &overrides)
  {
    {
      std::ifstream in(filename);
      AssertThrow(in,
                  ExcMessage("Cannot open the parameter file <" + filename +
                             ">."));
    }
    prm.parse_input(filename,
                    "",
                    /*skip_undefined=*/false,
                    /*assert_mandatory_entries_are_found=*/false);

    for (const std::string &o : overrides)
      {
        const auto eq = o.find('=');
        AssertThrow(eq != std::string::npos,
                    ExcMessage("A --set needs the form "
                               "\"Subsection/Entry=value\", not <" +
                               o + ">."));
        const std::vector<std::string> path =
          Utilities::split_string_list(o.substr(0, eq), '/');
        AssertThrow(!path.empty(),
                    ExcMessage("Empty entry name in --set <" + o + ">."));
        for (unsigned int i = 0; i + 1 < path.size(); ++i)
          prm.enter_subsection(path[i]);
        try
          {
            prm.set(path.back(), Utilities::trim(o.substr(eq + 1)));
          }
        catch (const ExceptionBase &e)
          {
            std::ostringstream why;
            e.print_info(why);
            AssertThrow(false,
                        ExcMessage("The override --set <" + o +
                                   "> does not name a valid entry and "
                                   "value: " +
                                   Utilities::trim(why.str())));
          }
        for (unsigned int i = 0; i + 1 < path.size(); ++i)
          prm.leave_subsection();
      }
  }

  unsigned int
  read_dimension(ParameterHandler &prm)
  {
    return prm.get_integer("Dimension");
  }

  std::vector<double>
  parse_doubles(const std::string &text,
                const unsigned int n,
                const std::string &what)
  {
    const auto parts = Utilities::split_string_list(text, ',');
    AssertThrow(parts.size() == n,
                ExcMessage("The entry " + what + " needs " + std::to_string(n) +
                           " comma-separated numbers, "
                           "not <" +
                           text + ">."));
    std::vector<double> out;
    for (const auto &p : parts)
      {
        try
          {
            out.push_back(Utilities::string_to_double(p));
          }
        catch (...)
          {
            AssertThrow(false,
                        ExcMessage("The entry " + what + ": <" + p +
                                   "> is not a number."));
          }
      }
    return out;
  }

  std::vector<unsigned int>
  parse_ids(const std::string &text, const std::string &what)
  {
    std::vector<unsigned int> out;
    for (const auto &p : Utilities::split_string_list(text, ','))
      {
        int id = -1;
        try
          {
            id = Utilities::string_to_int(p);
          }
        catch (...)
          {}
        AssertThrow(id >= 0,
                    ExcMessage("The entry " + what + ": <" + p +
                               "> is not a boundary id (a number >= 0)."));
        out.push_back(static_cast<unsigned int>(id));
      }
    return out;
  }
} // namespace Sable
