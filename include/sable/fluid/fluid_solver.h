#ifndef sable_fluid_fluid_solver_h
#define sable_fluid_fluid_solver_h

#include <deal.II/base/function.h>
#include <deal.II/base/index_set.h>
#include <deal.II/base/parameter_handler.h>
#include <deal.II/base/tensor.h>
#include <deal.II/distributed/solution_transfer.h>
#include <deal.II/distributed/tria.h>
#include <deal.II/dofs/dof_handler.h>
#include <deal.II/fe/fe_system.h>
#include <deal.II/lac/affine_constraints.h>
#include <deal.II/lac/trilinos_block_sparse_matrix.h>
#include <deal.II/lac/trilinos_parallel_block_vector.h>
#include <deal.II/numerics/data_out.h>

#include <sable/core/parameters.h>
#include <sable/mesh/finite_volume_geometry.h>
#include <sable/mesh/geometry.h>
#include <sable/turbulence/turbulence_model.h>
#include <sable/turbulence/wall_law.h>

#include <memory>
#include <string>
#include <vector>

namespace Sable
{
  /**
   * What the fluid sees of the grains, per active cell (indexed by
   * active_cell_index, valid on the locally owned cells): the porosity
   * phi = 1 - phi_s, the drag coefficient beta, the grain velocity and the
   * rate d(phi_s)/dt of the last granular step. The cells are the grains'
   * (DG0), so these are constant on each cell.
   */
  template <int dim>
  struct FluidCellData
  {
    std::vector<double>                 porosity;
    std::vector<double>                 drag;
    std::vector<double>                 solid_rate;
    std::vector<dealii::Tensor<1, dim>> grain_velocity;
    /** The turbulence model's eddy viscosity nu_t, in m^2/s. */
    std::vector<double> eddy_viscosity;

    /** Size for @p n active cells: clear laminar fluid, no grains. */
    void
    reinit(const unsigned int n)
    {
      porosity.assign(n, 1.);
      drag.assign(n, 0.);
      solid_rate.assign(n, 0.);
      grain_velocity.assign(n, dealii::Tensor<1, dim>());
      eddy_viscosity.assign(n, 0.);
    }
  };

  /**
   * Functions that replace the cell data, for verification with
   * manufactured solutions: a smooth porosity, a body force (dim
   * components, N/m^3) and a mass source (the right-hand side of
   * div(phi v) = s, 1/s). Null members are not used.
   */
  template <int dim>
  struct FluidVerificationData
  {
    const dealii::Function<dim> *porosity    = nullptr;
    const dealii::Function<dim> *body_force  = nullptr;
    const dealii::Function<dim> *mass_source = nullptr;
    /** Velocity on every boundary (dim components), instead of the walls'. */
    const dealii::Function<dim> *boundary_velocity = nullptr;
  };

  /** How the last fluid solve went. */
  struct FluidResult
  {
    unsigned int linear_iterations = 0;
    /** Inner GMRES iterations on the velocity block (expensive stage). */
    unsigned int inner_iterations  = 0;
    unsigned int picard_iterations = 0;
    double       residual          = 0;
    bool         converged         = true;
    std::string  note;
  };

  /**
   * The fluid: porosity-weighted ("VANS") incompressible Navier-Stokes on the
   * grains' mesh, with continuous Taylor-Hood elements (Q2 velocity, Q1
   * pressure):
   *
   *   phi rho_f (dv/dt + v.grad v) + phi grad p - div(phi tau)
   *     = beta (v_s - v),
   *   div(phi v) = d(phi_s)/dt,
   *
   * tau = (mu_f + rho_f nu_t) (grad v + grad v^T - 2/3 div v I), nu_t the
   * turbulence model's eddy viscosity (zero when laminar). With a wall law,
   * the walls are slip boundaries under the wall shear of the law (see
   * WallLaw). p is the pressure less the
   * hydrostatic part rho_f g.x, so gravity does not appear and the grains
   * feel the buoyancy of the hydrostatic part through their reduced gravity
   * (1 - rho_f / rho_s) g. One time step is backward Euler with the
   * advection linearised about the last velocity (Oseen) and the drag
   * implicit in v; the saddle-point system is solved by FGMRES with a block
   * triangular preconditioner: AMG on the velocity block and, for the Schur
   * complement, the sum of an AMG on the pressure Laplacian weighted by
   * phi^2 / (phi rho_f / dt + beta) and the lumped pressure mass weighted by
   * phi / mu_f (Cahouet-Chabard, extended to the drag). The continuity
   * equation is used in its weak form -(phi v, grad q) + <q, phi v.n> =
   * (s, q), which needs no derivative of the cell-wise porosity. See
   * doc/theory.md.
   */
  template <int dim>
  class FluidSolver
  {
  public:
    FluidSolver();

    /** Declare the entries of subsection "Fluid". */
    static void
    declare_parameters(dealii::ParameterHandler &prm);

    /** Read them; @p run gives rho_f and mu_f. */
    void
    parse_parameters(dealii::ParameterHandler &prm, const RunParameters &run);

    /** Whether the run solves for the fluid. */
    bool
    enabled() const
    {
      return enable;
    }

    /**
     * Distribute the DoFs on the current mesh of @p tria and size the
     * matrices; the solution is zero (or what a pending mesh transfer brings).
     * @p bc gives the wall velocities.
     */
    void
    setup(const dealii::parallel::distributed::Triangulation<dim> &tria,
          const BoundaryConditions<dim>                           &bc);

    /**
     * One step of length @p dt to time @p time with the grains in @p data;
     * dt = 0 solves the steady problem by Picard iteration.
     */
    FluidResult
    solve(const double                      dt,
          const double                      time,
          const FluidCellData<dim>         &data,
          const FluidVerificationData<dim> &verification = {});

    /**
     * Per active cell (by active_cell_index, on the owned and ghost cells):
     * the cell averages of v, of p and of grad p.
     */
    void
    cell_averages(std::vector<dealii::Tensor<1, dim>> &velocity,
                  std::vector<double>                 &pressure,
                  std::vector<dealii::Tensor<1, dim>> &pressure_gradient) const;

    /**
     * Use the wall function @p law on the walls (nullptr: no-slip walls).
     * The object must outlive the solver's use of it.
     */
    void
    set_wall_law(const WallLaw *law)
    {
      wall_law = law;
    }

    /** What the boundary @p id is for the fluid. */
    FluidBoundary
    boundary_kind(const dealii::types::boundary_id id) const;

    /**
     * What a turbulence model needs of the current solution, on the cells and
     * boundary faces of @p geometry (the same mesh): the strain rates and the
     * face velocities (the cell velocities come from the interphase's
     * cache).
     */
    void
    turbulence_input(const FiniteVolumeGeometry<dim> &geometry,
                     TurbulenceInput<dim>            &input) const;

    /** The largest fluid speed, in m/s (MPI maximum). */
    double
    max_speed() const;

    /**
     * Integrals over the boundary @p id: its area (m^2, m in 2D), the mean
     * pressure p on it (Pa) and the volume flux of fluid out of it,
     * int phi v.n (m^3/s, m^2/s in 2D), all MPI sums.
     */
    void
    boundary_integrals(const dealii::types::boundary_id id,
                       const FluidCellData<dim>        &data,
                       double                          &area,
                       double                          &mean_pressure,
                       double                          &outflux) const;

    /**
     * L2 errors of the velocity and of the (mean-free) pressure, and the H1
     * seminorm error of the velocity, against @p exact (dim + 1 components:
     * velocity, then pressure).
     */
    std::vector<double>
    errors(const dealii::Function<dim> &exact) const;

    /** Add v_f (vector) and p_f to @p data_out. */
    void
    add_output(dealii::DataOut<dim> &data_out) const;

    /** Attach the solution to the next mesh change (refinement, repartition).
     */
    void
    prepare_for_mesh_change();
    /** After the mesh change and setup(): interpolate the attached solution. */
    void
    finish_mesh_change();
    /** Attach the solution to the next Triangulation::save(). */
    void
    prepare_for_serialization();
    /** After Triangulation::load() and setup(): read the solution. */
    void
    deserialize();

    /** Keep a copy of the solution, to repeat a step that fails. */
    void
    remember()
    {
      saved = solution;
    }
    /** Go back to the copy remember() kept. */
    void
    restore()
    {
      solution = saved;
    }
    /** Drop the transfer object after Triangulation::save(). */
    void
    end_serialization()
    {
      transfer.reset();
    }

    /** The DoFs (for tests). */
    const dealii::DoFHandler<dim> &
    get_dof_handler() const
    {
      return dof_handler;
    }

    /** Every boundary id the fluid entries name, to check they exist. */
    std::vector<unsigned int>
    named_ids() const
    {
      std::vector<unsigned int> ids = inlet_ids;
      ids.insert(ids.end(), outlet_ids.begin(), outlet_ids.end());
      ids.insert(ids.end(), slip_ids.begin(), slip_ids.end());
      return ids;
    }

    /** The ids of the inlet, outlet and slip boundaries, for messages. */
    std::string
    describe() const;

    double density = 0, viscosity = 1e-3;

  private:
    /** A SolutionTransfer of the current DoFs in `transfer`. */
    void
    make_transfer();
    void
    renumber_in_tree_order();
    void
    make_constraints(const double time, const FluidVerificationData<dim> &ver);
    void
    assemble(const double                      dt,
             const FluidCellData<dim>         &data,
             const FluidVerificationData<dim> &ver);
    unsigned int
    solve_linear(double &residual, bool &converged);

    bool                      enable = false;
    std::vector<unsigned int> inlet_ids, outlet_ids, slip_ids;
    std::string               inlet_expression;
    /** The imposed mean pressure gradient G: the momentum equation has
     * -phi (grad p + G). */
    dealii::Tensor<1, dim> driving_gradient;
    const WallLaw         *wall_law = nullptr;
    /** Whether the Schur complement approximation is pressure
     * convection-diffusion (else Cahouet-Chabard). */
    bool pcd = false;
    /** FGMRES iterations with the cheap preconditioner. */
    unsigned int cheap_iterations = 30;
    /** Inner GMRES iterations of the last solve (expensive stage). */
    unsigned int inner_iterations = 0;
    double       tolerance        = 1e-8;
    unsigned int max_iterations   = 500;
    unsigned int max_picard       = 30;
    double       picard_tolerance = 1e-9;
    bool         pinned_pressure  = false;
    /** Whether the Schur approximation has its Laplacian part. */
    bool has_laplace = false;

    const dealii::parallel::distributed::Triangulation<dim> *tria = nullptr;
    const BoundaryConditions<dim>                           *bc   = nullptr;
    dealii::FESystem<dim>                                    fe;
    dealii::DoFHandler<dim>                                  dof_handler;
    /** The locally owned cells, in tree order. */
    std::vector<typename dealii::DoFHandler<dim>::active_cell_iterator>
                                      owned_cells;
    std::vector<dealii::IndexSet>     owned_partitioning, relevant_partitioning;
    dealii::IndexSet                  relevant_dofs;
    dealii::AffineConstraints<double> constraints, schur_constraints;

    /** The system; the preconditioner's pressure Laplacian; with PCD its
     * pressure convection-diffusion operator F_p (pressure block only). */
    dealii::TrilinosWrappers::BlockSparseMatrix matrix, preconditioner_matrix,
      pcd_matrix;
    dealii::TrilinosWrappers::MPI::BlockVector rhs, lumped_mass;
    /** The solution with ghosts (v^n before a step, v^{n+1} after). */
    dealii::TrilinosWrappers::MPI::BlockVector solution;
    /** v^n during a step (Picard iterations change solution). */
    dealii::TrilinosWrappers::MPI::BlockVector old_solution;
    /** The copy of remember(). */
    dealii::TrilinosWrappers::MPI::BlockVector saved;

    std::unique_ptr<dealii::parallel::distributed::SolutionTransfer<
      dim,
      dealii::TrilinosWrappers::MPI::BlockVector>>
      transfer;
  };
} // namespace Sable

#endif
