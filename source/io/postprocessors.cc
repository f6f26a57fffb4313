#include <deal.II/base/mpi.h>

#include <sable/core/statistics.h>
#include <sable/granular/granular_solver.h>
#include <sable/io/postprocessor.h>

#include <cmath>
#include <iomanip>
#include <sstream>

namespace Sable
{
  using namespace dealii;

  namespace
  {
  } // namespace

  void
  declare_postprocessor_parameters(ParameterHandler &prm)
  {
    using Registry = PluginRegistry<Postprocessor<2>>;
    prm.enter_subsection("Postprocess");
    prm.declare_entry("List of postprocessors",
                      "invariants",
                      Patterns::MultipleSelection(Registry::names()),
                      "Postprocessors run after every step:" +
                        Registry::descriptions());
    Registry::declare_all(prm);
    prm.leave_subsection();
  }

  /**
   * The discrete invariants of doc/theory.md after every step: packing
   * max phi_s <= phi_max (1 + tol), positivity phi_s >= -tol, p_s >= 0, the
   * QP residual below its tolerance, and the solid volume changing only by
   * the boundary fluxes. A violated bound ends the run with a message.
   */
  template <int dim>
  class Invariants : public Postprocessor<dim>
  {
  public:
    /** Declare the entries of subsection "Invariants". */
    static void
    declare_parameters(ParameterHandler &prm)
    {
      prm.declare_entry("Packing tolerance",
                        "1e-6",
                        Patterns::Double(0.),
                        "Allowed max phi_s / phi_max - 1 (dimensionless).");
      prm.declare_entry("Positivity tolerance",
                        "1e-12",
                        Patterns::Double(0.),
                        "Allowed -min phi_s (dimensionless).");
      prm.declare_entry("Volume tolerance",
                        "1e-12",
                        Patterns::Double(0.),
                        "Allowed change of the solid volume per step beyond "
                        "the boundary fluxes, relative to the volume.");
      prm.declare_entry("Transport tolerance",
                        "1e-12",
                        Patterns::Double(0.),
                        "Allowed max |phi^{n+1} - (phi~ - A p / V)|: the "
                        "transported field against the one the QP "
                        "constrained (dimensionless).");
      prm.declare_entry("Check",
                        "true",
                        Patterns::Bool(),
                        "Stop the run when a bound is violated.");
    }

    void
    parse_parameters(ParameterHandler &prm) override
    {
      packing_tol   = prm.get_double("Packing tolerance");
      positive_tol  = prm.get_double("Positivity tolerance");
      volume_tol    = prm.get_double("Volume tolerance");
      transport_tol = prm.get_double("Transport tolerance");
      enforce       = prm.get_bool("Check");
    }

    void
    execute(const StepContext<dim> &ctx, Statistics &statistics) override
    {
      const auto &cells = ctx.geometry.cells;
      double      pmin = 1e300, phimin = 1e300, phimax = -1e300;
      for (unsigned int c = 0; c < cells.size(); ++c)
        if (cells[c].owned)
          {
            pmin   = std::min(pmin, ctx.state.pressure[c]);
            phimin = std::min(phimin, ctx.state.phi[c]);
            phimax = std::max(phimax, ctx.state.phi[c]);
          }
      const MPI_Comm comm = ctx.geometry.communicator;
      pmin                = Utilities::MPI::min(pmin, comm);
      phimin              = Utilities::MPI::min(phimin, comm);
      phimax              = Utilities::MPI::max(phimax, comm);
      const double excess = phimax / ctx.run.phi_max - 1.;
      const double volume_error =
        ctx.previous_solid_volume > 0 ?
          std::abs(ctx.solid_volume - ctx.previous_solid_volume -
                   ctx.boundary_exchange) /
            ctx.previous_solid_volume :
          0.;
      worst_excess    = std::max(worst_excess, excess);
      worst_negative  = std::max(worst_negative, -phimin);
      worst_volume    = std::max(worst_volume, volume_error);
      worst_residual  = std::max(worst_residual, ctx.qp_residual);
      tolerance       = ctx.qp_tolerance;
      worst_transport = std::max(worst_transport, ctx.transport_mismatch);
      min_pressure    = std::min(min_pressure, pmin);
      statistics.add("solid_volume_error", volume_error);
      ++steps;
      if (!enforce)
        return;
      const std::string at = " at step " + std::to_string(ctx.state.step) +
                             ", t = " + six_digits(ctx.state.time) + ".";
      AssertThrow(excess <= packing_tol,
                  ExcMessage("Invariant violated: max phi_s / phi_max - 1 = " +
                             six_digits(excess) +
                             " exceeds the packing tolerance " +
                             six_digits(packing_tol) + at));
      AssertThrow(-phimin <= positive_tol,
                  ExcMessage(
                    "Invariant violated: min phi_s = " + six_digits(phimin) +
                    " is below -" + six_digits(positive_tol) + at));
      AssertThrow(pmin >= 0,
                  ExcMessage("Invariant violated: min p_s = " +
                             six_digits(pmin) + " < 0" + at));
      AssertThrow(volume_error <= volume_tol,
                  ExcMessage("Invariant violated: the solid volume changed "
                             "by " +
                             six_digits(volume_error) +
                             " (relative) beyond the boundary fluxes, more "
                             "than " +
                             six_digits(volume_tol) + at));
      AssertThrow(ctx.transport_mismatch <= transport_tol,
                  ExcMessage("Invariant violated: the transported phi_s "
                             "differs by " +
                             six_digits(ctx.transport_mismatch) +
                             " from the field the QP constrained" + at));
      AssertThrow(ctx.qp_residual <= ctx.qp_tolerance,
                  ExcMessage("Invariant violated: QP residual " +
                             six_digits(ctx.qp_residual) + " above " +
                             six_digits(ctx.qp_tolerance) + at));
    }

    void
    summary(std::ostream &out) const override
    {
      out << "invariants: steps checked " << steps << '\n'
          << "invariants: max phi_s/phi_max - 1 <= " << six_digits(packing_tol)
          << ": " << (worst_excess <= packing_tol ? "yes" : "no") << '\n'
          << "invariants: min phi_s >= -" << six_digits(positive_tol) << ": "
          << (worst_negative <= positive_tol ? "yes" : "no") << '\n'
          << "invariants: min p_s >= 0: " << (min_pressure >= 0 ? "yes" : "no")
          << '\n'
          << "invariants: solid volume error <= " << six_digits(volume_tol)
          << ": " << (worst_volume <= volume_tol ? "yes" : "no") << '\n'
          << "invariants: transported phi_s = constrained phi_s within "
          << six_digits(transport_tol) << ": "
          << (worst_transport <= transport_tol ? "yes" : "no") << '\n'
          << "invariants: QP residual below tolerance: "
          << (worst_residual <= tolerance ? "yes" : "no") << '\n';
    }

    void
    serialize(Archive &archive) override
    {
      archive &worst_excess &worst_negative &worst_volume &worst_residual
        &min_pressure &worst_transport &steps;
    }

  private:
    double       packing_tol = 1e-6, positive_tol = 1e-12, volume_tol = 1e-12;
    double       transport_tol = 1e-12, worst_transport = 0, tolerance = 1e-6;
    bool         enforce      = true;
    double       worst_excess = -1e300, worst_negative = -1e300;
    double       worst_volume = 0, worst_residual = 0, min_pressure = 1e300;
    unsigned int steps = 0;
  };

  /**
   * A packed bed at rest: compares p_s with phi_max (rho_s - rho_f) |g|
   * (H - y) below the bed top H, as the volume-weighted relative L1 and the
   * relative max error, and records the largest grain speed. Optional bounds
   * end the run when exceeded.
   */
  template <int dim>
  class PackedBed : public Postprocessor<dim>
  {
  public:
    /** Declare the entries of subsection "Packed bed". */
    static void
    declare_parameters(ParameterHandler &prm)
    {
      prm.declare_entry("Bed height",
                        "0.5",
                        Patterns::Double(),
                        "Height H of the bed top, in m (along -g).");
      prm.declare_entry("Bed base",
                        "0",
                        Patterns::Double(),
                        "Height of the floor, in m (along -g).");
      prm.declare_entry("Maximum speed",
                        "-1",
                        Patterns::Double(),
                        "Stop the run if any grain moves faster, in m/s "
                        "(negative: no check).");
      prm.declare_entry("Maximum relative L1 error",
                        "-1",
                        Patterns::Double(),
                        "Stop the run if the p_s error exceeds this "
                        "(negative: no check).");
    }

    void
    parse_parameters(ParameterHandler &prm) override
    {
      H         = prm.get_double("Bed height");
      base      = prm.get_double("Bed base");
      max_speed = prm.get_double("Maximum speed");
      max_error = prm.get_double("Maximum relative L1 error");
    }

    void
    execute(const StepContext<dim> &ctx, Statistics &statistics) override
    {
      const auto    &cells = ctx.geometry.cells;
      Tensor<1, dim> g;
      for (unsigned int d = 0; d < dim; ++d)
        g[d] = ctx.run.gravity[d];
      const double   gn      = g.norm();
      Tensor<1, dim> up      = -g / gn;
      const double   rho_eff = ctx.run.grain_density - ctx.run.fluid_density;
      double         err = 0, norm = 0, emax = 0, pmax = 0, vmax = 0;
      for (unsigned int c = 0; c < cells.size(); ++c)
        if (cells[c].owned)
          {
            if (ctx.state.phi[c] >
                GranularSolver<dim>::holding_fraction * ctx.run.phi_max)
              vmax = std::max(vmax, ctx.state.velocity[c].norm());
            const double y = cells[c].centroid * up;
            if (y >= H || y < base)
              continue;
            const double exact = ctx.run.phi_max * rho_eff * gn * (H - y);
            const double e     = std::abs(ctx.state.pressure[c] - exact);
            err += e * cells[c].volume;
            norm += exact * cells[c].volume;
            emax = std::max(emax, e);
            pmax = std::max(pmax, exact);
          }
      const MPI_Comm comm = ctx.geometry.communicator;
      err                 = Utilities::MPI::sum(err, comm);
      norm                = Utilities::MPI::sum(norm, comm);
      emax                = Utilities::MPI::max(emax, comm);
      pmax                = Utilities::MPI::max(pmax, comm);
      vmax                = Utilities::MPI::max(vmax, comm);
      l1                  = norm > 0 ? err / norm : 0;
      linf                = pmax > 0 ? emax / pmax : 0;
      speed               = vmax;
      worst_speed         = std::max(worst_speed, vmax);
      statistics.add("packed_bed_p_error_l1", l1);
      statistics.add("packed_bed_p_error_linf", linf);
      statistics.add("max_speed", vmax);
      const std::string at = " at step " + std::to_string(ctx.state.step);
      AssertThrow(max_speed < 0 || vmax <= max_speed,
                  ExcMessage("Packed bed: grain speed " + six_digits(vmax) +
                             " m/s exceeds the bound " + six_digits(max_speed) +
                             at));
      AssertThrow(max_error < 0 || l1 <= max_error,
                  ExcMessage("Packed bed: relative L1 error of p_s " +
                             six_digits(l1) + " exceeds the bound " +
                             six_digits(max_error) + at));
    }

    void
    summary(std::ostream &out) const override
    {
      out << "packed bed: relative L1 error of p_s = " << six_digits(l1) << '\n'
          << "packed bed: relative max error of p_s = " << six_digits(linf)
          << '\n';
      if (max_speed >= 0)
        out << "packed bed: max grain speed over the run <= "
            << six_digits(max_speed)
            << " m/s: " << (worst_speed <= max_speed ? "yes" : "no") << '\n';
    }

    /** The last errors, for test programs. */
    double l1 = 0, linf = 0, speed = 0;

    void
    serialize(Archive &archive) override
    {
      archive &l1 &linf &speed &worst_speed;
    }

  private:
    double H = 0.5, base = 0, max_speed = -1, max_error = -1;
    double worst_speed = 0;
  };

  /**
   * A free-falling blob: the height of the centre of mass against the exact
   * solution of the time discretisation (v += g dt, y += v dt, which differs
   * from y0 - g t^2/2 by g t dt / 2 at constant dt) and against
   * y0 - g t^2 / 2, until the comparison end time (before the blob reaches
   * the floor).
   */
  template <int dim>
  class FreeFall : public Postprocessor<dim>
  {
  public:
    /** Declare the entries of subsection "Free fall". */
    static void
    declare_parameters(ParameterHandler &prm)
    {
      prm.declare_entry("End of comparison",
                        "0.1",
                        Patterns::Double(0.),
                        "Compare until this time, in s (before contact).");
      prm.declare_entry("Tolerance",
                        "1e-9",
                        Patterns::Double(0.),
                        "Allowed distance from the discrete free fall, "
                        "relative to the height of the domain.");
    }

    void
    parse_parameters(ParameterHandler &prm) override
    {
      end = prm.get_double("End of comparison");
      tol = prm.get_double("Tolerance");
    }

    void
    execute(const StepContext<dim> &ctx, Statistics &statistics) override
    {
      const auto    &cells = ctx.geometry.cells;
      Tensor<1, dim> g;
      for (unsigned int d = 0; d < dim; ++d)
        g[d] = ctx.run.gravity[d] *
               (1. - ctx.run.fluid_density / ctx.run.grain_density);
      const double   gn = g.norm();
      Tensor<1, dim> up = -g / gn;
      double         m = 0, my = 0;
      for (unsigned int c = 0; c < cells.size(); ++c)
        if (cells[c].owned)
          {
            const double w = ctx.state.phi[c] * cells[c].volume;
            m += w;
            my += w * (cells[c].centroid * up);
          }
      const MPI_Comm comm = ctx.geometry.communicator;
      m                   = Utilities::MPI::sum(m, comm);
      my                  = Utilities::MPI::sum(my, comm);
      const double y      = my / m;
      if (ctx.state.step == 0)
        {
          y0 = y_discrete = y;
          v_discrete      = 0;
        }
      else
        {
          v_discrete -= gn * ctx.state.dt;
          y_discrete += v_discrete * ctx.state.dt;
        }
      const double t = ctx.state.time;
      error_discrete = std::abs(y - y_discrete);
      error_exact    = std::abs(y - (y0 - 0.5 * gn * t * t));
      statistics.add("free_fall_height", y);
      statistics.add("free_fall_error", error_discrete);
      if (t <= end + 1e-12)
        {
          worst            = std::max(worst, error_discrete);
          drop             = y0 - y;
          last_exact_error = error_exact;
          compared_until   = t;
          AssertThrow(error_discrete <= tol * (1 + y0),
                      ExcMessage("Free fall: the centre of mass is " +
                                 six_digits(error_discrete) +
                                 " m from the discrete free fall at t = " +
                                 six_digits(t) + ", more than the tolerance."));
        }
    }

    void
    summary(std::ostream &out) const override
    {
      out << "free fall: compared until t = " << six_digits(compared_until)
          << '\n'
          << "free fall: drop of the centre of mass = " << six_digits(drop)
          << " m\n"
          << "free fall: distance from the discrete free fall <= "
          << six_digits(tol)
          << " (relative): " << (worst <= tol * (1 + y0) ? "yes" : "no") << '\n'
          << "free fall: distance from y0 - g t^2/2 = "
          << six_digits(last_exact_error) << " m\n";
    }

    void
    serialize(Archive &archive) override
    {
      archive &y0 &y_discrete &v_discrete &error_discrete &error_exact &worst
        &drop &last_exact_error &compared_until;
    }

  private:
    double end = 0.1, tol = 1e-9;
    double y0 = 0, y_discrete = 0, v_discrete = 0;
    double error_discrete = 0, error_exact = 0, worst = 0, drop = 0;
    double last_exact_error = 0, compared_until = 0;
  };
} // namespace Sable

SABLE_REGISTER_PLUGIN(Sable::Postprocessor,
                      Sable::Invariants,
                      "invariants",
                      "packing, positivity, p_s >= 0, QP residual and solid "
                      "volume after every step")
SABLE_REGISTER_PLUGIN(Sable::Postprocessor,
                      Sable::PackedBed,
                      "packed bed",
                      "p_s against the hydrostatic packed bed, max speed")
SABLE_REGISTER_PLUGIN(Sable::Postprocessor,
                      Sable::FreeFall,
                      "free fall",
                      "centre of mass against free fall")
