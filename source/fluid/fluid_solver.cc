#include <deal.II/base/function_parser.h>
#include <deal.II/base/quadrature_lib.h>
#include <deal.II/base/utilities.h>
#include <deal.II/dofs/dof_renumbering.h>
#include <deal.II/dofs/dof_tools.h>
#include <deal.II/fe/fe_q.h>
#include <deal.II/fe/fe_values.h>
#include <deal.II/grid/grid_tools.h>
#include <deal.II/lac/block_sparsity_pattern.h>
#include <deal.II/lac/solver_control.h>
#include <deal.II/lac/solver_gmres.h>
#include <deal.II/lac/sparsity_tools.h>
#include <deal.II/lac/trilinos_precondition.h>
#include <deal.II/numerics/vector_tools.h>

#include <sable/core/statistics.h>
#include <sable/fluid/fluid_solver.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>

namespace Sable
{
  using namespace dealii;

  namespace
  {
    /** A velocity given point-wise, as dim + 1 components (pressure 0). */
    template <int dim>
    class VelocityFunction : public Function<dim>
    {
    public:
      explicit VelocityFunction(
        const std::function<Tensor<1, dim>(const Point<dim> &)> &f)
        : Function<dim>(dim + 1)
        , f(f)
      {}

      double
      value(const Point<dim> &p, const unsigned int component) const override
      {
        return component < dim ? f(p)[component] : 0.;
      }

      void
      vector_value(const Point<dim> &p, Vector<double> &v) const override
      {
        const Tensor<1, dim> u = f(p);
        for (unsigned int d = 0; d < dim; ++d)
          v[d] = u[d];
        v[dim] = 0;
      }

    private:
      std::function<Tensor<1, dim>(const Point<dim> &)> f;
    };

    /**
     * The block triangular preconditioner [A B^T; 0 -S]^{-1}: one AMG
     * V-cycle for A, and S^{-1} ~ M_w^{-1} + L_c^{-1} (lumped weighted mass
     * plus an AMG V-cycle on the weighted pressure Laplacian).
     */
    class BlockPreconditioner
    {
    public:
      BlockPreconditioner(const TrilinosWrappers::BlockSparseMatrix &matrix,
                          const TrilinosWrappers::PreconditionAMG   &amg_u,
                          const TrilinosWrappers::PreconditionAMG   *amg_p,
                          const TrilinosWrappers::MPI::Vector       &inv_mass,
                          const TrilinosWrappers::MPI::Vector       *mass,
                          const TrilinosWrappers::SparseMatrix      *fp)
        : matrix(matrix)
        , amg_u(amg_u)
        , amg_p(amg_p)
        , inv_mass(inv_mass)
        , mass(mass)
        , fp(fp)
        , tmp_u(matrix.block(0, 0).locally_owned_range_indices(),
                inv_mass.get_mpi_communicator())
        , tmp_p(inv_mass)
      {}

      void
      vmult(TrilinosWrappers::MPI::BlockVector       &dst,
            const TrilinosWrappers::MPI::BlockVector &src) const
      {
        if (fp)
          {
            // PCD: S^-1 ~ M^-1 F_p L^-1.
            amg_p->vmult(tmp_p, src.block(1));
            fp->vmult(dst.block(1), tmp_p);
            dst.block(1).scale(inv_mass);
          }
        else
          {
            // Cahouet-Chabard: S^-1 ~ M_w^-1 + L_c^-1.
            dst.block(1) = src.block(1);
            dst.block(1).scale(inv_mass);
            if (amg_p)
              {
                amg_p->vmult(tmp_p, src.block(1));
                dst.block(1) += tmp_p;
              }
          }
        dst.block(1) *= -1.;
        // A closed domain: keep the pressure correction mean-free.
        if (mass)
          dst.block(1).add(-(*mass * dst.block(1)) / total_mass);
        matrix.block(0, 1).vmult(tmp_u, dst.block(1));
        tmp_u.sadd(-1., 1., src.block(0));
        if (inner_tolerance > 0)
          {
            // The expensive variant: A solved to a relative tolerance by
            // GMRES with the AMG (FGMRES allows a preconditioner that
            // changes from one application to the next).
            SolverControl control(200, inner_tolerance * tmp_u.l2_norm());
            // Right preconditioning: the tolerance bounds the true residual.
            SolverGMRES<TrilinosWrappers::MPI::Vector> gmres(
              control,
              SolverGMRES<TrilinosWrappers::MPI::Vector>::AdditionalData(30,
                                                                         true));
            dst.block(0) = 0;
            try
              {
                gmres.solve(matrix.block(0, 0), dst.block(0), tmp_u, amg_u);
              }
            catch (const SolverControl::NoConvergence &)
              {
                // An inexact inner solve is still a preconditioner.
              }
            inner_iterations += control.last_step();
          }
        else
          amg_u.vmult(dst.block(0), tmp_u);
      }

    private:
      const TrilinosWrappers::BlockSparseMatrix &matrix;
      const TrilinosWrappers::PreconditionAMG   &amg_u;
      const TrilinosWrappers::PreconditionAMG   *amg_p;
      const TrilinosWrappers::MPI::Vector       &inv_mass;
      const TrilinosWrappers::MPI::Vector       *mass;
      const TrilinosWrappers::SparseMatrix      *fp;
      mutable TrilinosWrappers::MPI::Vector      tmp_u, tmp_p;

    public:
      /** The sum of the entries of *mass. */
      double total_mass = 1;
      /** If positive, solve A to this relative tolerance instead of one
       * AMG V-cycle. */
      double inner_tolerance = 0;
      /** The inner GMRES iterations so far. */
      mutable unsigned int inner_iterations = 0;
    };

    std::string
    list(const std::vector<unsigned int> &ids)
    {
      std::string s;
      for (const unsigned int i : ids)
        s += (s.empty() ? "" : ", ") + std::to_string(i);
      return s.empty() ? "none" : s;
    }
  } // namespace

  template <int dim>
  FluidSolver<dim>::FluidSolver()
    : fe(FE_Q<dim>(2), dim, FE_Q<dim>(1), 1)
  {}

  template <int dim>
  void
  FluidSolver<dim>::declare_parameters(ParameterHandler &prm)
  {
    prm.enter_subsection("Fluid");
    {
      prm.declare_entry(
        "Enabled",
        "false",
        Patterns::Bool(),
        "Whether to solve for the fluid (porosity-weighted incompressible "
        "Navier-Stokes, laminar, coupled to the grains by drag and "
        "buoyancy). false: the fluid, of Material/Fluid density, is at "
        "hydrostatic rest and only buoys the grains.");
      prm.declare_entry("Inlet boundaries",
                        "",
                        Patterns::List(Patterns::Integer(0)),
                        "Boundary ids where the fluid enters with the Inlet "
                        "velocity.");
      prm.declare_entry(
        "Inlet velocity",
        "",
        Patterns::Anything(),
        "The (interstitial) fluid velocity on the inlets, in m/s: dim "
        "muParser expressions in x, y, z and t separated by ';', e.g. "
        "\"0; 0.1\". The superficial velocity is the porosity times this.");
      prm.declare_entry("Outlet boundaries",
                        "",
                        Patterns::List(Patterns::Integer(0)),
                        "Boundary ids where the fluid leaves freely: zero "
                        "traction, phi (tau n - p n) = 0, so p = 0 there.");
      prm.declare_entry(
        "Slip boundaries",
        "",
        Patterns::List(Patterns::Integer(0)),
        "Boundary ids where the fluid slips (v.n = 0, no "
        "tangential stress). Every other id is a wall that "
        "moves as Boundary conditions say (rotating or sliding walls): "
        "no slip, or the wall function of the turbulence "
        "model (Turbulence/Model name).");
      prm.declare_entry("Driving pressure gradient",
                        "",
                        Patterns::List(Patterns::Double(), 0, 3),
                        "A mean pressure gradient G imposed on top of the "
                        "computed pressure, in Pa/m: dim numbers separated "
                        "by commas, e.g. \"-0.01, 0\" (empty: none). The "
                        "fluid feels -phi G and the grains -phi_s G, as of "
                        "any pressure gradient; with periodic boundaries it "
                        "drives a channel or duct flow.");
      prm.declare_entry(
        "Schur complement approximation",
        "cahouet-chabard",
        Patterns::Selection("cahouet-chabard|pcd"),
        "The preconditioner's approximation of the pressure Schur "
        "complement. cahouet-chabard: M_w^-1 + L_c^-1, with the time "
        "derivative and the (cell-wise varying) drag inside the Laplacian's "
        "weight: best where they or the viscosity dominate (settling, beds, "
        "charging), blind to advection. pcd: pressure convection-diffusion "
        "M^-1 F_p L^-1 (Elman, Silvester and Wathen), which follows the "
        "advection: for flows at cell Peclet numbers above ~1 (a turbulent "
        "channel converges where Cahouet-Chabard fails), up to twice the "
        "iterations of Cahouet-Chabard in drag-dominated suspensions "
        "(doc/theory.md).");
      prm.declare_entry(
        "Cheap iterations",
        "30",
        Patterns::Integer(0),
        "FGMRES iterations with one AMG V-cycle for the velocity block "
        "before the solver switches to solving that block to 1e-1 by an "
        "inner GMRES (for advection-dominated flows). 0: always the inner "
        "solve.");
      prm.declare_entry("Linear solver tolerance",
                        "1e-8",
                        Patterns::Double(1e-14, 1e-1),
                        "Relative residual at which FGMRES stops "
                        "(dimensionless).");
      prm.declare_entry("Maximum linear iterations",
                        "500",
                        Patterns::Integer(1),
                        "FGMRES iterations per solve before the step fails.");
    }
    prm.leave_subsection();
  }

  template <int dim>
  void
  FluidSolver<dim>::parse_parameters(ParameterHandler    &prm,
                                     const RunParameters &run)
  {
    density   = run.fluid_density;
    viscosity = run.fluid_viscosity;
    prm.enter_subsection("Fluid");
    enable = prm.get_bool("Enabled");
    inlet_ids =
      parse_ids(prm.get("Inlet boundaries"), "Fluid/Inlet boundaries");
    outlet_ids =
      parse_ids(prm.get("Outlet boundaries"), "Fluid/Outlet boundaries");
    slip_ids = parse_ids(prm.get("Slip boundaries"), "Fluid/Slip boundaries");
    inlet_expression = prm.get("Inlet velocity");
    {
      const auto g =
        Utilities::split_string_list(prm.get("Driving pressure gradient"));
      AssertThrow(g.empty() || g.size() == dim,
                  ExcMessage("Fluid/Driving pressure gradient must have " +
                             std::to_string(dim) + " components (it is <" +
                             prm.get("Driving pressure gradient") + ">)."));
      driving_gradient = Tensor<1, dim>();
      for (unsigned int d = 0; d < g.size(); ++d)
        driving_gradient[d] = Utilities::string_to_double(g[d]);
    }
    tolerance        = prm.get_double("Linear solver tolerance");
    pcd              = prm.get("Schur complement approximation") == "pcd";
    cheap_iterations = prm.get_integer("Cheap iterations");
    max_iterations   = prm.get_integer("Maximum linear iterations");
    prm.leave_subsection();
    if (!enable)
      return;
    AssertThrow(density > 0,
                ExcMessage("Fluid/Enabled = true needs Material/Fluid "
                           "density > 0."));
    AssertThrow(inlet_ids.empty() ||
                  Utilities::split_string_list(inlet_expression, ';').size() ==
                    dim,
                ExcMessage("Fluid/Inlet velocity must have " +
                           std::to_string(dim) +
                           " expressions separated by ';' (it is <" +
                           inlet_expression + ">)."));
    if (!inlet_ids.empty())
      {
        // Parse now, so that a bad expression stops the run at once.
        FunctionParser<dim> f(dim);
        try
          {
            f.initialize(dim == 2 ? "x,y,t" : "x,y,z,t",
                         inlet_expression,
                         {},
                         true);
            Point<dim> p;
            for (unsigned int d = 0; d < dim; ++d)
              f.value(p, d);
          }
        catch (const std::exception &e)
          {
            AssertThrow(false,
                        ExcMessage("Fluid/Inlet velocity <" + inlet_expression +
                                   "> is not a valid expression: " + e.what()));
          }
      }
  }

  template <int dim>
  FluidBoundary
  FluidSolver<dim>::boundary_kind(const types::boundary_id id) const
  {
    auto has = [id](const std::vector<unsigned int> &ids) {
      return std::find(ids.begin(), ids.end(), id) != ids.end();
    };
    if (has(inlet_ids))
      return FluidBoundary::inlet;
    if (has(outlet_ids))
      return FluidBoundary::outlet;
    if (has(slip_ids))
      return FluidBoundary::slip;
    return FluidBoundary::wall;
  }

  template <int dim>
  std::string
  FluidSolver<dim>::describe() const
  {
    return "inlets " + list(inlet_ids) + ", outlets " + list(outlet_ids) +
           ", slip " + list(slip_ids) +
           (wall_law ? ", walls by the wall function (delta = " +
                         six_digits(wall_law->distance) + " m)" :
                       ", no-slip walls") +
           (driving_gradient.norm() > 0 ? ", driven by a mean pressure "
                                          "gradient" :
                                          "") +
           (pinned_pressure ? " (closed: mean p = 0)" : "");
  }

  template <int dim>
  void
  FluidSolver<dim>::setup(
    const parallel::distributed::Triangulation<dim> &tria_,
    const BoundaryConditions<dim>                   &bc_)
  {
    tria = &tria_;
    bc   = &bc_;
    dof_handler.reinit(tria_);
    dof_handler.distribute_dofs(fe);
    // The owned cells in tree order (by CellId): sums over cells then do not
    // depend on the triangulation's internal order, which a load from a
    // checkpoint changes, so a resumed run repeats the original bit for bit.
    owned_cells.clear();
    for (const auto &cell : dof_handler.active_cell_iterators())
      if (cell->is_locally_owned())
        owned_cells.push_back(cell);
    std::sort(owned_cells.begin(),
              owned_cells.end(),
              [](const auto &a, const auto &b) { return a->id() < b->id(); });
    std::vector<unsigned int> blocks(dim + 1, 0);
    blocks[dim] = 1;
    renumber_in_tree_order();
    const auto per_block =
      DoFTools::count_dofs_per_fe_block(dof_handler, blocks);
    const IndexSet &owned = dof_handler.locally_owned_dofs();
    DoFTools::extract_locally_relevant_dofs(dof_handler, relevant_dofs);
    owned_partitioning    = owned.split_by_block(per_block);
    relevant_partitioning = relevant_dofs.split_by_block(per_block);
    const MPI_Comm comm   = tria_.get_communicator();

    bool has_outlet_local = false;
    for (const auto &cell : tria_.active_cell_iterators())
      if (cell->is_locally_owned())
        for (const auto f : cell->face_indices())
          if (cell->at_boundary(f) &&
              std::find(outlet_ids.begin(),
                        outlet_ids.end(),
                        cell->face(f)->boundary_id()) != outlet_ids.end())
            has_outlet_local = true;
    pinned_pressure = !Utilities::MPI::logical_or(has_outlet_local, comm);

    make_constraints(0., {});

    Table<2, DoFTools::Coupling> coupling(dim + 1, dim + 1);
    for (unsigned int c = 0; c < dim + 1; ++c)
      for (unsigned int d = 0; d < dim + 1; ++d)
        coupling[c][d] =
          (c == dim && d == dim) ? DoFTools::none : DoFTools::always;
    {
      BlockDynamicSparsityPattern dsp(relevant_partitioning);
      DoFTools::make_sparsity_pattern(
        dof_handler, coupling, dsp, constraints, false);
      SparsityTools::distribute_sparsity_pattern(dsp,
                                                 owned,
                                                 comm,
                                                 relevant_dofs);
      matrix.reinit(owned_partitioning, dsp, comm);
    }
    {
      Table<2, DoFTools::Coupling> pp(dim + 1, dim + 1);
      for (unsigned int c = 0; c < dim + 1; ++c)
        for (unsigned int d = 0; d < dim + 1; ++d)
          pp[c][d] = (c == dim && d == dim) ? DoFTools::always : DoFTools::none;
      BlockDynamicSparsityPattern dsp(relevant_partitioning);
      DoFTools::make_sparsity_pattern(
        dof_handler, pp, dsp, schur_constraints, false);
      SparsityTools::distribute_sparsity_pattern(dsp,
                                                 owned,
                                                 comm,
                                                 relevant_dofs);
      preconditioner_matrix.reinit(owned_partitioning, dsp, comm);
      if (pcd)
        pcd_matrix.reinit(owned_partitioning, dsp, comm);
    }
    rhs.reinit(owned_partitioning, comm);
    lumped_mass.reinit(owned_partitioning, comm);
    solution.reinit(owned_partitioning, relevant_partitioning, comm);
    old_solution.reinit(owned_partitioning, relevant_partitioning, comm);
  }

  template <int dim>
  void
  FluidSolver<dim>::renumber_in_tree_order()
  {
    // Velocity DoFs before pressure DoFs (blocks contiguous over all ranks,
    // as DoFRenumbering::component_wise makes them), each block in the order
    // the owned cells meet them in tree order. component_wise keeps the order
    // of the triangulation's cell iterators instead, which a load from a
    // checkpoint changes.
    const MPI_Comm     comm  = tria->get_communicator();
    const IndexSet    &owned = dof_handler.locally_owned_dofs();
    const unsigned int n     = fe.n_dofs_per_cell();
    std::vector<types::global_dof_index> dofs(n);
    std::vector<types::global_dof_index> order[2];
    std::vector<bool>                    seen(owned.n_elements(), false);
    for (const auto &cell : owned_cells)
      {
        cell->get_dof_indices(dofs);
        for (unsigned int i = 0; i < n; ++i)
          if (owned.is_element(dofs[i]))
            {
              const auto k = owned.index_within_set(dofs[i]);
              if (seen[k])
                continue;
              seen[k] = true;
              order[fe.system_to_component_index(i).first == dim ? 1 : 0]
                .push_back(k);
            }
      }
    AssertThrow(order[0].size() + order[1].size() == owned.n_elements(),
                ExcInternalError());
    const unsigned int ranks = Utilities::MPI::n_mpi_processes(comm);
    const unsigned int rank  = Utilities::MPI::this_mpi_process(comm);
    std::vector<types::global_dof_index> mine = {
      static_cast<types::global_dof_index>(order[0].size()),
      static_cast<types::global_dof_index>(order[1].size())};
    const auto              all = Utilities::MPI::all_gather(comm, mine);
    types::global_dof_index n_u = 0, before_u = 0, before_p = 0;
    for (unsigned int r = 0; r < ranks; ++r)
      {
        n_u += all[r][0];
        if (r < rank)
          {
            before_u += all[r][0];
            before_p += all[r][1];
          }
      }
    std::vector<types::global_dof_index> numbers(owned.n_elements());
    for (unsigned int j = 0; j < order[0].size(); ++j)
      numbers[order[0][j]] = before_u + j;
    for (unsigned int j = 0; j < order[1].size(); ++j)
      numbers[order[1][j]] = n_u + before_p + j;
    dof_handler.renumber_dofs(numbers);
  }

  template <int dim>
  void
  FluidSolver<dim>::make_constraints(const double                      time,
                                     const FluidVerificationData<dim> &ver)
  {
    const FEValuesExtractors::Vector velocity(0);
    const FEValuesExtractors::Scalar pressure(dim);
    const ComponentMask              vmask = fe.component_mask(velocity);

    std::set<types::boundary_id> periodic;
    for (const auto &pair : tria->get_periodic_face_map())
      {
        periodic.insert(
          pair.first.first->face(pair.first.second)->boundary_id());
        periodic.insert(pair.second.first.first->face(pair.second.first.second)
                          ->boundary_id());
      }

    constraints.clear();
    constraints.reinit(relevant_dofs);
    DoFTools::make_hanging_node_constraints(dof_handler, constraints);
    // The Schur complement approximation: the pressure's hanging nodes and
    // periodicity (without it the preconditioner sees a pressure that may
    // jump across the periodic faces: 100-500 FGMRES iterations instead of
    // a few), p = 0 on the outlets (Cahouet-Chabard), or one DoF pinned in
    // a closed domain.
    schur_constraints.clear();
    schur_constraints.reinit(relevant_dofs);
    DoFTools::make_hanging_node_constraints(dof_handler, schur_constraints);
    // Periodic pairs: the geometry made them on the triangulation; the
    // DoFs follow the same face map.
    {
      std::vector<
        GridTools::PeriodicFacePair<typename DoFHandler<dim>::cell_iterator>>
        pairs;
      for (const auto &entry : tria->get_periodic_face_map())
        {
          const auto &c1 = entry.first.first;
          const auto &c2 = entry.second.first.first;
          if (c1->level() != 0 || c2->level() != 0)
            continue;
          typename GridTools::PeriodicFacePair<
            typename DoFHandler<dim>::cell_iterator>
            p;
          p.cell[0]     = typename DoFHandler<dim>::cell_iterator(&*tria,
                                                              c1->level(),
                                                              c1->index(),
                                                              &dof_handler);
          p.cell[1]     = typename DoFHandler<dim>::cell_iterator(&*tria,
                                                              c2->level(),
                                                              c2->index(),
                                                              &dof_handler);
          p.face_idx[0] = entry.first.second;
          p.face_idx[1] = entry.second.first.second;
          p.orientation = entry.second.second;
          // Keep each pair once.
          if (c1->index() < c2->index() ||
              (c1->index() == c2->index() &&
               entry.first.second < entry.second.first.second))
            pairs.push_back(p);
        }
      if (!pairs.empty())
        {
          DoFTools::make_periodicity_constraints<dim, dim>(pairs, constraints);
          DoFTools::make_periodicity_constraints<dim, dim>(pairs,
                                                           schur_constraints);
        }
    }

    // Walls under a wall law only keep v.n = 0; their shear is a traction.
    std::set<types::boundary_id> dirichlet,
      no_normal_flux(slip_ids.begin(), slip_ids.end());
    for (const auto id : tria->get_boundary_ids())
      if (!periodic.count(id))
        {
          const FluidBoundary kind = boundary_kind(id);
          if (kind == FluidBoundary::wall && wall_law && !ver.boundary_velocity)
            no_normal_flux.insert(id);
          else if (kind == FluidBoundary::inlet || kind == FluidBoundary::wall)
            dirichlet.insert(id);
        }

    FunctionParser<dim> inlet(dim);
    if (!inlet_ids.empty())
      {
        inlet.initialize(dim == 2 ? "x,y,t" : "x,y,z,t",
                         inlet_expression,
                         {},
                         true);
        inlet.set_time(time);
      }
    for (const auto id : dirichlet)
      {
        const bool is_inlet =
          std::find(inlet_ids.begin(), inlet_ids.end(), id) != inlet_ids.end();
        VelocityFunction<dim> g([&](const Point<dim> &x) {
          Tensor<1, dim> u;
          if (ver.boundary_velocity)
            for (unsigned int d = 0; d < dim; ++d)
              u[d] = ver.boundary_velocity->value(x, d);
          else if (is_inlet)
            for (unsigned int d = 0; d < dim; ++d)
              u[d] = inlet.value(x, d);
          else
            u = bc->wall_velocity(id, x);
          return u;
        });
        VectorTools::interpolate_boundary_values(
          dof_handler, id, g, constraints, vmask);
      }
    if (!no_normal_flux.empty())
      VectorTools::compute_no_normal_flux_constraints(dof_handler,
                                                      0,
                                                      no_normal_flux,
                                                      constraints);

    for (const unsigned int id : outlet_ids)
      VectorTools::interpolate_boundary_values(dof_handler,
                                               id,
                                               Functions::ZeroFunction<dim>(
                                                 dim + 1),
                                               schur_constraints,
                                               fe.component_mask(pressure));
    if (pinned_pressure)
      {
        // The first pressure DoF that no hanging node or periodic face
        // constrains: partition independent (tree order). Only in the
        // preconditioner's Laplacian: pinned in the system itself, the
        // pressure would get a near-null mode (1 except at the pin) and
        // FGMRES iterations growing like 1/h. The system stays singular and
        // consistent instead, with the mean removed.
        const types::global_dof_index n_u = owned_partitioning[0].size();
        types::global_dof_index       first =
          std::numeric_limits<types::global_dof_index>::max();
        for (const auto i : owned_partitioning[1])
          if (!schur_constraints.is_constrained(n_u + i))
            {
              first = n_u + i;
              break;
            }
        first = Utilities::MPI::min(first, tria->get_communicator());
        if (relevant_dofs.is_element(first))
          schur_constraints.add_line(first);
      }
    constraints.close();
    schur_constraints.close();
  }

  template <int dim>
  void
  FluidSolver<dim>::assemble(const double                      dt,
                             const FluidCellData<dim>         &data,
                             const FluidVerificationData<dim> &ver)
  {
    matrix                = 0;
    preconditioner_matrix = 0;
    if (pcd)
      pcd_matrix = 0;
    rhs         = 0;
    lumped_mass = 0;

    const QGauss<dim>                quadrature(fe.degree + 1);
    const QGauss<dim - 1>            face_quadrature(fe.degree + 1);
    FEValues<dim>                    fv(fe,
                     quadrature,
                     update_values | update_gradients |
                       update_quadrature_points | update_JxW_values);
    FEFaceValues<dim>                ffv(fe,
                          face_quadrature,
                          update_values | update_normal_vectors |
                            update_quadrature_points | update_JxW_values);
    const FEValuesExtractors::Vector velocity(0);
    const FEValuesExtractors::Scalar pressure(dim);

    const unsigned int n  = fe.n_dofs_per_cell();
    const unsigned int nq = quadrature.size();
    FullMatrix<double> local(n, n), local_pre(n, n), local_fp(n, n);
    Vector<double>     local_rhs(n), local_mass(n);
    std::vector<types::global_dof_index> dofs(n);

    std::vector<Tensor<1, dim>>          phi_u(n);
    std::vector<Tensor<2, dim>>          grad_u(n);
    std::vector<SymmetricTensor<2, dim>> sym_u(n);
    std::vector<double>                  div_u(n), phi_p(n);
    std::vector<Tensor<1, dim>>          grad_p(n);
    std::vector<Tensor<1, dim>>          u_old(nq), u_adv(nq),
      u_face(face_quadrature.size());
    Vector<double> force(dim);

    const double rho           = density;
    const double mu            = viscosity;
    const double inv_dt        = dt > 0 ? 1. / dt : 0.;
    const bool   has_ver       = ver.porosity != nullptr;
    bool         laplace_local = false;

    for (const auto &cell : owned_cells)
      {
        fv.reinit(cell);
        local      = 0;
        local_pre  = 0;
        local_fp   = 0;
        local_rhs  = 0;
        local_mass = 0;
        fv[velocity].get_function_values(old_solution, u_old);
        fv[velocity].get_function_values(solution, u_adv);
        const unsigned int a    = cell->active_cell_index();
        const double       beta = has_ver ? 0. : data.drag[a];
        const double       mu_eff =
          mu + (has_ver ? 0. : rho * data.eddy_viscosity[a]);
        const Tensor<1, dim> vs =
          has_ver ? Tensor<1, dim>() : data.grain_velocity[a];

        for (unsigned int q = 0; q < nq; ++q)
          {
            const Point<dim> &x = fv.quadrature_point(q);
            const double      por =
              has_ver ? ver.porosity->value(x) : data.porosity[a];
            const double   s = ver.mass_source ?
                                 ver.mass_source->value(x) :
                                 (has_ver ? 0. : data.solid_rate[a]);
            Tensor<1, dim> f;
            if (ver.body_force)
              {
                ver.body_force->vector_value(x, force);
                for (unsigned int d = 0; d < dim; ++d)
                  f[d] = force[d];
              }
            const double JxW      = fv.JxW(q);
            const double reaction = rho * por * inv_dt + beta;
            // Cahouet-Chabard: the Schur complement of a reaction-dominated
            // A is div(phi^2 / reaction grad); of a viscous one, phi / mu M.
            // PCD: A commutes with phi grad when its coefficients are
            // constant, so S ~ L_{phi^2} F_p^-1 with F_p the velocity
            // operator (reaction, phi mu, phi rho v.grad) on the pressures.
            const double c_lap =
              pcd ? por * por : (reaction > 0 ? por * por / reaction : 0.);
            laplace_local       = laplace_local || c_lap > 0;
            const double c_mass = pcd ? 1. : por / mu_eff;
            for (unsigned int k = 0; k < n; ++k)
              {
                phi_u[k]  = fv[velocity].value(k, q);
                grad_u[k] = fv[velocity].gradient(k, q);
                sym_u[k]  = fv[velocity].symmetric_gradient(k, q);
                div_u[k]  = fv[velocity].divergence(k, q);
                phi_p[k]  = fv[pressure].value(k, q);
                grad_p[k] = fv[pressure].gradient(k, q);
              }
            for (unsigned int i = 0; i < n; ++i)
              {
                for (unsigned int j = 0; j < n; ++j)
                  {
                    local(i, j) +=
                      (reaction * (phi_u[j] * phi_u[i]) +
                       rho * por * ((grad_u[j] * u_adv[q]) * phi_u[i]) +
                       por * mu_eff *
                         (2. * (sym_u[i] * sym_u[j]) -
                          2. / 3. * div_u[i] * div_u[j]) +
                       por * (grad_p[j] * phi_u[i]) +
                       por * (phi_u[j] * grad_p[i])) *
                      JxW;
                    local_pre(i, j) += c_lap * (grad_p[i] * grad_p[j]) * JxW;
                    if (pcd)
                      local_fp(i, j) +=
                        (reaction * phi_p[i] * phi_p[j] +
                         por * mu_eff * (grad_p[i] * grad_p[j]) +
                         rho * por * (u_adv[q] * grad_p[j]) * phi_p[i]) *
                        JxW;
                  }
                local_rhs(i) += ((rho * por * inv_dt * u_old[q] + beta * vs +
                                  f - por * driving_gradient) *
                                   phi_u[i] -
                                 s * phi_p[i]) *
                                JxW;
                local_mass(i) += c_mass * phi_p[i] * JxW;
              }
          }

        // Boundary terms of the weak continuity equation on every boundary
        // face, of the zero-traction condition on the outlets and of the wall
        // shear phi rho u_tau^2 on the walls of a wall law, linearised as
        // phi gamma (v - v_wall) with gamma = rho u_tau^2 / |v - v_wall| of
        // the last iterate (finite at rest: mu_f / delta).
        for (const auto f : cell->face_indices())
          {
            if (!cell->at_boundary(f) || cell->has_periodic_neighbor(f))
              continue;
            const types::boundary_id id     = cell->face(f)->boundary_id();
            const FluidBoundary      kind   = boundary_kind(id);
            const bool               outlet = kind == FluidBoundary::outlet;
            const bool               sheared =
              kind == FluidBoundary::wall && wall_law && !ver.boundary_velocity;
            ffv.reinit(cell, f);
            if (sheared)
              ffv[velocity].get_function_values(solution, u_face);
            for (unsigned int q = 0; q < face_quadrature.size(); ++q)
              {
                const Point<dim> &x = ffv.quadrature_point(q);
                const double      por =
                  has_ver ? ver.porosity->value(x) : data.porosity[a];
                const Tensor<1, dim> &normal = ffv.normal_vector(q);
                const double          JxW    = ffv.JxW(q);
                Tensor<1, dim>        v_wall;
                double                gamma = 0;
                if (sheared)
                  {
                    v_wall             = bc->wall_velocity(id, x);
                    const double speed = (u_face[q] - v_wall).norm();
                    const double u_tau = wall_law->friction_velocity(speed);
                    gamma = speed > 0 ? rho * u_tau * u_tau / speed :
                                        mu / wall_law->distance;
                  }
                for (unsigned int i = 0; i < n; ++i)
                  {
                    const double pi = ffv[pressure].value(i, q);
                    const auto   wi = ffv[velocity].value(i, q);
                    const double ui = wi * normal;
                    for (unsigned int j = 0; j < n; ++j)
                      {
                        const auto   wj = ffv[velocity].value(j, q);
                        const double uj = wj * normal;
                        local(i, j) -= por * pi * uj * JxW;
                        if (outlet)
                          local(i, j) -=
                            por * ffv[pressure].value(j, q) * ui * JxW;
                        if (sheared)
                          local(i, j) += por * gamma * (wj * wi) * JxW;
                      }
                    if (sheared)
                      local_rhs(i) += por * gamma * (v_wall * wi) * JxW;
                  }
              }
          }

        cell->get_dof_indices(dofs);
        constraints.distribute_local_to_global(
          local, local_rhs, dofs, matrix, rhs);
        schur_constraints.distribute_local_to_global(local_pre,
                                                     dofs,
                                                     preconditioner_matrix);
        if (pcd)
          schur_constraints.distribute_local_to_global(local_fp,
                                                       dofs,
                                                       pcd_matrix);
        // With the system's constraints: the pin of the Laplacian must not
        // take a pressure DoF out of the preconditioner's range.
        constraints.distribute_local_to_global(local_mass, dofs, lumped_mass);
      }
    has_laplace =
      Utilities::MPI::logical_or(laplace_local, tria->get_communicator());
    matrix.compress(VectorOperation::add);
    preconditioner_matrix.compress(VectorOperation::add);
    if (pcd)
      pcd_matrix.compress(VectorOperation::add);
    rhs.compress(VectorOperation::add);
    lumped_mass.compress(VectorOperation::add);
  }

  template <int dim>
  unsigned int
  FluidSolver<dim>::solve_linear(double &residual, bool &converged)
  {
    const MPI_Comm                   comm = tria->get_communicator();
    const FEValuesExtractors::Vector velocity(0);

    TrilinosWrappers::PreconditionAMG                 amg_u;
    TrilinosWrappers::PreconditionAMG::AdditionalData data_u;
    std::vector<std::vector<bool>>                    modes;
    DoFTools::extract_constant_modes(dof_handler,
                                     fe.component_mask(velocity),
                                     modes);
    data_u.constant_modes        = modes;
    data_u.elliptic              = true;
    data_u.higher_order_elements = true;
    data_u.smoother_sweeps       = 2;
    data_u.aggregation_threshold = 0.02;
    amg_u.initialize(matrix.block(0, 0), data_u);

    // The Laplacian part only where there is a time derivative or drag.
    const bool                        use_laplace = has_laplace;
    TrilinosWrappers::PreconditionAMG amg_p;
    if (use_laplace)
      {
        TrilinosWrappers::PreconditionAMG::AdditionalData data_p;
        data_p.elliptic        = true;
        data_p.smoother_sweeps = 2;
        amg_p.initialize(preconditioner_matrix.block(1, 1), data_p);
      }
    TrilinosWrappers::MPI::Vector inv_mass(lumped_mass.block(1));
    for (const auto i : inv_mass.locally_owned_elements())
      inv_mass[i] =
        lumped_mass.block(1)[i] > 0 ? 1. / lumped_mass.block(1)[i] : 0.;
    inv_mass.compress(VectorOperation::insert);

    BlockPreconditioner preconditioner(matrix,
                                       amg_u,
                                       use_laplace ? &amg_p : nullptr,
                                       inv_mass,
                                       pinned_pressure ? &lumped_mass.block(1) :
                                                         nullptr,
                                       pcd ? &pcd_matrix.block(1, 1) : nullptr);
    if (pinned_pressure)
      {
        // The system is singular (constant pressures) and must be
        // consistent: take the part of the continuity right-hand side that
        // the discrete boundary data leave over (O(h^3), or round-off for
        // the grains' d(phi_s)/dt in a closed box) out evenly.
        TrilinosWrappers::MPI::Vector ones(rhs.block(1));
        ones = 1.;
        for (const auto i : ones.locally_owned_elements())
          if (constraints.is_constrained(owned_partitioning[0].size() + i))
            ones[i] = 0.;
        ones.compress(VectorOperation::insert);
        const double count = ones * ones;
        rhs.block(1).add(-(rhs.block(1) * ones) / count, ones);
        preconditioner.total_mass = lumped_mass.block(1).l1_norm();
      }
    TrilinosWrappers::MPI::BlockVector x(owned_partitioning, comm);
    x = solution;
    constraints.set_zero(x);
    const double norm = rhs.l2_norm();
    // Two stages (as ASPECT does): a cheap preconditioner with one AMG
    // V-cycle for A, enough where viscosity, drag or the time derivative
    // dominate; if it has not converged after `Cheap iterations`, go on from
    // where it stopped with A solved to 1e-1 by an inner GMRES, which
    // advection-dominated flows need (one V-cycle of smoothed aggregation
    // is a poor inverse of a convection operator).
    converged               = true;
    unsigned int iterations = 0;
    double       last       = 0;
    if (norm > 0)
      for (const unsigned int stage : {0u, 1u})
        {
          const unsigned int limit =
            stage == 0 ? std::min(cheap_iterations, max_iterations) :
                         max_iterations - iterations;
          if (limit == 0)
            continue;
          SolverControl control(limit, std::max(tolerance * norm, 1e-300));
          SolverFGMRES<TrilinosWrappers::MPI::BlockVector> solver(
            control,
            SolverFGMRES<TrilinosWrappers::MPI::BlockVector>::AdditionalData(
              100));
          preconditioner.inner_tolerance = stage == 0 ? 0. : 1e-1;
          converged                      = true;
          try
            {
              solver.solve(matrix, x, rhs, preconditioner);
            }
          catch (const SolverControl::NoConvergence &)
            {
              converged = false;
            }
          iterations += control.last_step();
          last = control.last_value();
          if (converged)
            break;
        }
    else
      x = 0;
    inner_iterations = preconditioner.inner_iterations;
    residual         = norm > 0 ? last / norm : 0.;
    constraints.distribute(x);

    // A closed domain fixes p only up to a constant: report mean p = 0.
    if (pinned_pressure)
      {
        const QGauss<dim> quadrature(fe.degree + 1);
        FEValues<dim>     fv(fe, quadrature, update_values | update_JxW_values);
        const FEValuesExtractors::Scalar   pressure(dim);
        TrilinosWrappers::MPI::BlockVector ghosted(solution);
        ghosted = x;
        std::vector<double> p(quadrature.size());
        double              integral = 0, volume = 0;
        for (const auto &cell : owned_cells)
          {
            fv.reinit(cell);
            fv[pressure].get_function_values(ghosted, p);
            for (unsigned int q = 0; q < quadrature.size(); ++q)
              {
                integral += p[q] * fv.JxW(q);
                volume += fv.JxW(q);
              }
          }
        integral = Utilities::MPI::sum(integral, comm);
        volume   = Utilities::MPI::sum(volume, comm);
        x.block(1).add(-integral / volume);
      }
    solution = x;
    return iterations;
  }

  template <int dim>
  FluidResult
  FluidSolver<dim>::solve(const double                      dt,
                          const double                      time,
                          const FluidCellData<dim>         &data,
                          const FluidVerificationData<dim> &ver)
  {
    FluidResult result;
    make_constraints(time, ver);
    old_solution              = solution;
    const unsigned int passes = dt > 0 ? 1 : max_picard;
    for (unsigned int k = 0; k < passes; ++k)
      {
        TrilinosWrappers::MPI::BlockVector previous(owned_partitioning,
                                                    tria->get_communicator());
        previous = solution;
        assemble(dt, data, ver);
        double     residual  = 0;
        bool       converged = true;
        const auto its       = solve_linear(residual, converged);
        result.linear_iterations += its;
        result.inner_iterations += inner_iterations;
        result.residual = std::max(result.residual, residual);
        ++result.picard_iterations;
        if (!converged)
          {
            result.converged = false;
            result.note = "FGMRES reached " + std::to_string(max_iterations) +
                          " iterations at relative residual " +
                          six_digits(residual);
            return result;
          }
        if (dt > 0)
          break;
        // Steady: Picard on the velocity until it stops changing.
        TrilinosWrappers::MPI::BlockVector change(owned_partitioning,
                                                  tria->get_communicator());
        change = solution;
        change.block(0) -= previous.block(0);
        const double size = std::max(previous.block(0).l2_norm(), 1e-300);
        if (change.block(0).l2_norm() <=
            std::max(picard_tolerance, 100. * tolerance) * size)
          break;
        if (k + 1 == passes)
          {
            result.converged = false;
            result.note      = "Picard iteration did not converge in " +
                          std::to_string(passes) + " passes";
          }
      }
    return result;
  }

  template <int dim>
  void
  FluidSolver<dim>::cell_averages(
    std::vector<Tensor<1, dim>> &velocity,
    std::vector<double>         &pressure,
    std::vector<Tensor<1, dim>> &pressure_gradient) const
  {
    const unsigned int n = tria->n_active_cells();
    velocity.assign(n, Tensor<1, dim>());
    pressure.assign(n, 0.);
    pressure_gradient.assign(n, Tensor<1, dim>());
    const QGauss<dim>                quadrature(fe.degree + 1);
    FEValues<dim>                    fv(fe,
                     quadrature,
                     update_values | update_gradients | update_JxW_values);
    const FEValuesExtractors::Vector v(0);
    const FEValuesExtractors::Scalar p(dim);
    std::vector<Tensor<1, dim>> vq(quadrature.size()), gq(quadrature.size());
    std::vector<double>         pq(quadrature.size());
    for (const auto &cell : dof_handler.active_cell_iterators())
      {
        if (cell->is_artificial())
          continue;
        fv.reinit(cell);
        fv[v].get_function_values(solution, vq);
        fv[p].get_function_values(solution, pq);
        fv[p].get_function_gradients(solution, gq);
        const unsigned int a      = cell->active_cell_index();
        double             volume = 0;
        for (unsigned int q = 0; q < quadrature.size(); ++q)
          {
            velocity[a] += vq[q] * fv.JxW(q);
            pressure[a] += pq[q] * fv.JxW(q);
            pressure_gradient[a] += gq[q] * fv.JxW(q);
            volume += fv.JxW(q);
          }
        velocity[a] /= volume;
        pressure[a] /= volume;
        pressure_gradient[a] /= volume;
        pressure_gradient[a] += driving_gradient;
      }
  }

  template <int dim>
  void
  FluidSolver<dim>::turbulence_input(const FiniteVolumeGeometry<dim> &geometry,
                                     TurbulenceInput<dim> &input) const
  {
    const unsigned int n = tria->n_active_cells();
    input.strain_rate_squared.assign(n, 0.);
    const QGauss<dim>                    quadrature(fe.degree + 1);
    FEValues<dim>                        fv(fe,
                     quadrature,
                     update_values | update_gradients | update_JxW_values);
    const FEValuesExtractors::Vector     v(0);
    std::vector<SymmetricTensor<2, dim>> sq(quadrature.size());
    for (const auto &cell : owned_cells)
      {
        fv.reinit(cell);
        fv[v].get_function_symmetric_gradients(solution, sq);
        const unsigned int a      = cell->active_cell_index();
        double             volume = 0;
        for (unsigned int q = 0; q < quadrature.size(); ++q)
          {
            input.strain_rate_squared[a] += 2. * (sq[q] * sq[q]) * fv.JxW(q);
            volume += fv.JxW(q);
          }
        input.strain_rate_squared[a] /= volume;
      }

    const unsigned int nb = geometry.boundary_faces.size();
    input.face_velocity.assign(nb, Tensor<1, dim>());
    input.wall_velocity.assign(nb, Tensor<1, dim>());
    input.face_kind.assign(nb, FluidBoundary::wall);
    const QGauss<dim - 1>       face_quadrature(fe.degree + 1);
    FEFaceValues<dim>           ffv(fe,
                          face_quadrature,
                          update_values | update_quadrature_points |
                            update_JxW_values);
    std::vector<Tensor<1, dim>> fq(face_quadrature.size());
    for (unsigned int b = 0; b < nb; ++b)
      {
        const auto &face   = geometry.boundary_faces[b];
        input.face_kind[b] = boundary_kind(face.id);
        const typename DoFHandler<dim>::active_cell_iterator cell(
          tria,
          geometry.cells[face.a].iterator->level(),
          geometry.cells[face.a].iterator->index(),
          &dof_handler);
        ffv.reinit(cell, face.face_no);
        ffv[v].get_function_values(solution, fq);
        double area = 0;
        for (unsigned int q = 0; q < face_quadrature.size(); ++q)
          {
            input.face_velocity[b] += fq[q] * ffv.JxW(q);
            if (input.face_kind[b] == FluidBoundary::wall)
              input.wall_velocity[b] +=
                bc->wall_velocity(face.id, ffv.quadrature_point(q)) *
                ffv.JxW(q);
            area += ffv.JxW(q);
          }
        input.face_velocity[b] /= area;
        input.wall_velocity[b] /= area;
      }
  }

  template <int dim>
  double
  FluidSolver<dim>::max_speed() const
  {
    double                           m = 0;
    const QGauss<dim>                quadrature(fe.degree + 1);
    FEValues<dim>                    fv(fe, quadrature, update_values);
    const FEValuesExtractors::Vector v(0);
    std::vector<Tensor<1, dim>>      vq(quadrature.size());
    for (const auto &cell : owned_cells)
      {
        fv.reinit(cell);
        fv[v].get_function_values(solution, vq);
        for (const auto &u : vq)
          m = std::max(m, u.norm());
      }
    return Utilities::MPI::max(m, tria->get_communicator());
  }

  template <int dim>
  void
  FluidSolver<dim>::boundary_integrals(const types::boundary_id  id,
                                       const FluidCellData<dim> &data,
                                       double                   &area,
                                       double                   &mean_pressure,
                                       double                   &outflux) const
  {
    area = mean_pressure = outflux = 0;
    const QGauss<dim - 1>            quadrature(fe.degree + 1);
    FEFaceValues<dim>                fv(fe,
                         quadrature,
                         update_values | update_normal_vectors |
                           update_JxW_values);
    const FEValuesExtractors::Vector v(0);
    const FEValuesExtractors::Scalar p(dim);
    std::vector<Tensor<1, dim>>      vq(quadrature.size());
    std::vector<double>              pq(quadrature.size());
    for (const auto &cell : owned_cells)
      for (const auto f : cell->face_indices())
        if (cell->at_boundary(f) && cell->face(f)->boundary_id() == id)
          {
            fv.reinit(cell, f);
            fv[v].get_function_values(solution, vq);
            fv[p].get_function_values(solution, pq);
            const double por = data.porosity[cell->active_cell_index()];
            for (unsigned int q = 0; q < quadrature.size(); ++q)
              {
                area += fv.JxW(q);
                mean_pressure += pq[q] * fv.JxW(q);
                outflux += por * (vq[q] * fv.normal_vector(q)) * fv.JxW(q);
              }
          }
    const MPI_Comm comm = tria->get_communicator();
    area                = Utilities::MPI::sum(area, comm);
    mean_pressure       = Utilities::MPI::sum(mean_pressure, comm);
    outflux             = Utilities::MPI::sum(outflux, comm);
    if (area > 0)
      mean_pressure /= area;
  }

  template <int dim>
  std::vector<double>
  FluidSolver<dim>::errors(const Function<dim> &exact) const
  {
    const QGauss<dim>                        quadrature(fe.degree + 3);
    FEValues<dim>                            fv(fe,
                     quadrature,
                     update_values | update_gradients |
                       update_quadrature_points | update_JxW_values);
    const FEValuesExtractors::Vector         v(0);
    const FEValuesExtractors::Scalar         p(dim);
    const unsigned int                       nq = quadrature.size();
    std::vector<Tensor<1, dim>>              vq(nq);
    std::vector<Tensor<2, dim>>              gq(nq);
    std::vector<double>                      pq(nq);
    std::vector<Vector<double>>              ex(nq, Vector<double>(dim + 1));
    std::vector<std::vector<Tensor<1, dim>>> exg(
      nq, std::vector<Tensor<1, dim>>(dim + 1));
    const MPI_Comm comm = tria->get_communicator();

    // Pass 1: the mean pressure difference; pass 2: the errors.
    double mean = 0, volume = 0, ev = 0, eg = 0, ep = 0;
    for (unsigned int pass = 0; pass < 2; ++pass)
      {
        for (const auto &cell : owned_cells)
          {
            fv.reinit(cell);
            fv[v].get_function_values(solution, vq);
            fv[v].get_function_gradients(solution, gq);
            fv[p].get_function_values(solution, pq);
            exact.vector_value_list(fv.get_quadrature_points(), ex);
            exact.vector_gradient_list(fv.get_quadrature_points(), exg);
            for (unsigned int q = 0; q < nq; ++q)
              {
                const double dp = pq[q] - ex[q][dim];
                if (pass == 0)
                  {
                    mean += dp * fv.JxW(q);
                    volume += fv.JxW(q);
                    continue;
                  }
                ep += (dp - mean) * (dp - mean) * fv.JxW(q);
                for (unsigned int d = 0; d < dim; ++d)
                  {
                    const double du = vq[q][d] - ex[q][d];
                    ev += du * du * fv.JxW(q);
                    const Tensor<1, dim> dg = gq[q][d] - exg[q][d];
                    eg += dg * dg * fv.JxW(q);
                  }
              }
          }
        if (pass == 0)
          {
            volume = Utilities::MPI::sum(volume, comm);
            mean   = Utilities::MPI::sum(mean, comm) / volume;
          }
      }
    return {std::sqrt(Utilities::MPI::sum(ev, comm)),
            std::sqrt(Utilities::MPI::sum(ep, comm)),
            std::sqrt(Utilities::MPI::sum(eg, comm))};
  }

  template <int dim>
  void
  FluidSolver<dim>::add_output(DataOut<dim> &data_out) const
  {
    std::vector<std::string> names(dim, "v_f");
    names.emplace_back("p_f");
    std::vector<DataComponentInterpretation::DataComponentInterpretation> kinds(
      dim, DataComponentInterpretation::component_is_part_of_vector);
    kinds.push_back(DataComponentInterpretation::component_is_scalar);
    data_out.add_data_vector(dof_handler, solution, names, kinds);
  }

  template <int dim>
  void
  FluidSolver<dim>::make_transfer()
  {
    transfer = std::make_unique<parallel::distributed::SolutionTransfer<
      dim,
      TrilinosWrappers::MPI::BlockVector>>(dof_handler);
  }

  template <int dim>
  void
  FluidSolver<dim>::prepare_for_mesh_change()
  {
    make_transfer();
    transfer->prepare_for_coarsening_and_refinement(solution);
  }

  template <int dim>
  void
  FluidSolver<dim>::finish_mesh_change()
  {
    if (!transfer)
      return;
    TrilinosWrappers::MPI::BlockVector x(owned_partitioning,
                                         tria->get_communicator());
    transfer->interpolate(x);
    constraints.distribute(x);
    solution = x;
    transfer.reset();
  }

  template <int dim>
  void
  FluidSolver<dim>::prepare_for_serialization()
  {
    make_transfer();
    transfer->prepare_for_serialization(solution);
  }

  template <int dim>
  void
  FluidSolver<dim>::deserialize()
  {
    make_transfer();
    TrilinosWrappers::MPI::BlockVector x(owned_partitioning,
                                         tria->get_communicator());
    transfer->deserialize(x);
    constraints.distribute(x);
    solution = x;
    transfer.reset();
  }

  template class FluidSolver<2>;
  template class FluidSolver<3>;
} // namespace Sable
