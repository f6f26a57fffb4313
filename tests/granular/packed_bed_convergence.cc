// Invariant 7: a packed bed at rest under gravity has
// p_s = phi_max rho_s |g| (H - y). The bed top H lies inside a layer of cells
// (never on a face), so the free-surface treatment is what converges. The
// scheme places p_s = 0 at the surface inside the partly filled cell, at the
// height its fill gives (ghost fluid), so the loaded cells below carry the
// exact weight; what remains is the surface cell itself, which bears no load
// (p_s = 0 where the exact value is up to rho_s phi_max |g| h / 2): one row of
// cells, second order in the relative L1 error, not monotone in h for one
// fixed H. So each mesh is run for four bed heights spread over the surface
// cell and the largest error counts. (Before the ghost-fluid surface, p_s = 0
// sat at the surface cell's centroid and the order was 1.) The test asserts an
// observed order of at least 1.2
// between successive refinements and a finest error below 2%, on a uniform
// box, an adaptive mesh refined at the surface, a randomly distorted box and
// a half-filled disc (curved boundary).
#include <deal.II/base/mpi.h>
#include <deal.II/base/parameter_handler.h>

#include <sable/simulator/simulator.h>

#include <cmath>
#include <fstream>
#include <functional>
#include <iomanip>
#include <sstream>
#include <tuple>

using namespace dealii;

namespace
{
  const char *common = R"(
set Dimension = 2
set Testing = false
set Output directory = output-packed-bed-convergence
subsection Time stepping
  set End time = 0.005
  set Maximum time step = 1e-3
  set Progress interval = 1000
end
subsection Solid pressure
  set Solver name = active set
end
subsection Postprocess
  set List of postprocessors = invariants, packed bed
end
subsection Output
  set Format = none
end
)";

  std::string
  box(const unsigned int n, const double distortion, const double H)
  {
    std::ostringstream s;
    s << "subsection Geometry\n set Model name = box\n subsection Box\n"
      << "  set Extents = 1,1\n  set Subdivisions = " << n << "," << n
      << "\n  set Random distortion = " << distortion << "\n end\nend\n"
      << "subsection Initial condition\n set Model name = box\n"
      << " subsection Box\n  set Lower corner = 0,0\n"
      << "  set Upper corner = 1," << H << "\n end\nend\n"
      << "subsection Postprocess\n subsection Packed bed\n"
      << "  set Bed height = " << H << "\n end\nend\n";
    return s.str();
  }

  std::string
  adaptive(const unsigned int levels, const double H)
  {
    std::ostringstream s;
    s << box(8, 0, H) << "subsection Mesh refinement\n"
      << " set Initial adaptive refinement = " << levels << "\n"
      << " set Maximum level = " << levels << "\n"
      << " set Refinement threshold = 0.02\n"
      << " set Criteria = free surface\nend\n";
    return s.str();
  }

  std::string
  disc(const unsigned int refinements, const double H)
  {
    std::ostringstream s;
    s << "subsection Geometry\n set Model name = drum\n subsection Drum\n"
      << "  set Radius = 0.1\n end\nend\n"
      << "subsection Mesh refinement\n set Initial global refinement = "
      << refinements << "\nend\n"
      << "subsection Initial condition\n set Model name = box\n"
      << " subsection Box\n  set Lower corner = -1,-1\n"
      << "  set Upper corner = 1," << H << "\n end\nend\n"
      << "subsection Postprocess\n subsection Packed bed\n"
      << "  set Bed height = " << H << "\n  set Bed base = -1\n end\nend\n";
    return s.str();
  }

  /** Run one case; return the relative L1 error of p_s and the cells. */
  std::pair<double, unsigned int>
  run(const std::string &text)
  {
    ParameterHandler prm;
    Sable::Simulator<2>::declare_parameters(prm);
    prm.parse_input_from_string(std::string(common) + text);
    Sable::Simulator<2> simulator(prm, MPI_COMM_WORLD);
    simulator.run();
    return {simulator.statistics().last("packed_bed_p_error_l1"),
            static_cast<unsigned int>(simulator.statistics().last("n_cells"))};
  }
} // namespace

int
main(int argc, char **argv)
{
  Utilities::MPI::MPI_InitFinalize mpi(argc, argv, 1);
  std::ostringstream               out;
  bool                             ok = true;
  // The bed top at these fractions of the surface cell (of size h).
  const std::vector<double> theta = {0.1, 0.35, 0.6, 0.85};
  using Maker = std::function<std::string(unsigned int, double)>;
  const std::vector<std::tuple<std::string, Maker, std::vector<double>>> cases =
    {{"uniform box",
      [](unsigned int n, double H) { return box(n, 0, H); },
      {8, 16, 32}},
     {"adaptive box (8^2 refined at the surface)",
      [](unsigned int l, double H) { return adaptive(l, H); },
      {1, 2, 3}},
     {"distorted box (8^2 coarse cells moved by up to 0.25 h, refined)",
      [](unsigned int l, double H) {
        return box(8, 0.25, H) +
               "subsection Mesh refinement\n set Initial global refinement = " +
               std::to_string(l) + "\nend\n";
      },
      {0, 1, 2}},
     {"half-filled disc",
      [](unsigned int r, double H) { return disc(r, H); },
      {3, 4, 5}}};
  for (const auto &[name, make, levels] : cases)
    {
      std::vector<double> e;
      out << name << ":\n";
      for (const double level : levels)
        {
          // Surface cell size: 1/n for the uniform box, 1/(8 2^l) for the
          // adaptive and distorted ones, about R / 2^r in the disc.
          const double h     = name[0] == 'u' ? 1. / level :
                               name[0] == 'a' ? 1. / (8 * std::pow(2., level)) :
                               name[0] == 'd' ? 1. / (8 * std::pow(2., level)) :
                                                0.1 / std::pow(2., level);
          double       worst = 0;
          unsigned int cells = 0;
          for (const double t : theta)
            {
              const double H = (name[0] == 'h' ? 0. : 0.5) + t * h;
              const auto   r = run(make(level, H));
              worst          = std::max(worst, r.first);
              cells          = r.second;
            }
          e.push_back(worst);
          out << "  cells " << cells
              << ": largest relative L1 error of p_s over 4 bed heights "
              << std::setprecision(6) << worst << '\n';
        }
      double order = 1e300;
      for (unsigned int i = 1; i < e.size(); ++i)
        order = std::min(order, std::log2(e[i - 1] / e[i]));
      const bool pass = order >= 1.2 && e.back() < 0.02;
      ok              = ok && pass;
      out << "  smallest observed order " << std::setprecision(3) << order
          << ", at least 1.2 and finest error below 2%: "
          << (pass ? "yes" : "no") << '\n';
    }
  if (Utilities::MPI::this_mpi_process(MPI_COMM_WORLD) == 0)
    std::ofstream("output") << out.str();
  AssertThrow(ok,
              ExcMessage("The packed-bed error does not converge at "
                         "order 1.2:\n" +
                         out.str()));
}
