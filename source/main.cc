#include <deal.II/base/mpi.h>

#include <sable/simulator/simulator.h>

#include <boost/property_tree/ptree.hpp>
#include <boost/property_tree/xml_parser.hpp>
#include <chrono>
#include <iostream>
#include <sstream>
#include <thread>

namespace
{
  /**
   * The end of a failed run: rank 0 prints @p message and the exit is
   * non-zero. An error that only some ranks see (a solve that fails on one
   * rank's cells) would leave the others waiting in a collective, so with
   * more than one rank the run is aborted. A rank other than 0 prints its
   * message after a pause in which rank 0's abort ends it when rank 0 saw
   * the error too (so an error of all ranks is printed once).
   */
  int
  fail(const std::string &message)
  {
    const unsigned int rank =
      dealii::Utilities::MPI::this_mpi_process(MPI_COMM_WORLD);
    if (rank > 0)
      std::this_thread::sleep_for(std::chrono::seconds(2));
    std::cerr << "\nSable: error" << (rank > 0 ? " on rank " : "")
              << (rank > 0 ? std::to_string(rank) : std::string()) << ": "
              << message << std::endl;
    if (dealii::Utilities::MPI::n_mpi_processes(MPI_COMM_WORLD) > 1)
      {
        // What the run printed so far is not lost with the abort.
        std::cout.flush();
        MPI_Abort(MPI_COMM_WORLD, 1);
      }
    return 1;
  }

  /** ParameterHandler's XML names encode every other character as _XX. */
  std::string
  demangle(const std::string &s)
  {
    std::string out;
    for (unsigned int i = 0; i < s.size(); ++i)
      if (s[i] == '_' && i + 2 < s.size())
        {
          out += static_cast<char>(std::stoi(s.substr(i + 1, 2), nullptr, 16));
          i += 2;
        }
      else
        out += s[i];
    return out;
  }

  /** One markdown section per subsection: entry, default, pattern, help. */
  void
  print_markdown(const boost::property_tree::ptree &tree,
                 const std::string                 &path,
                 std::ostream                      &out)
  {
    bool header = false;
    for (const auto &child : tree)
      if (child.second.get_optional<std::string>("value"))
        {
          if (!header)
            {
              out
                << "\n## " << (path.empty() ? "(top level)" : path)
                << "\n\n| Entry | Default | Pattern | Help |\n|---|---|---|---|\n";
              header = true;
            }
          auto cell = [](std::string t) {
            std::string r;
            for (const char c : t)
              r += (c == '|'  ? std::string("\\|") :
                    c == '\n' ? std::string(" ") :
                                std::string(1, c));
            return r;
          };
          out << "| " << demangle(child.first) << " | `"
              << cell(child.second.get<std::string>("default_value")) << "` | "
              << cell(child.second.get<std::string>("pattern_description"))
              << " | " << cell(child.second.get<std::string>("documentation"))
              << " |\n";
        }
    for (const auto &child : tree)
      if (!child.second.get_optional<std::string>("value"))
        print_markdown(child.second,
                       (path.empty() ? "" : path + " / ") +
                         demangle(child.first),
                       out);
  }

  void
  print_usage()
  {
    std::cout
      << "Usage: sable [options] case.prm [--set \"Section/Entry=value\"]...\n"
         "  --help                 this text\n"
         "  --print-parameters     every entry with its default, pattern and "
         "help\n"
         "                         (the text of doc/parameters.md)\n"
         "  --print-parameters prm every entry with its default and help, as a "
         "prm file\n"
         "  --set \"A/B/Entry=v\"    override one entry of the file (may be "
         "repeated)\n"
         "Run with mpirun -np N sable case.prm for N ranks.\n";
  }
} // namespace

/**
 * Reads the command line, runs the case in its dimension and turns every
 * error into a message on stderr and a non-zero exit.
 */
int
main(int argc, char *argv[])
{
  dealii::Utilities::MPI::MPI_InitFinalize mpi(argc, argv, 1);
  const bool                               root =
    dealii::Utilities::MPI::this_mpi_process(MPI_COMM_WORLD) == 0;
  try
    {
      std::string              file;
      std::vector<std::string> overrides;
      for (int i = 1; i < argc; ++i)
        {
          const std::string a = argv[i];
          if (a == "--help" || a == "-h")
            {
              if (root)
                print_usage();
              return 0;
            }
          else if (a == "--print-parameters")
            {
              dealii::ParameterHandler prm;
              Sable::Simulator<2>::declare_parameters(prm);
              const bool prm_style =
                i + 1 < argc && std::string(argv[i + 1]) == "prm";
              if (root && prm_style)
                prm.print_parameters(std::cout, dealii::ParameterHandler::PRM);
              else if (root)
                {
                  std::stringstream xml;
                  prm.print_parameters(xml, dealii::ParameterHandler::XML);
                  boost::property_tree::ptree tree;
                  boost::property_tree::read_xml(xml, tree);
                  print_markdown(tree.get_child("ParameterHandler"),
                                 "",
                                 std::cout);
                }
              return 0;
            }
          else if (a == "--set")
            {
              AssertThrow(i + 1 < argc,
                          dealii::ExcMessage("--set needs an argument "
                                             "\"Section/Entry=value\"."));
              overrides.emplace_back(argv[++i]);
            }
          else if (a.rfind("--", 0) == 0)
            {
              AssertThrow(false,
                          dealii::ExcMessage("Unknown option <" + a +
                                             ">; see sable --help."));
            }
          else
            {
              AssertThrow(file.empty(),
                          dealii::ExcMessage("Give one parameter file, not "
                                             "<" +
                                             file + "> and <" + a + ">."));
              file = a;
            }
        }
      if (file.empty())
        {
          if (root)
            print_usage();
          return 1;
        }
      Sable::run_case(file, overrides, MPI_COMM_WORLD);
    }
  catch (const dealii::ExceptionBase &e)
    {
      // The message alone: the file, line and stack trace of the check are
      // for developers and follow it.
      std::ostringstream message;
      e.print_info(message);
      // Where the check sits, for a bug report.
      const std::string full = e.what();
      const auto        at   = full.find("An error occurred in line");
      if (at != std::string::npos)
        message << "\n(" << full.substr(at, full.find('\n', at) - at) << ")";
      return fail(message.str());
    }
  catch (const std::exception &e)
    {
      return fail(e.what());
    }
  catch (...)
    {
      return fail("unknown error");
    }
  return 0;
}
