#ifndef sable_io_postprocessor_h
#define sable_io_postprocessor_h

#include <deal.II/base/parameter_handler.h>

#include <sable/core/archive.h>
#include <sable/core/parameters.h>
#include <sable/core/plugin_registry.h>
#include <sable/core/state.h>
#include <sable/core/statistics.h>
#include <sable/mesh/finite_volume_geometry.h>

#include <ostream>

namespace Sable
{
  /** What a postprocessor sees after each step. */
  template <int dim>
  struct StepContext
  {
    const FiniteVolumeGeometry<dim> &geometry;
    const State<dim>                &state;
    const RunParameters             &run;
    /** p_ref = phi_max rho_s |g| H, in Pa. */
    double p_ref;
    /** Solid volume now and before the step, in m^3. */
    double solid_volume, previous_solid_volume;
    /** Solid volume that entered minus what left in the step, in m^3. */
    double boundary_exchange;
    /** Complementarity residual of the step's QP and its tolerance. */
    double qp_residual, qp_tolerance;
    /**
     * max |phi^{n+1} - (phi~ - A p / V)|: the transported field against what
     * the QP constrained (invariant 6).
     */
    double transport_mismatch;
    /** The fluid's cell-averaged velocity by active_cell_index (owned
     * cells), or nullptr without a fluid. */
    const std::vector<dealii::Tensor<1, dim>> *fluid_velocity = nullptr;
    /** The eddy viscosity nu_t by active_cell_index (owned cells), or
     * nullptr without a turbulence model. */
    const std::vector<double> *eddy_viscosity = nullptr;
  };

  /**
   * A postprocessor: after each step it adds columns to the statistics and
   * checks its own bounds (throwing with a message that names the bound,
   * which ends the run with a non-zero exit); at the end it writes a short
   * summary for the test suite's 'output' file.
   */
  template <int dim>
  class Postprocessor
  {
  public:
    virtual ~Postprocessor() = default;

    /** Read the entries of this postprocessor. */
    virtual void
    parse_parameters(dealii::ParameterHandler &prm) = 0;

    /** Evaluate after a step (and once at t = 0). */
    virtual void
    execute(const StepContext<dim> &context, Statistics &statistics) = 0;

    /** The summary, six significant digits, no timings or paths. */
    virtual void
    summary(std::ostream &out) const = 0;

    /**
     * Save or load the running state (worst values so far, windows, last
     * measurements) for a checkpoint, so that a restarted run reports what
     * an uninterrupted one would.
     */
    virtual void
    serialize(Archive &archive) = 0;

    /**
     * Called once when the run reaches its end (not when it fails): write
     * files that describe the final state. Most postprocessors have none.
     */
    virtual void
    end_of_run(const StepContext<dim> &context)
    {
      (void)context;
    }
  };

  /** Declare "Postprocess": the list of postprocessors and each one. */
  void
  declare_postprocessor_parameters(dealii::ParameterHandler &prm);
} // namespace Sable

#endif
