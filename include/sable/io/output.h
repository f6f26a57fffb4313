#ifndef sable_io_output_h
#define sable_io_output_h

#include <deal.II/base/data_out_base.h>
#include <deal.II/dofs/dof_handler.h>
#include <deal.II/numerics/data_out.h>

#include <sable/core/archive.h>
#include <sable/core/parameters.h>
#include <sable/core/state.h>
#include <sable/mesh/finite_volume_geometry.h>

#include <functional>
#include <string>
#include <utility>
#include <vector>

namespace Sable
{
  /**
   * Field output: pvtu per output time with a .pvd index, or HDF5 with an
   * XDMF index, in the output directory. Fields: phi_s, v_s, p_s, the
   * refinement level and the MPI subdomain, cell-wise.
   */
  template <int dim>
  class FieldOutput
  {
  public:
    /** Set the folder and format. */
    void
    initialize(const RunParameters &run);

    /**
     * Write the fields of @p state at its time; @p extra may add fields of
     * other DoFHandlers on the same mesh (the fluid's).
     */
    void
    write(const dealii::DoFHandler<dim>                     &dof_handler,
          const FiniteVolumeGeometry<dim>                   &geometry,
          const State<dim>                                  &state,
          const std::function<void(dealii::DataOut<dim> &)> &extra = {});

    /** Time of the last output (-1 before the first). */
    double
    last_time() const
    {
      return last_written;
    }

    /** Number of outputs written so far. */
    unsigned int
    n_outputs() const
    {
      return counter;
    }

    /**
     * Save or load the output counter and the index records, so that a
     * restarted run numbers its files on and keeps the earlier ones in its
     * .pvd or .xdmf index.
     */
    void
    serialize(Archive &archive);

  private:
    std::string                                 directory;
    OutputFormat                                format  = OutputFormat::vtu;
    unsigned int                                counter = 0;
    double                                      last_written = -1;
    std::vector<std::pair<double, std::string>> pvd_records;
    std::vector<dealii::XDMFEntry>              xdmf_entries;
  };
} // namespace Sable

#endif
