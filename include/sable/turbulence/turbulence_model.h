#ifndef sable_turbulence_turbulence_model_h
#define sable_turbulence_turbulence_model_h

#include <deal.II/base/parameter_handler.h>
#include <deal.II/base/tensor.h>

#include <sable/core/parameters.h>
#include <sable/core/plugin_registry.h>
#include <sable/core/state.h>
#include <sable/mesh/finite_volume_geometry.h>
#include <sable/turbulence/wall_law.h>

#include <memory>
#include <string>
#include <vector>

namespace Sable
{
  /** What a boundary is for the fluid (and so for k and epsilon). */
  enum class FluidBoundary
  {
    /** Given velocity: the inflow brings its own k and epsilon. */
    inlet,
    /** Zero traction: the flow leaves with what it carries. */
    outlet,
    /** v.n = 0 without shear: no flux of k or epsilon. */
    slip,
    /** A wall: no slip, or the wall function where the model has one. */
    wall
  };

  /**
   * What a turbulence model needs of the fluid after its step, on the cells
   * and faces of the cell-wise (DG0) discretisation.
   */
  template <int dim>
  struct TurbulenceInput
  {
    /** Cell averages of the fluid velocity, by active_cell_index (owned and
     * ghost cells), in m/s: the interphase's cache of them, not a copy. */
    const std::vector<dealii::Tensor<1, dim>> *cell_velocity = nullptr;
    /** Cell averages of 2 S:S (S the strain rate), by active_cell_index
     * (owned cells), in 1/s^2. */
    std::vector<double> strain_rate_squared;
    /** Per entry of FiniteVolumeGeometry::boundary_faces: the fluid velocity
     * averaged over the face, in m/s. */
    std::vector<dealii::Tensor<1, dim>> face_velocity;
    /** Per entry of FiniteVolumeGeometry::boundary_faces: the velocity of
     * the wall (zero elsewhere), in m/s. */
    std::vector<dealii::Tensor<1, dim>> wall_velocity;
    /** Per entry of FiniteVolumeGeometry::boundary_faces: its kind. */
    std::vector<FluidBoundary> face_kind;
  };

  /** How the last turbulence step went, for the statistics. */
  struct TurbulenceResult
  {
    /** Linear iterations of the k and the epsilon solve (summed). */
    unsigned int iterations = 0;
    /** Cells where a solve gave a value below the floor (round-off of the
     * iterative solver only: the discrete operator is an M-matrix). */
    unsigned int floored_cells = 0;
    /** The smallest and largest y+ = delta u_tau / nu on the walls. */
    double y_plus_min = 0, y_plus_max = 0;
    /** The largest nu_t / nu_f. */
    double      max_viscosity_ratio = 0;
    bool        converged           = true;
    std::string note;
  };

  /**
   * A turbulence model for the fluid: the eddy viscosity nu_t that the
   * fluid's momentum equation adds to nu_f, the transport of the model's own
   * fields (kept in State, cell-wise) and the treatment of walls. Chosen with
   * "Turbulence/Model name".
   */
  template <int dim>
  class TurbulenceModel
  {
  public:
    virtual ~TurbulenceModel() = default;

    /** Read the entries of this model from its own subsection. */
    virtual void
    parse_parameters(dealii::ParameterHandler &prm,
                     const RunParameters      &run) = 0;

    /** One line for the banner. */
    virtual std::string
    describe() const = 0;

    /**
     * The wall function the fluid applies on its walls, or nullptr for
     * no-slip walls (a resolved boundary layer).
     */
    virtual const WallLaw *
    wall_law() const = 0;

    /** Set the model's fields of @p state at the start of a run. */
    virtual void
    set_initial_condition(const FiniteVolumeGeometry<dim> &geometry,
                          State<dim>                      &state) const = 0;

    /**
     * Advance the model's fields of @p state over @p dt with the fluid of
     * @p input (already at the end of the step); ghosts are not updated.
     */
    virtual TurbulenceResult
    advance(const double                     dt,
            const FiniteVolumeGeometry<dim> &geometry,
            const TurbulenceInput<dim>      &input,
            State<dim>                      &state) = 0;

    /**
     * nu_t (m^2/s) of @p state, by active_cell_index, on the owned cells
     * (zero elsewhere).
     */
    virtual void
    eddy_viscosity(const FiniteVolumeGeometry<dim> &geometry,
                   const State<dim>                &state,
                   std::vector<double>             &nu_t) const = 0;
  };

  /** Declare subsection "Turbulence" and the entries of every model. */
  void
  declare_turbulence_parameters(dealii::ParameterHandler &prm);

  /** The model that subsection "Turbulence" names, with its entries read. */
  template <int dim>
  std::unique_ptr<TurbulenceModel<dim>>
  create_turbulence_model(dealii::ParameterHandler &prm,
                          const RunParameters      &run);
} // namespace Sable

#endif
