#include <deal.II/base/mpi.h>
#include <deal.II/lac/solver_control.h>
#include <deal.II/lac/solver_gmres.h>
#include <deal.II/lac/trilinos_precondition.h>
#include <deal.II/lac/trilinos_sparse_matrix.h>
#include <deal.II/lac/trilinos_sparsity_pattern.h>
#include <deal.II/lac/trilinos_vector.h>

#include <sable/core/statistics.h>
#include <sable/turbulence/turbulence_model.h>

#include <algorithm>
#include <cmath>

namespace Sable
{
  using namespace dealii;

  /**
   * The standard k-epsilon model (Launder and Spalding 1974), porosity
   * weighted as in the source paper's eqs. (3)-(4) (without buoyancy
   * production, dilatation dissipation or interphase sources):
   *
   *   phi (dk/dt + v.grad k) = div(phi (nu + nu_t/sigma_k) grad k)
   *                            + phi (P - epsilon),
   *   phi (de/dt + v.grad e) = div(phi (nu + nu_t/sigma_e) grad e)
   *                            + phi e/k (C1 P - C2 e),
   *
   * nu_t = C_mu k^2 / epsilon, P = nu_t 2 S:S. The advective form is the
   * conservative one less k times the fluid's continuity equation.
   *
   * Discretisation: cell-wise constant k and epsilon on the grains' cells
   * (finite volumes), upwind advection with the face flux phi v.n of the
   * fluid's cell velocities, two-point diffusion, backward Euler with the
   * sinks implicit through the last step's epsilon/k and the production
   * explicit. Each step's matrix is then an M-matrix (positive diagonal,
   * non-positive off-diagonals, diagonally dominant) and its right-hand side
   * is non-negative, so k and epsilon stay positive without clipping; a floor
   * only catches the iterative solver's round-off and is counted.
   *
   * Walls: the wall function of WallLaw (the boundary a distance delta off
   * the wall, in the log layer), with k = u_tau^2 / sqrt(C_mu) and
   * epsilon = u_tau^3 / (kappa delta) there; u_tau from the fluid's
   * tangential speed on the boundary. Inlets bring k = 3/2 (I |v|)^2 and
   * epsilon = C_mu^(3/4) k^(3/2) / l. Outlets and slip boundaries carry no
   * diffusive flux.
   */
  template <int dim>
  class KEpsilon : public TurbulenceModel<dim>
  {
  public:
    /** The constants, the wall function, the inlet and initial values. */
    static void
    declare_parameters(ParameterHandler &prm)
    {
      prm.declare_entry("C mu",
                        "0.09",
                        Patterns::Double(1e-6),
                        "C_mu of nu_t = C_mu k^2 / epsilon.");
      prm.declare_entry("C1",
                        "1.44",
                        Patterns::Double(0),
                        "C_1epsilon, production of epsilon.");
      prm.declare_entry("C2",
                        "1.92",
                        Patterns::Double(0),
                        "C_2epsilon, destruction of epsilon.");
      prm.declare_entry("Sigma k",
                        "1.0",
                        Patterns::Double(1e-6),
                        "Turbulent Prandtl number of k.");
      prm.declare_entry("Sigma epsilon",
                        "1.3",
                        Patterns::Double(1e-6),
                        "Turbulent Prandtl number of epsilon.");
      prm.declare_entry("Von Karman constant",
                        "0.41",
                        Patterns::Double(1e-3),
                        "kappa of the log law u+ = ln(y+) / kappa + B.");
      prm.declare_entry("Log law intercept",
                        "5.2",
                        Patterns::Double(1, 20),
                        "B of the log law (at least 1, so that the linear "
                        "and the log law meet).");
      prm.declare_entry("Wall distance",
                        "1e-3",
                        Patterns::Double(1e-12),
                        "delta, in m: the walls of the mesh are taken to lie "
                        "this far off the physical walls, in the log layer. "
                        "Choose it so that y+ = delta u_tau / nu is between "
                        "30 and a few hundred (the statistics report the "
                        "range as turbulence_y_plus_min/max); below "
                        "y+ = 11.06 the linear law is used.");
      prm.declare_entry("Inlet turbulence intensity",
                        "0.05",
                        Patterns::Double(0),
                        "I on the inlets: k = 3/2 (I |v|)^2 (dimensionless).");
      prm.declare_entry("Inlet length scale",
                        "0.01",
                        Patterns::Double(1e-12),
                        "l on the inlets: epsilon = C_mu^(3/4) k^(3/2) / l, "
                        "in m (about 0.07 times the inlet's width).");
      prm.declare_entry("Initial turbulent kinetic energy",
                        "1e-4",
                        Patterns::Double(1e-20),
                        "k at the start, everywhere, in m^2/s^2.");
      prm.declare_entry("Initial dissipation rate",
                        "1e-4",
                        Patterns::Double(1e-20),
                        "epsilon at the start, everywhere, in m^2/s^3.");
      prm.declare_entry("Maximum viscosity ratio",
                        "1e5",
                        Patterns::Double(1),
                        "nu_t is capped at this multiple of nu_f (a guard "
                        "for the first steps from an arbitrary start).");
      prm.declare_entry("Linear solver tolerance",
                        "1e-10",
                        Patterns::Double(1e-14, 1e-2),
                        "Relative residual of the k and epsilon solves.");
    }

    void
    parse_parameters(ParameterHandler &prm, const RunParameters &run) override
    {
      c_mu          = prm.get_double("C mu");
      c1            = prm.get_double("C1");
      c2            = prm.get_double("C2");
      sigma_k       = prm.get_double("Sigma k");
      sigma_e       = prm.get_double("Sigma epsilon");
      law.kappa     = prm.get_double("Von Karman constant");
      law.intercept = prm.get_double("Log law intercept");
      law.distance  = prm.get_double("Wall distance");
      intensity     = prm.get_double("Inlet turbulence intensity");
      length_scale  = prm.get_double("Inlet length scale");
      initial_k     = prm.get_double("Initial turbulent kinetic energy");
      initial_e     = prm.get_double("Initial dissipation rate");
      max_ratio     = prm.get_double("Maximum viscosity ratio");
      tolerance     = prm.get_double("Linear solver tolerance");
      nu = run.fluid_density > 0 ? run.fluid_viscosity / run.fluid_density :
                                   run.fluid_viscosity;
      law.viscosity = nu;
    }

    std::string
    describe() const override
    {
      return "standard k-epsilon (C_mu " + six_digits(c_mu) + ", C1 " +
             six_digits(c1) + ", C2 " + six_digits(c2) + ", sigma_k " +
             six_digits(sigma_k) + ", sigma_eps " + six_digits(sigma_e) +
             "), wall function kappa " + six_digits(law.kappa) + ", B " +
             six_digits(law.intercept) + ", delta " + six_digits(law.distance) +
             " m";
    }

    const WallLaw *
    wall_law() const override
    {
      return &law;
    }

    void
    set_initial_condition(const FiniteVolumeGeometry<dim> &,
                          State<dim> &state) const override
    {
      std::fill(state.turbulent_energy.begin(),
                state.turbulent_energy.end(),
                initial_k);
      std::fill(state.dissipation.begin(), state.dissipation.end(), initial_e);
    }

    TurbulenceResult
    advance(const double                     dt,
            const FiniteVolumeGeometry<dim> &geometry,
            const TurbulenceInput<dim>      &input,
            State<dim>                      &state) override;

    void
    eddy_viscosity(const FiniteVolumeGeometry<dim> &geometry,
                   const State<dim>                &state,
                   std::vector<double>             &nu_t) const override
    {
      nu_t.assign(geometry.local_index.size(), 0.);
      for (unsigned int c = 0; c < geometry.cells.size(); ++c)
        if (geometry.cells[c].owned)
          nu_t[geometry.cells[c].iterator->active_cell_index()] =
            viscosity(state.turbulent_energy[c], state.dissipation[c]);
    }

  private:
    /** nu_t = C_mu k^2 / epsilon, capped. */
    double
    viscosity(const double k, const double e) const
    {
      return std::min(c_mu * k * k / std::max(e, floor_e), max_ratio * nu);
    }

    /** Solve matrix x = rhs for the owned cells' x; returns iterations. */
    unsigned int
    solve(const FiniteVolumeGeometry<dim> &geometry,
          std::vector<double>             &x,
          TurbulenceResult                &result,
          const char                      *what);

    double  c_mu = 0.09, c1 = 1.44, c2 = 1.92, sigma_k = 1., sigma_e = 1.3;
    WallLaw law;
    double  intensity = 0.05, length_scale = 0.01;
    double  initial_k = 1e-4, initial_e = 1e-4;
    double  max_ratio = 1e5, tolerance = 1e-10, nu = 1.5e-5;
    /** Floors for the round-off of the iterative solves. */
    static constexpr double floor_k = 1e-14, floor_e = 1e-14;

    TrilinosWrappers::SparsityPattern sparsity;
    TrilinosWrappers::SparseMatrix    matrix;
    TrilinosWrappers::MPI::Vector     rhs;
  };

  template <int dim>
  TurbulenceResult
  KEpsilon<dim>::advance(const double                     dt,
                         const FiniteVolumeGeometry<dim> &geometry,
                         const TurbulenceInput<dim>      &input,
                         State<dim>                      &state)
  {
    AssertThrow(dt > 0,
                ExcMessage("Turbulence/Model name = k-epsilon needs a time "
                           "step (dt > 0)."));
    TurbulenceResult   result;
    const unsigned int n     = geometry.cells.size();
    const auto        &cells = geometry.cells;
    const auto        &k_old = state.turbulent_energy;
    const auto        &e_old = state.dissipation;

    // Per cell (owned and ghost): porosity, nu_t and epsilon / k of the
    // start of the step.
    std::vector<double> porosity(n), nu_t(n), rate(n);
    for (unsigned int c = 0; c < n; ++c)
      {
        porosity[c] = std::max(1. - state.phi[c], 1e-3);
        nu_t[c]     = viscosity(k_old[c], e_old[c]);
        rate[c]     = std::max(e_old[c], floor_e) / std::max(k_old[c], floor_k);
      }
    auto velocity = [&](const unsigned int c) {
      return (*input.cell_velocity)[cells[c].iterator->active_cell_index()];
    };

    // The wall and inlet values on the boundary faces.
    const unsigned int  nb = geometry.boundary_faces.size();
    std::vector<double> k_face(nb, 0.), e_face(nb, 0.);
    std::vector<bool>   dirichlet(nb, false);
    double              y_min = std::numeric_limits<double>::max(), y_max = 0;
    for (unsigned int b = 0; b < nb; ++b)
      {
        const auto &face = geometry.boundary_faces[b];
        if (input.face_kind[b] == FluidBoundary::wall)
          {
            Tensor<1, dim> slip =
              input.face_velocity[b] - input.wall_velocity[b];
            slip -= (slip * face.normal) * face.normal;
            const double u_tau = law.friction_velocity(slip.norm());
            k_face[b]          = u_tau * u_tau / std::sqrt(c_mu);
            e_face[b]    = u_tau * u_tau * u_tau / (law.kappa * law.distance);
            dirichlet[b] = true;
            y_min        = std::min(y_min, law.y_plus(u_tau));
            y_max        = std::max(y_max, law.y_plus(u_tau));
          }
        else if (input.face_kind[b] == FluidBoundary::inlet)
          {
            const double u = intensity * input.face_velocity[b].norm();
            k_face[b]      = 1.5 * u * u;
            e_face[b] =
              std::pow(c_mu, 0.75) * std::pow(k_face[b], 1.5) / length_scale;
            dirichlet[b] = true;
          }
      }
    const MPI_Comm comm = geometry.communicator;
    result.y_plus_min   = Utilities::MPI::min(y_min, comm);
    result.y_plus_max   = Utilities::MPI::max(y_max, comm);
    if (result.y_plus_min == std::numeric_limits<double>::max())
      result.y_plus_min = 0;

    geometry.make_sparsity(sparsity);
    std::vector<double> k_new(k_old), e_new(e_old);

    // One equation for k (which = 0) and one for epsilon (which = 1).
    for (unsigned int which = 0; which < 2; ++which)
      {
        const double sigma = which == 0 ? sigma_k : sigma_e;
        matrix.reinit(sparsity);
        rhs.reinit(geometry.owned_dofs, comm);
        auto add = [&](const unsigned int row,
                       const unsigned int col,
                       const double       value) {
          if (cells[row].owned)
            matrix.add(cells[row].dof, cells[col].dof, value);
        };
        for (unsigned int c = 0; c < n; ++c)
          if (cells[c].owned)
            {
              const double volume = porosity[c] * cells[c].volume;
              const double production =
                nu_t[c] *
                input
                  .strain_rate_squared[cells[c].iterator->active_cell_index()];
              const double old  = which == 0 ? k_old[c] : e_old[c];
              const double sink = which == 0 ? rate[c] : c2 * rate[c];
              const double source =
                which == 0 ? production : c1 * rate[c] * production;
              add(c, c, volume * (1. / dt + sink));
              rhs[cells[c].dof] += volume * (old / dt + source);
            }
        for (const auto &f : geometry.interior_faces)
          {
            if (!cells[f.a].owned && !cells[f.b].owned)
              continue;
            // Upwind inflow (advective form): the downstream cell gets
            // |F| (x_down - x_up).
            const double vn = 0.5 * (velocity(f.a) + velocity(f.b)) * f.normal;
            const unsigned int up   = vn > 0 ? f.a : f.b,
                               down = vn > 0 ? f.b : f.a;
            const double flux       = std::abs(vn) * f.area * porosity[up];
            add(down, down, flux);
            add(down, up, -flux);
            const double diffusion =
              f.area / f.distance * 0.5 * (porosity[f.a] + porosity[f.b]) *
              (nu + 0.5 * (nu_t[f.a] + nu_t[f.b]) / sigma);
            add(f.a, f.a, diffusion);
            add(f.a, f.b, -diffusion);
            add(f.b, f.b, diffusion);
            add(f.b, f.a, -diffusion);
          }
        for (unsigned int b = 0; b < nb; ++b)
          {
            if (!dirichlet[b])
              continue;
            const auto  &face  = geometry.boundary_faces[b];
            const double value = which == 0 ? k_face[b] : e_face[b];
            double coefficient = face.area / face.distance * porosity[face.a] *
                                 (nu + nu_t[face.a] / sigma);
            // Inflow through an inlet brings the inlet's value.
            if (input.face_kind[b] == FluidBoundary::inlet)
              coefficient +=
                std::max(-(input.face_velocity[b] * face.normal), 0.) *
                face.area * porosity[face.a];
            add(face.a, face.a, coefficient);
            rhs[cells[face.a].dof] += coefficient * value;
          }
        matrix.compress(VectorOperation::add);
        rhs.compress(VectorOperation::add);
        auto &x = which == 0 ? k_new : e_new;
        result.iterations +=
          solve(geometry, x, result, which == 0 ? "k" : "epsilon");
        if (!result.converged)
          return result;
      }
    bool broken = false;
    for (unsigned int c = 0; c < n; ++c)
      if (cells[c].owned)
        broken = broken || !std::isfinite(k_new[c]) || !std::isfinite(e_new[c]);
    if (Utilities::MPI::logical_or(broken, comm))
      {
        result.converged = false;
        result.note      = "k or epsilon is not a finite number";
        return result;
      }
    unsigned int floored = 0;
    double       ratio   = 0;
    for (unsigned int c = 0; c < n; ++c)
      if (cells[c].owned)
        {
          if (k_new[c] < floor_k || e_new[c] < floor_e)
            ++floored;
          k_new[c] = std::max(k_new[c], floor_k);
          e_new[c] = std::max(e_new[c], floor_e);
          ratio    = std::max(ratio, viscosity(k_new[c], e_new[c]) / nu);
        }
    result.floored_cells       = Utilities::MPI::sum(floored, comm);
    result.max_viscosity_ratio = Utilities::MPI::max(ratio, comm);
    state.turbulent_energy     = k_new;
    state.dissipation          = e_new;
    return result;
  }

  template <int dim>
  unsigned int
  KEpsilon<dim>::solve(const FiniteVolumeGeometry<dim> &geometry,
                       std::vector<double>             &x,
                       TurbulenceResult                &result,
                       const char                      *what)
  {
    const MPI_Comm                comm = geometry.communicator;
    TrilinosWrappers::MPI::Vector solution(geometry.owned_dofs, comm);
    for (unsigned int c = 0; c < geometry.cells.size(); ++c)
      if (geometry.cells[c].owned)
        solution[geometry.cells[c].dof] = x[c];
    solution.compress(VectorOperation::insert);

    TrilinosWrappers::PreconditionAMG                 amg;
    TrilinosWrappers::PreconditionAMG::AdditionalData data;
    data.elliptic        = false;
    data.smoother_sweeps = 2;
    amg.initialize(matrix, data);
    const double  norm = rhs.l2_norm();
    SolverControl control(200, std::max(tolerance * norm, 1e-300));
    // Right preconditioning: the tolerance then bounds the true residual
    // (left preconditioning would measure the AMG-applied one, whose size
    // scales with dt / V).
    SolverGMRES<TrilinosWrappers::MPI::Vector> gmres(
      control,
      SolverGMRES<TrilinosWrappers::MPI::Vector>::AdditionalData(30, true));
    try
      {
        if (norm > 0)
          gmres.solve(matrix, solution, rhs, amg);
        else
          solution = 0;
      }
    catch (const SolverControl::NoConvergence &)
      {
        result.converged = false;
        result.note      = std::string("the ") + what +
                      " solve reached 200 GMRES iterations at relative "
                      "residual " +
                      six_digits(control.last_value() / norm);
      }
    for (unsigned int c = 0; c < geometry.cells.size(); ++c)
      if (geometry.cells[c].owned)
        x[c] = solution[geometry.cells[c].dof];
    return control.last_step();
  }

  SABLE_REGISTER_PLUGIN(TurbulenceModel,
                        KEpsilon,
                        "k-epsilon",
                        "standard k-epsilon (Launder-Spalding constants), "
                        "porosity weighted, with the log-law wall function")
} // namespace Sable
