#ifndef sable_coupling_interphase_h
#define sable_coupling_interphase_h

#include <deal.II/base/parameter_handler.h>
#include <deal.II/base/tensor.h>

#include <sable/core/parameters.h>
#include <sable/core/state.h>
#include <sable/drag/drag_law.h>
#include <sable/fluid/fluid_solver.h>
#include <sable/granular/granular_solver.h>
#include <sable/mesh/finite_volume_geometry.h>

#include <memory>
#include <string>
#include <vector>

namespace Sable
{
  /**
   * The exchange between the phases, cell by cell: what the fluid sees of
   * the grains (porosity, drag coefficient, grain velocity, d(phi_s)/dt) and
   * what the grains feel of the fluid (implicit drag toward its velocity and
   * its pressure). The drag coefficient beta comes from the drag law at the
   * slip of the last step (v_f^n - v_s^n), so each phase treats the drag
   * implicitly in its own velocity; doc/theory.md gives the order.
   */
  template <int dim>
  class Interphase
  {
  public:
    /** Declare subsection "Drag model" and its plugins. */
    static void
    declare_parameters(dealii::ParameterHandler &prm);

    /** Read it. */
    void
    parse_parameters(dealii::ParameterHandler &prm, const RunParameters &run);

    /** Take the cell averages of the fluid's current solution. */
    void
    update_fluid(const FluidSolver<dim> &fluid);

    /** The porosity, beta, v_s and d(phi_s)/dt of @p state for the fluid. */
    void
    fluid_data(const FiniteVolumeGeometry<dim> &geometry,
               const State<dim>                &state,
               FluidCellData<dim>              &data) const;

    /** The fluid's forces on the grains of @p state. */
    void
    granular_forcing(const FiniteVolumeGeometry<dim> &geometry,
                     const State<dim>                &state,
                     InterphaseForcing<dim>          &forcing) const;

    /**
     * The Stokes relaxation time of one grain, rho_s d_s^2 / (18 mu_f), in s
     * (the source paper writes it without the 1/18).
     */
    double
    relaxation_time() const
    {
      return run.grain_density * run.grain_diameter * run.grain_diameter /
             (18. * run.fluid_viscosity);
    }

    /** The cached cell averages of the fluid velocity, by
     * active_cell_index (owned and ghost cells). */
    const std::vector<dealii::Tensor<1, dim>> &
    fluid_cell_velocity() const
    {
      return fluid_velocity;
    }

    /** The drag law, in words. */
    std::string
    describe() const
    {
      return drag->describe();
    }

  private:
    double
    beta(const double phi_s, const double slip) const;

    RunParameters                       run;
    std::unique_ptr<DragLaw<dim>>       drag;
    std::vector<dealii::Tensor<1, dim>> fluid_velocity, pressure_gradient;
    std::vector<double>                 fluid_pressure;
  };
} // namespace Sable

#endif
