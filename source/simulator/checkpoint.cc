#include <deal.II/base/mpi.h>
#include <deal.II/distributed/cell_data_transfer.h>
#include <deal.II/numerics/adaptation_strategies.h>

#include <sable/simulator/checkpoint.h>
#include <sable/simulator/simulator.h>

#include <algorithm>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace Sable
{
  using namespace dealii;
  namespace fs = std::filesystem;

  void
  CheckpointParameters::declare_parameters(ParameterHandler &prm)
  {
    prm.enter_subsection("Checkpointing");
    {
      prm.declare_entry("Steps between checkpoints",
                        "0",
                        Patterns::Integer(0),
                        "Write a checkpoint every this many steps (0: not "
                        "by step count). A run with checkpoints also writes "
                        "one at its end. They go to <Output "
                        "directory>/checkpoints; the newest two are kept.");
      prm.declare_entry("Wall time between checkpoints",
                        "0",
                        Patterns::Double(0.),
                        "Write a checkpoint when this many seconds of wall "
                        "time have passed since the last one (0: not by "
                        "wall time).");
      prm.declare_entry("Resume computation",
                        "false",
                        Patterns::Selection("true|false|auto"),
                        "true: continue from the newest checkpoint in the "
                        "output directory (an error if there is none); "
                        "auto: continue if there is one, else start afresh; "
                        "false: start from the initial condition (removing "
                        "the checkpoints of an earlier run in the same "
                        "directory once this run writes its own). The End "
                        "time and the Maximum number of steps may change "
                        "between the runs.");
    }
    prm.leave_subsection();
  }

  void
  CheckpointParameters::parse_parameters(ParameterHandler &prm)
  {
    prm.enter_subsection("Checkpointing");
    steps                  = prm.get_integer("Steps between checkpoints");
    wall_seconds           = prm.get_double("Wall time between checkpoints");
    const std::string mode = prm.get("Resume computation");
    resume                 = mode == "true" ? ResumeMode::yes :
                             mode == "auto" ? ResumeMode::automatic :
                                              ResumeMode::no;
    prm.leave_subsection();
  }

  namespace
  {
    std::string
    step_name(const unsigned int step)
    {
      return "step-" + Utilities::int_to_string(step, 6);
    }

    /** The step of a complete checkpoint directory, or -1. */
    long
    step_of(const fs::path &p)
    {
      const std::string name = p.filename().string();
      if (name.size() != 11 || name.compare(0, 5, "step-") != 0 ||
          !fs::is_directory(p))
        return -1;
      for (unsigned int i = 5; i < name.size(); ++i)
        if (!std::isdigit(static_cast<unsigned char>(name[i])))
          return -1;
      return std::stol(name.substr(5));
    }

    /** Throw the first rank's filesystem error on every rank. */
    void
    agree(const std::string &error, const MPI_Comm comm)
    {
      const std::string first = Utilities::MPI::broadcast(comm, error, 0);
      AssertThrow(first.empty(), ExcMessage("Checkpoint: " + first));
    }
  } // namespace

  CheckpointDirectory::CheckpointDirectory(const std::string &output_directory,
                                           const MPI_Comm     comm)
    : folder(output_directory + "/checkpoints")
    , comm(comm)
    , root(Utilities::MPI::this_mpi_process(comm) == 0)
  {}

  std::string
  CheckpointDirectory::begin(const unsigned int step) const
  {
    const std::string tmp = folder + "/" + step_name(step) + ".tmp";
    std::string       error;
    if (root)
      try
        {
          fs::remove_all(tmp);
          fs::create_directories(tmp);
        }
      catch (const std::exception &e)
        {
          error = e.what();
        }
    agree(error, comm);
    return tmp;
  }

  std::string
  CheckpointDirectory::commit(const unsigned int step) const
  {
    const std::string final_name = folder + "/" + step_name(step);
    std::string       error;
    MPI_Barrier(comm);
    if (root)
      try
        {
          // A checkpoint of the same step from an earlier try is replaced:
          // move it aside first, since a directory is not renamed over a
          // non-empty one.
          const std::string old = final_name + ".old";
          if (fs::exists(final_name))
            fs::rename(final_name, old);
          fs::rename(final_name + ".tmp", final_name);
          fs::remove_all(old);
          std::vector<long> steps;
          for (const auto &e : fs::directory_iterator(folder))
            if (step_of(e.path()) >= 0)
              steps.push_back(step_of(e.path()));
          std::sort(steps.begin(), steps.end());
          for (std::size_t i = 0; i + 2 < steps.size(); ++i)
            fs::remove_all(folder + "/" + step_name(steps[i]));
        }
      catch (const std::exception &e)
        {
          error = e.what();
        }
    agree(error, comm);
    return final_name;
  }

  std::string
  CheckpointDirectory::latest() const
  {
    std::string newest;
    if (root && fs::is_directory(folder))
      {
        long best = -1;
        for (const auto &e : fs::directory_iterator(folder))
          if (step_of(e.path()) > best)
            {
              best   = step_of(e.path());
              newest = e.path().string();
            }
      }
    return Utilities::MPI::broadcast(comm, newest, 0);
  }

  unsigned int
  CheckpointDirectory::clean(const bool all) const
  {
    unsigned int removed = 0;
    std::string  error;
    if (root && fs::is_directory(folder))
      try
        {
          std::vector<fs::path> doomed;
          for (const auto &e : fs::directory_iterator(folder))
            {
              const bool complete = step_of(e.path()) >= 0;
              if (!complete || all)
                doomed.push_back(e.path());
              removed += complete && all;
            }
          for (const auto &p : doomed)
            fs::remove_all(p);
        }
      catch (const std::exception &e)
        {
          error = e.what();
        }
    agree(error, comm);
    return Utilities::MPI::broadcast(comm, removed, 0);
  }

  namespace
  {
    /**
     * The cell data of pack_fields() per active cell, serialised or moved by
     * a repartition (the mesh itself does not change, so the default
     * refinement and coarsening strategies never act).
     */
    template <int dim>
    using FieldTransfer =
      parallel::distributed::CellDataTransfer<dim, dim, Vector<double>>;

    /** The state's fields and friction's warm start as cell fields. */
    template <int dim>
    constexpr unsigned int n_fields =
      State<dim>::n_cell_fields + FrictionSolver<dim>::n_rate_fields;

    /**
     * The fields of the owned cells, by active cell index: the state's,
     * then @p rates (FrictionSolver::store_rates(), by local cell index).
     */
    template <int dim>
    std::vector<Vector<double>>
    pack_fields(const FiniteVolumeGeometry<dim>        &fv,
                const State<dim>                       &state,
                const std::vector<std::vector<double>> &rates,
                const unsigned int                      n_active_cells)
    {
      std::vector<Vector<double>> fields(n_fields<dim>,
                                         Vector<double>(n_active_cells));
      for (unsigned int i = 0; i < fv.cells.size(); ++i)
        if (fv.cells[i].owned)
          {
            const unsigned int a = fv.cells[i].iterator->active_cell_index();
            state.write_cell_fields(i, fields, a, false);
            for (unsigned int r = 0; r < rates.size(); ++r)
              fields[State<dim>::n_cell_fields + r][a] = rates[r][i];
          }
      return fields;
    }

    /** The inverse of pack_fields (owned cells; ghosts need an exchange). */
    template <int dim>
    void
    unpack_fields(const std::vector<Vector<double>> &fields,
                  const FiniteVolumeGeometry<dim>   &fv,
                  State<dim>                        &state,
                  std::vector<std::vector<double>>  &rates)
    {
      rates.assign(FrictionSolver<dim>::n_rate_fields,
                   std::vector<double>(fv.cells.size(), 0.));
      for (unsigned int i = 0; i < fv.cells.size(); ++i)
        if (fv.cells[i].owned)
          {
            const unsigned int a = fv.cells[i].iterator->active_cell_index();
            state.read_cell_fields(i, fields, a, false);
            for (unsigned int r = 0; r < rates.size(); ++r)
              rates[r][i] = fields[State<dim>::n_cell_fields + r][a];
          }
    }

    template <typename V>
    std::vector<const V *>
    const_pointers(const std::vector<V> &v)
    {
      std::vector<const V *> p;
      for (const auto &x : v)
        p.push_back(&x);
      return p;
    }

    template <typename V>
    std::vector<V *>
    pointers(std::vector<V> &v)
    {
      std::vector<V *> p;
      for (auto &x : v)
        p.push_back(&x);
      return p;
    }

    std::string
    join(const std::vector<std::string> &v)
    {
      std::string s;
      for (const auto &x : v)
        s += (s.empty() ? "" : ", ") + x;
      return s;
    }

    /** Format tag of the files: bump it when their layout changes (4: the
     * friction warm start holds the cells of the strain-rate form; 5: the
     * friction acceleration per cell, the region average's centroid; 6:
     * friction's warm start also as cell fields). */
    constexpr unsigned int format_version = 6;
  } // namespace

  template <int dim>
  void
  Simulator<dim>::serialize_run(Archive &archive)
  {
    unsigned int version = format_version, dimension = dim,
                 ranks = Utilities::MPI::n_mpi_processes(comm);
    archive &version &dimension &ranks;
    AssertThrow(version == format_version && dimension == dim,
                ExcMessage("Checkpoint: written by another version of Sable "
                           "or for dimension " +
                           std::to_string(dimension) + ", not " +
                           std::to_string(dim) + "."));
    saved_ranks = ranks;
    // (The partition of the friction files depends on the grain weight.)
    unsigned int weight = refinement.grain_cell_weight;
    archive     &weight;
    saved_grain_weight  = weight;
    bool     with_fluid = fluid.enabled();
    archive &with_fluid;
    AssertThrow(with_fluid == fluid.enabled(),
                ExcMessage(std::string("Checkpoint: written ") +
                           (with_fluid ? "with" : "without") +
                           " the fluid phase, but Fluid/Enabled = " +
                           (fluid.enabled() ? "true" : "false") +
                           "; a resumed run must keep it."));
    archive &state.time &state.dt                &state
      .step &next_output_time &qp_iterations_max &dt_factor;
    stats.serialize(archive);
    output.serialize(archive);
    std::vector<std::string> names = postprocessor_names;
    archive                 &names;
    AssertThrow(names == postprocessor_names,
                ExcMessage("Checkpoint: it was written with the "
                           "postprocessors <" +
                           join(names) +
                           ">, but Postprocess/List of postprocessors is <" +
                           join(postprocessor_names) +
                           ">; a resumed run must keep the list."));
    for (auto &p : postprocessors)
      p->serialize(archive);
  }

  template <int dim>
  void
  Simulator<dim>::write_checkpoint()
  {
    TimerOutput::Scope t(timer, "checkpoint");
    // A load puts the cells back on a partition balanced by cell count; the
    // reader repartitions by grains, and so does the writer here, so that
    // both continue on the same partition (friction's warm start goes
    // along as cell means, on both sides alike).
    repartition_by_grains();
    const std::string tmp = checkpoints->begin(state.step);

    std::vector<std::vector<double>> rates;
    friction.store_rates(fv, rates);
    const auto fields =
      pack_fields(fv, state, rates, triangulation.n_active_cells());
    FieldTransfer<dim> transfer(triangulation);
    transfer.prepare_for_serialization(const_pointers(fields));
    if (fluid.enabled())
      fluid.prepare_for_serialization();
    triangulation.save(tmp + "/mesh");
    fluid.end_serialization();

    // A test of the atomic write: die (as kill -9 would) with the mesh on
    // disk but the rest missing, at the N-th checkpoint of this process.
    ++checkpoints_written;
    if (const char *kill = std::getenv("SABLE_TEST_KILL_IN_CHECKPOINT"))
      if (std::atoi(kill) == static_cast<int>(checkpoints_written))
        std::raise(SIGKILL);

    const unsigned int rank = Utilities::MPI::this_mpi_process(comm);
    std::string        error;
    {
      std::ofstream file(tmp + "/rank-" + std::to_string(rank) + ".bin",
                         std::ios::binary);
      Archive       archive(file);
      friction.serialize(archive);
      if (!file)
        error =
          "cannot write " + tmp + "/rank-" + std::to_string(rank) + ".bin";
    }
    if (rank == 0)
      {
        std::ofstream file(tmp + "/run.bin", std::ios::binary);
        Archive       archive(file);
        serialize_run(archive);
        if (!file)
          error = "cannot write " + tmp + "/run.bin";
      }
    const bool ok = !Utilities::MPI::logical_or(!error.empty(), comm);
    AssertThrow(ok,
                ExcMessage(
                  "Checkpoint: " +
                  (error.empty() ? std::string("a rank failed") : error) +
                  " (the previous checkpoints are intact)."));
    const std::string where = checkpoints->commit(state.step);
    // The cached AMG hierarchies of the QP and of friction are not in the
    // checkpoint: drop them here too, so that this run and one resumed from
    // here continue from identical data.
    qp_solver->clear_cache();
    if (qp_fallback)
      qp_fallback->clear_cache();
    friction.clear_cache();
    last_checkpoint_wall = wall_clock.wall_time();
    last_checkpoint_step = state.step;
    pcout << "  checkpoint: " << where << std::endl;
  }

  template <int dim>
  void
  Simulator<dim>::resume_from_checkpoint(const std::string &directory)
  {
    const std::string mesh = directory + "/mesh";
    AssertThrow(fs::exists(mesh) && fs::exists(directory + "/run.bin"),
                ExcMessage("Checkpoint: <" + directory +
                           "> is incomplete (no mesh or run.bin)."));
    // Every rank reads the run data (rank 0 wrote it), first: it says what
    // the mesh carries.
    {
      std::ifstream file(directory + "/run.bin", std::ios::binary);
      Archive       archive(file);
      serialize_run(archive);
    }
    triangulation.load(mesh);
    rebuild();

    FieldTransfer<dim>          transfer(triangulation);
    std::vector<Vector<double>> fields(
      n_fields<dim>, Vector<double>(triangulation.n_active_cells()));
    auto out = pointers(fields);
    transfer.deserialize(out);
    std::vector<std::vector<double>> rates;
    unpack_fields(fields, fv, state, rates);
    if (fluid.enabled())
      fluid.deserialize();
    update_ghosts();
    refresh_forcing();
    restore_friction_rates(rates);

    // Friction's warm start exactly as the writer left it, on the same
    // number of ranks with the same grain weight, where the repartition by
    // grains gives the writer's partition again; otherwise from the cell
    // fields, its cell means.
    const unsigned int ranks = Utilities::MPI::n_mpi_processes(comm);
    repartition_by_grains();
    if (saved_ranks == ranks &&
        (ranks == 1 || saved_grain_weight == refinement.grain_cell_weight))
      {
        std::ifstream file(
          directory + "/rank-" +
            std::to_string(Utilities::MPI::this_mpi_process(comm)) + ".bin",
          std::ios::binary);
        AssertThrow(file,
                    ExcMessage("Checkpoint: <" + directory +
                               "> has no file for this rank."));
        Archive archive(file);
        friction.serialize(archive);
      }
    else
      pcout << "  checkpoint: written on " << saved_ranks
            << " rank(s) with grain cell weight " << saved_grain_weight
            << ", resumed on " << ranks << " with "
            << refinement.grain_cell_weight
            << ": the friction warm start is taken from its cell means"
            << std::endl;
    last_checkpoint_step = state.step;
  }

  template <int dim>
  void
  Simulator<dim>::repartition_by_grains()
  {
    if (Utilities::MPI::n_mpi_processes(comm) == 1 ||
        refinement.grain_cell_weight == 1)
      return;
    refinement.record_grains(fv, state);
    std::vector<std::vector<double>> rates;
    friction.store_rates(fv, rates);
    const auto fields =
      pack_fields(fv, state, rates, triangulation.n_active_cells());
    FieldTransfer<dim> transfer(triangulation);
    transfer.prepare_for_coarsening_and_refinement(const_pointers(fields));
    if (fluid.enabled())
      fluid.prepare_for_mesh_change();
    triangulation.repartition();
    rebuild();
    std::vector<Vector<double>> moved(
      n_fields<dim>, Vector<double>(triangulation.n_active_cells()));
    auto out = pointers(moved);
    transfer.unpack(out);
    unpack_fields(moved, fv, state, rates);
    update_ghosts();
    refresh_forcing();
    restore_friction_rates(rates);
  }

  template void
  Simulator<2>::repartition_by_grains();
  template void
  Simulator<3>::repartition_by_grains();
  template void
  Simulator<2>::write_checkpoint();
  template void
  Simulator<3>::write_checkpoint();
  template void
  Simulator<2>::resume_from_checkpoint(const std::string &);
  template void
  Simulator<3>::resume_from_checkpoint(const std::string &);
  template void
  Simulator<2>::serialize_run(Archive &);
  template void
  Simulator<3>::serialize_run(Archive &);
} // namespace Sable
