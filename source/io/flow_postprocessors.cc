#include <deal.II/base/mpi.h>

#include <sable/core/parameters.h>
#include <sable/core/statistics.h>
#include <sable/granular/granular_solver.h>
#include <sable/io/postprocessor.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <limits>
#include <sstream>

namespace Sable
{
  using namespace dealii;

  namespace
  {
    const char *axis_name[3] = {"x", "y", "z"};

    /**
     * The unit vector "up" (against gravity) of a run; without gravity the
     * last axis, the default up.
     */
    template <int dim>
    Tensor<1, dim>
    up_direction(const RunParameters &run)
    {
      Tensor<1, dim> g;
      for (unsigned int d = 0; d < dim; ++d)
        g[d] = run.gravity[d];
      if (g.norm() == 0)
        {
          Tensor<1, dim> up;
          up[dim - 1] = 1.;
          return up;
        }
      return -g / g.norm();
    }

    /** A point (x,y) in the plane of a drum from its entry's text. */
    Point<2>
    plane_point(const std::string &text, const std::string &entry)
    {
      const auto c = parse_doubles(text, 2, entry);
      return Point<2>(c[0], c[1]);
    }
  } // namespace

  /**
   * The grains inside a box (an empty corner leaves it open on that side):
   * their volume, their mass-weighted mean velocity and centroid and the
   * mean solid pressure (columns region_volume, region_velocity_x, ...,
   * region_speed, region_centroid_x, ..., region_pressure). Used to tell a
   * flowing layer from one at rest away from its ends, to check that held
   * material stays put (the centroid's drift, which the velocities after
   * friction do not show), and to measure a discharge rate.
   */
  template <int dim>
  class RegionAverage : public Postprocessor<dim>
  {
  public:
    /** Declare the entries of subsection "Region average". */
    static void
    declare_parameters(ParameterHandler &prm)
    {
      prm.declare_entry("Lower corner",
                        "",
                        Patterns::Anything(),
                        "Lower corner of the box, in m (dim components; "
                        "empty: no lower bound).");
      prm.declare_entry("Upper corner",
                        "",
                        Patterns::Anything(),
                        "Upper corner of the box, in m (dim components; "
                        "empty: no upper bound).");
      prm.declare_entry("Maximum mean speed",
                        "-1",
                        Patterns::Double(),
                        "If not negative, stop the run (non-zero exit) when "
                        "the mean speed in the box exceeds this, in m/s: a "
                        "check that a pile stays at rest.");
      prm.declare_entry("Maximum centroid drift",
                        "-1",
                        Patterns::Double(),
                        "If not negative, stop the run (non-zero exit) when "
                        "the centroid of the grains in the box moves farther "
                        "than this from where it was at the Check from time, "
                        "in m: a check that material held by friction stays "
                        "put (its velocity after friction can vanish while "
                        "the transport still moves it).");
      prm.declare_entry("Check from time",
                        "0",
                        Patterns::Double(0.),
                        "The speed and drift bounds apply from this time on, "
                        "in s (the first steps start from an unloaded "
                        "state).");
      prm.declare_entry("Expected acceleration",
                        "",
                        Patterns::Anything(),
                        "If set (dim components, m/s^2), the mean velocity's "
                        "rate of change between the two times of the "
                        "acceleration window is compared with it at the "
                        "end, relative to its norm.");
      prm.declare_entry("Acceleration window",
                        "0.1,0.2",
                        Patterns::Anything(),
                        "Start and end time of the acceleration measurement, "
                        "in s.");
      prm.declare_entry("Acceleration tolerance",
                        "0.02",
                        Patterns::Double(0.),
                        "Allowed relative deviation from the expected "
                        "acceleration.");
    }

    void
    parse_parameters(ParameterHandler &prm) override
    {
      // An empty corner leaves the box open on that side.
      const auto corner = [&prm](const std::string &entry, const double open) {
        const std::string text = prm.get(entry);
        if (Utilities::trim(text).empty())
          {
            Point<dim> p;
            for (unsigned int d = 0; d < dim; ++d)
              p[d] = open;
            return p;
          }
        return parse_point<dim>(text, "Postprocess/Region average/" + entry);
      };
      lower      = corner("Lower corner", -std::numeric_limits<double>::max());
      upper      = corner("Upper corner", std::numeric_limits<double>::max());
      max_speed  = prm.get_double("Maximum mean speed");
      max_drift  = prm.get_double("Maximum centroid drift");
      check_from = prm.get_double("Check from time");
      check_acceleration =
        !Utilities::trim(prm.get("Expected acceleration")).empty();
      if (check_acceleration)
        {
          const auto a =
            parse_doubles(prm.get("Expected acceleration"),
                          dim,
                          "Postprocess/Region average/Expected acceleration");
          for (unsigned int d = 0; d < dim; ++d)
            expected[d] = a[d];
        }
      const auto w = parse_doubles(prm.get("Acceleration window"),
                                   2,
                                   "Postprocess/Region average/Acceleration "
                                   "window");
      window_start = w[0];
      window_end   = w[1];
      tolerance    = prm.get_double("Acceleration tolerance");
    }

    void
    execute(const StepContext<dim> &ctx, Statistics &statistics) override
    {
      const auto    &cells  = ctx.geometry.cells;
      double         volume = 0, pressure = 0, cell_volume = 0;
      Tensor<1, dim> momentum, moment;
      for (unsigned int c = 0; c < cells.size(); ++c)
        {
          if (!cells[c].owned)
            continue;
          bool inside = true;
          for (unsigned int d = 0; d < dim; ++d)
            inside = inside && cells[c].centroid[d] >= lower[d] &&
                     cells[c].centroid[d] <= upper[d];
          if (!inside)
            continue;
          const double m = ctx.state.phi[c] * cells[c].volume;
          volume += m;
          momentum += m * ctx.state.velocity[c];
          moment += m * Tensor<1, dim>(cells[c].centroid);
          pressure += cells[c].volume * ctx.state.pressure[c];
          cell_volume += cells[c].volume;
        }
      const MPI_Comm comm = ctx.geometry.communicator;
      volume              = Utilities::MPI::sum(volume, comm);
      cell_volume         = Utilities::MPI::sum(cell_volume, comm);
      pressure            = Utilities::MPI::sum(pressure, comm);
      momentum            = Utilities::MPI::sum(momentum, comm);
      moment              = Utilities::MPI::sum(moment, comm);
      const Tensor<1, dim> v =
        volume > 0 ? Tensor<1, dim>(momentum / volume) : Tensor<1, dim>();
      const Tensor<1, dim> centroid =
        volume > 0 ? Tensor<1, dim>(moment / volume) : Tensor<1, dim>();
      statistics.add("region_volume", volume);
      for (unsigned int d = 0; d < dim; ++d)
        statistics.add(std::string("region_velocity_") + axis_name[d], v[d]);
      statistics.add("region_speed", v.norm());
      for (unsigned int d = 0; d < dim; ++d)
        statistics.add(std::string("region_centroid_") + axis_name[d],
                       centroid[d]);
      statistics.add("region_pressure",
                     cell_volume > 0 ? pressure / cell_volume : 0.);
      last_speed = v.norm();
      if (ctx.state.time >= check_from)
        {
          largest_speed = std::max(largest_speed, last_speed);
          // (An empty box has no centroid, and traces have none worth
          // keeping: the reference waits for grains.)
          const bool holds_grains =
            volume > GranularSolver<dim>::holding_fraction * ctx.run.phi_max *
                       cell_volume;
          if (!have_reference && holds_grains)
            {
              reference      = centroid;
              have_reference = true;
            }
          if (have_reference && holds_grains)
            largest_drift =
              std::max(largest_drift, (centroid - reference).norm());
        }
      AssertThrow(max_drift < 0 || largest_drift <= max_drift,
                  ExcMessage("Region average: the centroid of the grains "
                             "moved " +
                             six_digits(largest_drift) +
                             " m by t = " + six_digits(ctx.state.time) +
                             " s, more than Maximum centroid drift = " +
                             six_digits(max_drift) + " m."));
      AssertThrow(max_speed < 0 || ctx.state.time < check_from ||
                    last_speed <= max_speed,
                  ExcMessage("Region average: the mean speed " +
                             six_digits(last_speed) +
                             " m/s at t = " + six_digits(ctx.state.time) +
                             " s exceeds the bound Maximum mean speed = " +
                             six_digits(max_speed) + " m/s."));
      // The velocity at the first step at or after each end of the window.
      if (!have_start && ctx.state.time >= window_start)
        {
          v_start    = v;
          t_start    = ctx.state.time;
          have_start = true;
        }
      if (!have_end && ctx.state.time >= window_end)
        {
          const Tensor<1, dim> a = (v - v_start) / (ctx.state.time - t_start);
          measured               = a;
          have_end               = true;
          if (check_acceleration)
            {
              const double error = (a - expected).norm() / expected.norm();
              acceleration_ok    = error <= tolerance;
              AssertThrow(acceleration_ok,
                          ExcMessage("Region average: the mean acceleration " +
                                     six_digits(a.norm()) +
                                     " m/s^2 differs from "
                                     "the expected " +
                                     six_digits(expected.norm()) +
                                     " m/s^2 by " + six_digits(100 * error) +
                                     "%, more than " +
                                     six_digits(100 * tolerance) + "%."));
            }
        }
    }

    void
    summary(std::ostream &out) const override
    {
      out << "region average: final mean speed " << six_digits(last_speed)
          << " m/s, largest from t = " << six_digits(check_from) << " s "
          << six_digits(largest_speed) << " m/s\n";
      if (max_speed >= 0)
        out << "region average: mean speed <= " << six_digits(max_speed)
            << " m/s: " << (largest_speed <= max_speed ? "yes" : "no") << '\n';
      if (max_drift >= 0)
        out << "region average: centroid drift from t = "
            << six_digits(check_from) << " s " << six_digits(largest_drift)
            << " m <= " << six_digits(max_drift)
            << " m: " << (largest_drift <= max_drift ? "yes" : "no") << '\n';
      if (check_acceleration && have_end)
        out << "region average: acceleration " << six_digits(measured.norm())
            << " m/s^2, expected " << six_digits(expected.norm()) << " within "
            << six_digits(100 * tolerance)
            << "%: " << (acceleration_ok ? "yes" : "no") << '\n';
    }

    void
    serialize(Archive &archive) override
    {
      archive &last_speed &largest_speed &acceleration_ok &v_start &measured &
        t_start &have_start &have_end &reference &have_reference &largest_drift;
    }

  private:
    Point<dim> lower, upper;
    double     last_speed = 0, largest_speed = 0, max_speed = -1;
    /** The centroid at the Check from time, and the drift from it. */
    Tensor<1, dim> reference;
    bool           have_reference = false;
    double         largest_drift = 0, max_drift = -1;
    double         check_from         = 0;
    bool           check_acceleration = false, acceleration_ok = false;
    Tensor<1, dim> expected, v_start, measured;
    double         window_start = 0.1, window_end = 0.2, t_start = 0;
    double         tolerance  = 0.02;
    bool           have_start = false, have_end = false;
  };

  /**
   * The shape of a pile: the front (the largest coordinate along an axis of
   * a cell holding more than a threshold of phi_max), the height (the
   * largest height along -g of such a cell, measured to the top of the
   * cell's centroid layer), the kinetic energy and the largest speed
   * (columns front_position, pile_height, kinetic_energy). For the column
   * collapse.
   */
  template <int dim>
  class PileShape : public Postprocessor<dim>
  {
  public:
    /** Declare the entries of subsection "Pile shape". */
    static void
    declare_parameters(ParameterHandler &prm)
    {
      prm.declare_entry("Threshold",
                        "0.5",
                        Patterns::Double(0., 1.),
                        "A cell belongs to the pile when phi_s exceeds this "
                        "fraction of phi_max.");
      prm.declare_entry("Front axis",
                        "0",
                        Patterns::Integer(0, 2),
                        "The axis along which the front advances.");
      prm.declare_entry("Profile stations",
                        "0",
                        Patterns::Integer(0, 100000),
                        "If positive, the deposit profile A(x) = integral of "
                        "phi_s/phi_max over the cross-section at x (a height "
                        "in m in 2D, an area in m^2 in 3D) at this many "
                        "equidistant stations along the front axis, written "
                        "at the end of the run to height_profile.csv in the "
                        "output directory (exact on axis-aligned cells; for "
                        "refinement studies, as it does not depend on the "
                        "mesh).");
    }

    void
    parse_parameters(ParameterHandler &prm) override
    {
      threshold = prm.get_double("Threshold");
      axis      = prm.get_integer("Front axis");
      stations  = prm.get_integer("Profile stations");
      AssertThrow(axis < dim,
                  ExcMessage("Postprocess/Pile shape/Front axis must be "
                             "below the dimension."));
    }

    void
    execute(const StepContext<dim> &ctx, Statistics &statistics) override
    {
      const auto          &cells = ctx.geometry.cells;
      const Tensor<1, dim> up    = up_direction<dim>(ctx.run);
      double               front = -1e300, height = -1e300, energy = 0;
      for (unsigned int c = 0; c < cells.size(); ++c)
        {
          if (!cells[c].owned)
            continue;
          const double phi = ctx.state.phi[c];
          energy += 0.5 * ctx.run.grain_density * phi * cells[c].volume *
                    ctx.state.velocity[c].norm_square();
          if (phi <= threshold * ctx.run.phi_max)
            continue;
          // The material edge inside the cell, by the fill of the cell:
          // a cell half full along the axis puts the edge at its centroid.
          const double fill = phi / ctx.run.phi_max;
          const double h    = std::pow(cells[c].volume, 1. / dim);
          front = std::max(front, cells[c].centroid[axis] + (fill - 0.5) * h);
          height =
            std::max(height,
                     up * Tensor<1, dim>(cells[c].centroid) + (fill - 0.5) * h);
        }
      const MPI_Comm comm = ctx.geometry.communicator;
      front               = Utilities::MPI::max(front, comm);
      height              = Utilities::MPI::max(height, comm);
      energy              = Utilities::MPI::sum(energy, comm);
      statistics.add("front_position", front);
      statistics.add("pile_height", height);
      statistics.add("kinetic_energy", energy);
      last_front  = front;
      last_height = height;
      if (stations > 0)
        measure_profile(ctx);
    }

    void
    end_of_run(const StepContext<dim> &ctx) override
    {
      if (stations == 0 ||
          Utilities::MPI::this_mpi_process(ctx.geometry.communicator) != 0)
        return;
      const std::string name = ctx.run.output_directory + "/height_profile.csv";
      std::ofstream     out(name);
      out << "x,profile\n" << std::setprecision(10);
      for (unsigned int i = 0; i < stations; ++i)
        out << x0 + (i + 0.5) * (x1 - x0) / stations << ',' << profile[i]
            << '\n';
      AssertThrow(out, ExcMessage("Pile shape: cannot write <" + name + ">."));
    }

    void
    summary(std::ostream &out) const override
    {
      out << "pile shape: front " << six_digits(last_front) << " m, height "
          << six_digits(last_height) << " m\n";
    }

    void
    serialize(Archive &archive) override
    {
      archive &last_front &last_height &x0 &x1 &profile;
    }

  private:
    /**
     * A(x) at the station midpoints: each cell spreads its solid volume
     * (over phi_max) evenly over its extent along the axis.
     */
    void
    measure_profile(const StepContext<dim> &ctx)
    {
      const auto    &cells = ctx.geometry.cells;
      const MPI_Comm comm  = ctx.geometry.communicator;
      double         lo = 1e300, hi = -1e300;
      for (const auto &c : cells)
        if (c.owned)
          for (const unsigned int v : c.iterator->vertex_indices())
            {
              lo = std::min(lo, c.iterator->vertex(v)[axis]);
              hi = std::max(hi, c.iterator->vertex(v)[axis]);
            }
      x0 = Utilities::MPI::min(lo, comm);
      x1 = Utilities::MPI::max(hi, comm);
      profile.assign(stations, 0.);
      const double dx = (x1 - x0) / stations;
      for (unsigned int k = 0; k < cells.size(); ++k)
        if (cells[k].owned && ctx.state.phi[k] > 0)
          {
            double a = 1e300, b = -1e300;
            for (const unsigned int v : cells[k].iterator->vertex_indices())
              {
                a = std::min(a, cells[k].iterator->vertex(v)[axis]);
                b = std::max(b, cells[k].iterator->vertex(v)[axis]);
              }
            const double per_length =
              ctx.state.phi[k] / ctx.run.phi_max * cells[k].volume / (b - a);
            const int first = std::max(0, int(std::ceil((a - x0) / dx - 0.5)));
            const int last =
              std::min(int(stations) - 1, int(std::floor((b - x0) / dx - 0.5)));
            // Stations on a cell edge count half to each side.
            for (int i = first; i <= last; ++i)
              {
                const double x = x0 + (i + 0.5) * dx;
                profile[i] += per_length * (x == a || x == b ? 0.5 : 1.);
              }
          }
      MPI_Allreduce(
        MPI_IN_PLACE, profile.data(), stations, MPI_DOUBLE, MPI_SUM, comm);
    }

    double              threshold = 0.5;
    unsigned int        axis      = 0;
    unsigned int        stations  = 0;
    double              x0 = 0, x1 = 1;
    std::vector<double> profile;
    double              last_front = 0, last_height = 0;
  };

  /**
   * The angle of the free surface of a pile in a drum: a straight line (total
   * least squares) through the centroids of the surface cells (phi_s between
   * 25% and 75% of phi_max) within a radius of a centre, in the plane
   * (x, y). Column surface_angle, in degrees from the horizontal (positive
   * when the surface rises towards +x, as it does for a drum turning
   * counter-clockwise), and surface_flatness, the rms distance of those
   * centroids from the line over the radius.
   */
  template <int dim>
  class SurfaceAngle : public Postprocessor<dim>
  {
  public:
    /** Declare the entries of subsection "Surface angle". */
    static void
    declare_parameters(ParameterHandler &prm)
    {
      prm.declare_entry("Center",
                        "0,0",
                        Patterns::Anything(),
                        "The centre of the measuring window (x,y), in m.");
      prm.declare_entry("Radius",
                        "0.05",
                        Patterns::Double(0.),
                        "Only surface cells closer than this to the centre "
                        "(in the plane) count, in m.");
    }

    void
    parse_parameters(ParameterHandler &prm) override
    {
      center =
        plane_point(prm.get("Center"), "Postprocess/Surface angle/Center");
      radius = prm.get_double("Radius");
    }

    void
    execute(const StepContext<dim> &ctx, Statistics &statistics) override
    {
      const auto &cells = ctx.geometry.cells;
      // Sums for the weighted centroid and the covariance in (x, y).
      double s[6] = {0, 0, 0, 0, 0, 0};
      for (unsigned int c = 0; c < cells.size(); ++c)
        {
          if (!cells[c].owned)
            continue;
          const double fill = ctx.state.phi[c] / ctx.run.phi_max;
          if (fill < 0.25 || fill > 0.75)
            continue;
          const double x = cells[c].centroid[0] - center[0];
          const double y = cells[c].centroid[1] - center[1];
          if (x * x + y * y > radius * radius)
            continue;
          const double w = cells[c].volume;
          s[0] += w;
          s[1] += w * x;
          s[2] += w * y;
          s[3] += w * x * x;
          s[4] += w * x * y;
          s[5] += w * y * y;
        }
      Utilities::MPI::sum(ArrayView<const double>(s, 6),
                          ctx.geometry.communicator,
                          ArrayView<double>(s, 6));
      double angle = 0, flatness = 0;
      if (s[0] > 0)
        {
          const double mx = s[1] / s[0], my = s[2] / s[0];
          const double cxx = s[3] / s[0] - mx * mx;
          const double cxy = s[4] / s[0] - mx * my;
          const double cyy = s[5] / s[0] - my * my;
          // The principal direction of the covariance is the line.
          const double theta = 0.5 * std::atan2(2 * cxy, cxx - cyy);
          angle              = theta * 180 / M_PI;
          // The smaller eigenvalue is the mean squared distance.
          const double l =
            0.5 * (cxx + cyy) -
            std::sqrt(0.25 * (cxx - cyy) * (cxx - cyy) + cxy * cxy);
          flatness = std::sqrt(std::max(l, 0.)) / radius;
        }
      statistics.add("surface_angle", angle);
      statistics.add("surface_flatness", flatness);
      last_angle = angle;
    }

    void
    summary(std::ostream &out) const override
    {
      out << "surface angle: " << six_digits(last_angle) << " degrees\n";
    }

    void
    serialize(Archive &archive) override
    {
      archive &last_angle;
    }

  private:
    Point<2> center;
    double   radius     = 0.05;
    double   last_angle = 0;
  };

  /**
   * How fast the grains turn about an axis (along z, through a centre in
   * the plane (x, y)): the angular velocity of the rigid rotation nearest to
   * the velocity field, omega = sum m (r x v)_z / sum m |r|^2 with m the
   * solid volume of a cell and r its centroid's offset from the axis in the
   * plane. A bed that turns with a drum's wall gives the wall's angular
   * velocity; one that the wall slides under gives less. Column
   * bed_rotation_rate, in rad/s (positive counter-clockwise). With an
   * Expected rotation rate the run stops (non-zero exit) when the rate
   * leaves its band within the check window.
   */
  template <int dim>
  class BedRotation : public Postprocessor<dim>
  {
  public:
    /** Declare the entries of subsection "Bed rotation". */
    static void
    declare_parameters(ParameterHandler &prm)
    {
      prm.declare_entry("Center",
                        "0,0",
                        Patterns::Anything(),
                        "The axis of rotation (x,y), in m; in 3D the axis "
                        "is along z. (Not taken from Boundary "
                        "conditions/Rotation center: set both.)");
      prm.declare_entry("Expected rotation rate",
                        "",
                        Patterns::Anything(),
                        "If set (rad/s), the bed's rotation rate is compared "
                        "with it at every step of the check window, relative "
                        "to its magnitude: a check that a moving wall drags "
                        "the grains with it.");
      prm.declare_entry("Rotation tolerance",
                        "0.05",
                        Patterns::Double(0.),
                        "Allowed relative deviation from the expected "
                        "rotation rate.");
      prm.declare_entry("Check window",
                        "0,1e300",
                        Patterns::Anything(),
                        "Start and end time of the check, in s: it applies "
                        "to the steps that end after the start and not "
                        "after the end (never to the state at t = 0, where "
                        "a drum starts at rest).");
    }

    void
    parse_parameters(ParameterHandler &prm) override
    {
      center =
        plane_point(prm.get("Center"), "Postprocess/Bed rotation/Center");
      check_rate = !Utilities::trim(prm.get("Expected rotation rate")).empty();
      if (check_rate)
        expected = parse_doubles(prm.get("Expected rotation rate"),
                                 1,
                                 "Postprocess/Bed rotation/Expected rotation "
                                 "rate")[0];
      AssertThrow(!check_rate || expected != 0,
                  ExcMessage("Postprocess/Bed rotation/Expected rotation "
                             "rate must not be 0 (the tolerance is relative "
                             "to it)."));
      tolerance    = prm.get_double("Rotation tolerance");
      const auto w = parse_doubles(prm.get("Check window"),
                                   2,
                                   "Postprocess/Bed rotation/Check window");
      window_start = w[0];
      window_end   = w[1];
      AssertThrow(window_start <= window_end,
                  ExcMessage("Postprocess/Bed rotation/Check window: the "
                             "start " +
                             six_digits(window_start) + " s is after the end " +
                             six_digits(window_end) + " s."));
    }

    void
    execute(const StepContext<dim> &ctx, Statistics &statistics) override
    {
      const auto &cells = ctx.geometry.cells;
      double      s[2]  = {0, 0}; // sum m (r x v)_z, sum m |r|^2
      for (unsigned int c = 0; c < cells.size(); ++c)
        {
          if (!cells[c].owned || ctx.state.phi[c] <= 0)
            continue;
          const double m = ctx.state.phi[c] * cells[c].volume;
          const double x = cells[c].centroid[0] - center[0];
          const double y = cells[c].centroid[1] - center[1];
          const auto  &v = ctx.state.velocity[c];
          s[0] += m * (x * v[1] - y * v[0]);
          s[1] += m * (x * x + y * y);
        }
      Utilities::MPI::sum(ArrayView<const double>(s, 2),
                          ctx.geometry.communicator,
                          ArrayView<double>(s, 2));
      last_rate = s[1] > 0 ? s[0] / s[1] : 0.;
      statistics.add("bed_rotation_rate", last_rate);
      const double t = ctx.state.time;
      if (t <= window_start || t > window_end)
        return;
      AssertThrow(!check_rate || s[1] > 0,
                  ExcMessage("Bed rotation: there are no grains at t = " +
                             six_digits(t) +
                             " s to compare with the Expected rotation "
                             "rate."));
      lowest        = have_extremes ? std::min(lowest, last_rate) : last_rate;
      highest       = have_extremes ? std::max(highest, last_rate) : last_rate;
      last_checked  = t;
      have_extremes = true;
      if (!check_rate)
        return;
      const double error = std::abs(last_rate - expected) / std::abs(expected);
      AssertThrow(within_band(last_rate),
                  ExcMessage(
                    "Bed rotation: the grains turn at " +
                    six_digits(last_rate) + " rad/s at t = " + six_digits(t) +
                    " s, " + six_digits(100 * error) + "% from the expected " +
                    six_digits(expected) + " rad/s (Rotation tolerance " +
                    six_digits(100 * tolerance) + "%)."));
    }

    void
    summary(std::ostream &out) const override
    {
      out << "bed rotation: final rate " << six_digits(last_rate) << " rad/s\n";
      if (have_extremes)
        out << "bed rotation: from t = " << six_digits(window_start) << " s to "
            << six_digits(last_checked) << " s between " << six_digits(lowest)
            << " and " << six_digits(highest) << " rad/s\n";
      if (check_rate && have_extremes)
        out << "bed rotation: expected " << six_digits(expected)
            << " rad/s within " << six_digits(100 * tolerance) << "%: "
            << (within_band(lowest) && within_band(highest) ? "yes" : "no")
            << '\n';
    }

    void
    serialize(Archive &archive) override
    {
      archive &last_rate &lowest &highest &last_checked &have_extremes;
    }

  private:
    /** Whether @p rate lies within the band around the expected rate. */
    bool
    within_band(const double rate) const
    {
      return std::abs(rate - expected) <= tolerance * std::abs(expected);
    }

    /** The axis, in the plane (x, y). */
    Point<2> center;
    /** Whether an Expected rotation rate is checked, and its band. */
    bool   check_rate = false;
    double expected = 0, tolerance = 0.05;
    double window_start = 0, window_end = 1e300;
    /** The last rate, and the extremes over the steps checked so far (up to
     * last_checked), once have_extremes. */
    double last_rate = 0, lowest = 0, highest = 0, last_checked = 0;
    bool   have_extremes = false;
  };

  /**
   * The fluid across a channel: the bulk velocity (the volume mean of the
   * velocity along the flow axis, column fluid_bulk_velocity) after every
   * step and, at the end of the run, the profile of the velocity, k,
   * epsilon and nu_t in bins along the wall-normal axis (file
   * fluid_profile.csv in the output directory; each cell counts in the bin
   * of its centroid, so give as many bins as cells across).
   */
  template <int dim>
  class FluidProfile : public Postprocessor<dim>
  {
  public:
    /** Declare the entries of subsection "Fluid profile". */
    static void
    declare_parameters(ParameterHandler &prm)
    {
      prm.declare_entry("Wall-normal axis",
                        "1",
                        Patterns::Integer(0, 2),
                        "The coordinate across the channel (0: x, 1: y, "
                        "2: z).");
      prm.declare_entry("Flow axis",
                        "0",
                        Patterns::Integer(0, 2),
                        "The coordinate along the flow.");
      prm.declare_entry("Number of bins",
                        "16",
                        Patterns::Integer(1),
                        "Bins of the profile across the channel.");
    }

    void
    parse_parameters(ParameterHandler &prm) override
    {
      normal = prm.get_integer("Wall-normal axis");
      flow   = prm.get_integer("Flow axis");
      bins   = prm.get_integer("Number of bins");
      AssertThrow(normal < dim && flow < dim && normal != flow,
                  ExcMessage("Postprocess/Fluid profile: the wall-normal "
                             "and flow axes must differ and be below the "
                             "dimension."));
    }

    void
    execute(const StepContext<dim> &ctx, Statistics &statistics) override
    {
      AssertThrow(ctx.fluid_velocity,
                  ExcMessage("Postprocess/Fluid profile needs Fluid/Enabled "
                             "= true."));
      double volume = 0, flux = 0;
      for (const auto &c : ctx.geometry.cells)
        if (c.owned)
          {
            volume += c.volume;
            flux +=
              c.volume *
              (*ctx.fluid_velocity)[c.iterator->active_cell_index()][flow];
          }
      const MPI_Comm comm = ctx.geometry.communicator;
      bulk =
        Utilities::MPI::sum(flux, comm) / Utilities::MPI::sum(volume, comm);
      statistics.add("fluid_bulk_velocity", bulk);
    }

    void
    end_of_run(const StepContext<dim> &ctx) override
    {
      const auto &cells = ctx.geometry.cells;
      double      lo = std::numeric_limits<double>::max(), hi = -lo;
      for (const auto &c : cells)
        if (c.owned)
          for (const auto v : c.iterator->vertex_indices())
            {
              lo = std::min(lo, c.iterator->vertex(v)[normal]);
              hi = std::max(hi, c.iterator->vertex(v)[normal]);
            }
      const MPI_Comm comm = ctx.geometry.communicator;
      lo                  = Utilities::MPI::min(lo, comm);
      hi                  = Utilities::MPI::max(hi, comm);
      // Per bin: volume, and volume times u, k, epsilon, nu_t.
      std::vector<double> sums(5 * bins, 0.);
      for (const auto &c : cells)
        if (c.owned)
          {
            const unsigned int a = c.iterator->active_cell_index();
            const unsigned int i =
              std::min<unsigned int>(bins - 1,
                                     static_cast<unsigned int>(
                                       (c.centroid[normal] - lo) / (hi - lo) *
                                       bins));
            const unsigned int local = &c - &cells[0];
            sums[5 * i] += c.volume;
            sums[5 * i + 1] += c.volume * (*ctx.fluid_velocity)[a][flow];
            sums[5 * i + 2] += c.volume * ctx.state.turbulent_energy[local];
            sums[5 * i + 3] += c.volume * ctx.state.dissipation[local];
            if (ctx.eddy_viscosity)
              sums[5 * i + 4] += c.volume * (*ctx.eddy_viscosity)[a];
          }
      Utilities::MPI::sum(sums, comm, sums);
      if (Utilities::MPI::this_mpi_process(comm) != 0)
        return;
      const std::string name = ctx.run.output_directory + "/fluid_profile.csv";
      std::ofstream     out(name);
      out << axis_name[normal] << ",velocity,k,epsilon,nu_t\n"
          << std::setprecision(10);
      for (unsigned int i = 0; i < bins; ++i)
        if (sums[5 * i] > 0)
          {
            out << lo + (i + 0.5) * (hi - lo) / bins;
            for (unsigned int j = 1; j < 5; ++j)
              out << ',' << sums[5 * i + j] / sums[5 * i];
            out << '\n';
          }
      AssertThrow(out,
                  ExcMessage("Fluid profile: cannot write <" + name + ">."));
    }

    void
    summary(std::ostream &out) const override
    {
      out << "fluid profile: bulk velocity " << six_digits(bulk) << " m/s\n";
    }

    void
    serialize(Archive &archive) override
    {
      archive &bulk;
    }

  private:
    unsigned int normal = 1, flow = 0, bins = 16;
    double       bulk = 0;
  };
} // namespace Sable

SABLE_REGISTER_PLUGIN(Sable::Postprocessor,
                      Sable::FluidProfile,
                      "fluid profile",
                      "bulk velocity and the velocity, k, epsilon and nu_t "
                      "across a channel")
SABLE_REGISTER_PLUGIN(Sable::Postprocessor,
                      Sable::RegionAverage,
                      "region average",
                      "volume, mean velocity and mean p_s of the grains in "
                      "a box")
SABLE_REGISTER_PLUGIN(Sable::Postprocessor,
                      Sable::PileShape,
                      "pile shape",
                      "front position, height and kinetic energy of a pile")
SABLE_REGISTER_PLUGIN(Sable::Postprocessor,
                      Sable::SurfaceAngle,
                      "surface angle",
                      "angle and flatness of the free surface in a drum")
SABLE_REGISTER_PLUGIN(Sable::Postprocessor,
                      Sable::BedRotation,
                      "bed rotation",
                      "the angular velocity of the grains about an axis "
                      "(the rigid rotation nearest to their motion)")
