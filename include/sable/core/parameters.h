#ifndef sable_core_parameters_h
#define sable_core_parameters_h

#include <deal.II/base/parameter_handler.h>
#include <deal.II/base/point.h>
#include <deal.II/base/tensor.h>

#include <string>
#include <vector>

namespace Sable
{
  /** The output formats for fields. */
  enum class OutputFormat
  {
    vtu,
    hdf5,
    none
  };

  /**
   * The run-wide settings that no single concern owns: dimension, material,
   * time stepping, output. Each concern declares and parses its own entries;
   * this struct holds only the shared ones.
   */
  struct RunParameters
  {
    /** Declare the shared entries. */
    static void
    declare_parameters(dealii::ParameterHandler &prm);

    /** Read the shared entries; @p dim selects the default gravity direction.
     */
    void
    parse_parameters(dealii::ParameterHandler &prm, const unsigned int dim);

    unsigned int dimension = 2;
    std::string  case_name;
    std::string  output_directory;
    bool         testing = false;

    // Time stepping.
    double       end_time          = 1.0;
    unsigned int max_steps         = 1000000;
    double       max_time_step     = 1e-3;
    double       cfl_number        = 0.5;
    unsigned int progress_interval = 50;
    double       min_time_step     = 1e-9;
    unsigned int max_retries       = 4;
    double       retry_factor      = 0.25;

    // Material.
    double              grain_density   = 2500.;
    double              grain_diameter  = 1e-3;
    double              fluid_density   = 0.;
    double              fluid_viscosity = 1.8e-5;
    double              phi_max         = 0.6;
    std::vector<double> gravity;
    double              gravity_magnitude = 9.81;

    // Output.
    OutputFormat output_format   = OutputFormat::vtu;
    double       output_interval = 0.1;
  };

  /**
   * The gravity the grains feel: g less the buoyancy of a fluid at
   * hydrostatic rest, (1 - rho_f / rho_s) g, in m/s^2.
   */
  template <int dim>
  dealii::Tensor<1, dim>
  buoyant_gravity(const RunParameters &run)
  {
    dealii::Tensor<1, dim> g;
    for (unsigned int d = 0; d < dim; ++d)
      g[d] = (1. - run.fluid_density / run.grain_density) * run.gravity[d];
    return g;
  }

  /**
   * Read a parameter file into @p prm and then apply the command-line
   * overrides, each of the form "Subsection/Sub/Entry=value". Throws with a
   * message naming the file, the line or the entry that is wrong.
   */
  void
  read_parameters(dealii::ParameterHandler       &prm,
                  const std::string              &filename,
                  const std::vector<std::string> &overrides);

  /** Read the entry "Dimension" from a file without declaring the rest. */
  unsigned int
  read_dimension(dealii::ParameterHandler &prm);

  /** Parse a comma-separated list of doubles of length @p n (entry @p what). */
  std::vector<double>
  parse_doubles(const std::string &text,
                const unsigned int n,
                const std::string &what);

  /** Parse a comma-separated list of boundary ids (possibly empty). */
  std::vector<unsigned int>
  parse_ids(const std::string &text, const std::string &what);

  /** Parse a point of dimension @p dim from a comma-separated list. */
  template <int dim>
  dealii::Point<dim>
  parse_point(const std::string &text, const std::string &what)
  {
    const auto         v = parse_doubles(text, dim, what);
    dealii::Point<dim> p;
    for (unsigned int d = 0; d < dim; ++d)
      p[d] = v[d];
    return p;
  }
} // namespace Sable

#endif
