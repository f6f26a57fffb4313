#include <deal.II/base/mpi.h>
#include <deal.II/numerics/data_out.h>

#include <sable/io/output.h>

#include <boost/archive/binary_iarchive.hpp>
#include <boost/archive/binary_oarchive.hpp>
#include <boost/serialization/vector.hpp>
#include <fstream>
#include <sstream>

namespace Sable
{
  using namespace dealii;

  template <int dim>
  void
  FieldOutput<dim>::initialize(const RunParameters &run)
  {
    directory = run.output_directory;
    format    = run.output_format;
  }

  template <int dim>
  void
  FieldOutput<dim>::write(const DoFHandler<dim>           &dof_handler,
                          const FiniteVolumeGeometry<dim> &geometry,
                          const State<dim>                &state,
                          const std::function<void(DataOut<dim> &)> &extra)
  {
    if (format == OutputFormat::none)
      {
        last_written = state.time;
        return;
      }
    const auto                 &tria = dof_handler.get_triangulation();
    const MPI_Comm              comm = dof_handler.get_communicator();
    const unsigned int          n    = tria.n_active_cells();
    Vector<double>              phi(n), p(n), level(n), subdomain(n);
    std::vector<Vector<double>> v(dim, Vector<double>(n));
    for (unsigned int i = 0; i < geometry.cells.size(); ++i)
      if (geometry.cells[i].owned)
        {
          const auto &cell = geometry.cells[i].iterator;
          const auto  a    = cell->active_cell_index();
          phi[a]           = state.phi[i];
          p[a]             = state.pressure[i];
          level[a]         = cell->level();
          subdomain[a]     = cell->subdomain_id();
          for (unsigned int d = 0; d < dim; ++d)
            v[d][a] = state.velocity[i][d];
        }
    DataOut<dim> data_out;
    data_out.attach_triangulation(tria);
    data_out.add_data_vector(phi, "phi_s", DataOut<dim>::type_cell_data);
    const char *axes[] = {"x", "y", "z"};
    for (unsigned int d = 0; d < dim; ++d)
      data_out.add_data_vector(v[d],
                               std::string("v_s_") + axes[d],
                               DataOut<dim>::type_cell_data);
    data_out.add_data_vector(p, "p_s", DataOut<dim>::type_cell_data);
    data_out.add_data_vector(level, "level", DataOut<dim>::type_cell_data);
    data_out.add_data_vector(subdomain,
                             "subdomain",
                             DataOut<dim>::type_cell_data);
    if (extra)
      extra(data_out);
    data_out.build_patches();

    if (format == OutputFormat::vtu)
      {
        const std::string pvtu = data_out.write_vtu_with_pvtu_record(
          directory + "/", "solution", counter, comm, 5, 0);
        pvd_records.emplace_back(state.time, pvtu);
        if (Utilities::MPI::this_mpi_process(comm) == 0)
          {
            std::ofstream pvd(directory + "/solution.pvd");
            DataOutBase::write_pvd_record(pvd, pvd_records);
          }
      }
    else
      {
        // Keep duplicate vertices: the fields are cell-wise, and merging
        // vertices would average neighbouring cells.
        DataOutBase::DataOutFilter filter(
          DataOutBase::DataOutFilterFlags(false, true));
        data_out.write_filtered_data(filter);
        const std::string h5 =
          "solution-" + Utilities::int_to_string(counter, 5) + ".h5";
        data_out.write_hdf5_parallel(filter, directory + "/" + h5, comm);
        xdmf_entries.push_back(
          data_out.create_xdmf_entry(filter, h5, state.time, comm));
        data_out.write_xdmf_file(xdmf_entries,
                                 directory + "/solution.xdmf",
                                 comm);
      }
    ++counter;
    last_written = state.time;
  }

  template <int dim>
  void
  FieldOutput<dim>::serialize(Archive &archive)
  {
    archive &counter &last_written &pvd_records;
    // XDMFEntry serialises itself through boost only.
    std::string xdmf;
    if (!archive.loading())
      {
        std::ostringstream              s;
        boost::archive::binary_oarchive oa(s);
        oa << xdmf_entries;
        xdmf = s.str();
      }
    archive &xdmf;
    if (archive.loading())
      {
        std::istringstream              s(xdmf);
        boost::archive::binary_iarchive ia(s);
        ia >> xdmf_entries;
      }
  }

  template class FieldOutput<2>;
  template class FieldOutput<3>;
} // namespace Sable
