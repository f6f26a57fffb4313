#ifndef sable_simulator_checkpoint_h
#define sable_simulator_checkpoint_h

#include <deal.II/base/parameter_handler.h>

#include <mpi.h>
#include <string>

namespace Sable
{
  /** When to resume from a checkpoint. */
  enum class ResumeMode
  {
    /** Start from the initial condition. */
    no,
    /** Resume from the newest checkpoint; it is an error if there is none. */
    yes,
    /** Resume if there is a checkpoint, else start afresh. */
    automatic
  };

  /** The entries of subsection "Checkpointing". */
  struct CheckpointParameters
  {
    /** Declare subsection "Checkpointing". */
    static void
    declare_parameters(dealii::ParameterHandler &prm);

    /** Read subsection "Checkpointing". */
    void
    parse_parameters(dealii::ParameterHandler &prm);

    /** Steps between checkpoints (0: none by step count). */
    unsigned int steps = 0;
    /** Wall-clock seconds between checkpoints (0: none by wall time). */
    double wall_seconds = 0;
    /** Whether to continue from a checkpoint. */
    ResumeMode resume = ResumeMode::no;

    /** True when periodic checkpoints are written. */
    bool
    periodic() const
    {
      return steps > 0 || wall_seconds > 0;
    }
  };

  /**
   * The checkpoints of a run, in <output directory>/checkpoints/: one
   * directory per checkpoint, step-NNNNNN. A checkpoint is written into
   * step-NNNNNN.tmp and renamed when complete (an atomic operation), so a
   * run killed while writing leaves the previous checkpoints intact; the
   * newest two are kept.
   */
  class CheckpointDirectory
  {
  public:
    /** Checkpoints of the run whose output goes to @p output_directory. */
    CheckpointDirectory(const std::string &output_directory,
                        const MPI_Comm     comm);

    /**
     * Make the (empty) temporary directory for the checkpoint of @p step
     * and return its path. Collective.
     */
    std::string
    begin(const unsigned int step) const;

    /**
     * Rename the temporary directory of @p step to its final name and
     * remove all but the newest two checkpoints. Collective; call when
     * every rank has written its part.
     */
    std::string
    commit(const unsigned int step) const;

    /** The newest complete checkpoint, or "" when there is none. */
    std::string
    latest() const;

    /**
     * Remove what an earlier run left: incomplete (.tmp) checkpoints, and
     * with @p all also the complete ones (a fresh run in the same output
     * directory). Returns how many complete ones were removed. Collective.
     */
    unsigned int
    clean(const bool all) const;

    /** The folder that holds the checkpoints. */
    const std::string &
    path() const
    {
      return folder;
    }

  private:
    std::string folder;
    MPI_Comm    comm;
    bool        root;
  };
} // namespace Sable

#endif
