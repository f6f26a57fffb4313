#include <deal.II/base/mpi.h>
#include <deal.II/base/symmetric_tensor.h>
#include <deal.II/distributed/cell_data_transfer.h>

#include <sable/mesh/refinement.h>

namespace Sable
{
  using namespace dealii;

  /**
   * The granular free surface: the largest jump of phi_s / phi_max across the
   * faces of a cell.
   */
  template <int dim>
  class FreeSurfaceCriterion : public RefinementCriterion<dim>
  {
  public:
    /** No entries of its own. */
    static void
    declare_parameters(ParameterHandler &)
    {}

    void
    parse_parameters(ParameterHandler &) override
    {}

    std::vector<double>
    indicator(const FiniteVolumeGeometry<dim> &geometry,
              const State<dim>                &state,
              const RunParameters             &run,
              const double) const override
    {
      std::vector<double> e(geometry.cells.size(), 0.);
      for (const auto &f : geometry.interior_faces)
        {
          const double j =
            std::abs(state.phi[f.a] - state.phi[f.b]) / run.phi_max;
          e[f.a] = std::max(e[f.a], j);
          e[f.b] = std::max(e[f.b], j);
        }
      return e;
    }
  };

  /** A criterion with a "Scale" entry that multiplies its indicator. */
  template <int dim>
  class ScaledCriterion : public RefinementCriterion<dim>
  {
  public:
    /** Declare the entry "Scale" of the criterion's subsection. */
    static void
    declare_parameters(ParameterHandler &prm)
    {
      prm.declare_entry("Scale",
                        "1",
                        Patterns::Double(0.),
                        "Multiplies the indicator (dimensionless).");
    }

    void
    parse_parameters(ParameterHandler &prm) override
    {
      scale = prm.get_double("Scale");
    }

  protected:
    double scale = 1;
  };

  /**
   * The solid pressure: the largest jump of p_s across the faces of a cell,
   * relative to p_ref = phi_max rho_s |g| H (times a scale). A hydrostatic
   * bed gives about h / H, so the threshold picks a cell size.
   */
  template <int dim>
  class SolidPressureCriterion : public ScaledCriterion<dim>
  {
  public:
    using ScaledCriterion<dim>::scale;

    std::vector<double>
    indicator(const FiniteVolumeGeometry<dim> &geometry,
              const State<dim>                &state,
              const RunParameters &,
              const double p_ref) const override
    {
      std::vector<double> e(geometry.cells.size(), 0.);
      for (const auto &f : geometry.interior_faces)
        {
          const double j =
            scale * std::abs(state.pressure[f.a] - state.pressure[f.b]) / p_ref;
          e[f.a] = std::max(e[f.a], j);
          e[f.b] = std::max(e[f.b], j);
        }
      return e;
    }
  };

  namespace
  {
    /**
     * The velocity scale sqrt(|g| H) of the flow criteria, from p_ref =
     * phi_max (rho_s - rho_f) |g| H (which saves asking the geometry for H).
     */
    double
    velocity_scale(const RunParameters &run, const double p_ref)
    {
      double g = 0;
      for (const double x : run.gravity)
        g += x * x;
      g                = std::max(std::sqrt(g), 1e-3);
      const double rho = run.grain_density - run.fluid_density;
      const double H   = p_ref / (run.phi_max * rho * g);
      return std::sqrt(g * H);
    }
  } // namespace

  /**
   * The grain flow: the largest jump of v_s across the faces of a cell where
   * both sides hold grains, relative to sqrt(|g| H) and weighted by the
   * smaller phi_s / phi_max. It marks shear layers (a collapsing column's
   * flowing layer, a drum's cascade) that the free surface does not, and
   * lets packed regions at rest coarsen. A rigid rotation has jumps too
   * (Omega h): "strain rate" does not see it.
   */
  template <int dim>
  class ShearCriterion : public ScaledCriterion<dim>
  {
  public:
    using ScaledCriterion<dim>::scale;

    std::vector<double>
    indicator(const FiniteVolumeGeometry<dim> &geometry,
              const State<dim>                &state,
              const RunParameters             &run,
              const double                     p_ref) const override
    {
      const double        speed = velocity_scale(run, p_ref);
      std::vector<double> e(geometry.cells.size(), 0.);
      for (const auto &f : geometry.interior_faces)
        {
          const double w =
            std::min(state.phi[f.a], state.phi[f.b]) / run.phi_max;
          const double j = scale * w *
                           (state.velocity[f.a] - state.velocity[f.b]).norm() /
                           speed;
          e[f.a] = std::max(e[f.a], j);
          e[f.b] = std::max(e[f.b], j);
        }
      return e;
    }
  };

  /**
   * The grains' deviatoric strain rate: h sqrt(2 D':D') / sqrt(|g| H) in each
   * cell, weighted by its phi_s / phi_max, where D' is the deviatoric part of
   * the least-squares velocity gradient over the face neighbours (weights
   * min(phi_s) / phi_max / |dx|^2, so that empty neighbours do not count).
   * On a simple shear of rate gamma it is about "shear"'s gamma h /
   * sqrt(|g| H), but it vanishes on a rigid rotation and on a uniform
   * dilation: a drum's bed that turns with the wall stays coarse at any
   * rotation rate while its flowing layer refines.
   */
  template <int dim>
  class StrainRateCriterion : public ScaledCriterion<dim>
  {
  public:
    using ScaledCriterion<dim>::scale;

    std::vector<double>
    indicator(const FiniteVolumeGeometry<dim> &geometry,
              const State<dim>                &state,
              const RunParameters             &run,
              const double                     p_ref) const override
    {
      const double        speed = velocity_scale(run, p_ref);
      std::vector<double> e(geometry.cells.size(), 0.);
      for (unsigned int c = 0; c < geometry.cells.size(); ++c)
        {
          if (!geometry.cells[c].owned || state.phi[c] <= 0)
            continue;
          // G = B M^-1, B = sum w (v_n - v_c) dx^T, M = sum w dx dx^T.
          SymmetricTensor<2, dim> M;
          Tensor<2, dim>          B;
          for (const auto &[n, dx] : geometry.neighbours(c))
            {
              const double w = std::min(state.phi[c], state.phi[n]) /
                               run.phi_max / dx.norm_square();
              if (w <= 0)
                continue;
              M += w * symmetrize(outer_product(dx, dx));
              B += w * outer_product(state.velocity[n] - state.velocity[c], dx);
            }
          // (Neighbours that do not span the space give no gradient.)
          if (trace(M) <= 0)
            continue;
          const auto lambda = eigenvalues(M);
          if (lambda[dim - 1] < 1e-3 * lambda[0])
            continue;
          const Tensor<2, dim>          G = B * Tensor<2, dim>(invert(M));
          const SymmetricTensor<2, dim> D = deviator(symmetrize(G));
          e[c] = scale * state.phi[c] / run.phi_max * std::sqrt(2 * (D * D)) *
                 geometry.cells[c].h / speed;
        }
      return e;
    }
  };

  template <int dim>
  void
  AdaptiveRefinement<dim>::declare_parameters(ParameterHandler &prm)
  {
    using Registry = PluginRegistry<RefinementCriterion<2>>;
    prm.enter_subsection("Mesh refinement");
    prm.declare_entry("Initial global refinement",
                      "0",
                      Patterns::Integer(0),
                      "Uniform refinements of the coarse mesh.");
    prm.declare_entry("Initial adaptive refinement",
                      "0",
                      Patterns::Integer(0),
                      "Adaptive refinements of the initial state (the "
                      "initial condition is sampled anew on each mesh).");
    prm.declare_entry("Time steps between refinement",
                      "0",
                      Patterns::Integer(0),
                      "Adapt the mesh every this many steps (0: never).");
    prm.declare_entry("Minimum level",
                      "0",
                      Patterns::Integer(0),
                      "Coarsening stops at this level (levels count from "
                      "the coarse mesh).");
    prm.declare_entry("Maximum level",
                      "0",
                      Patterns::Integer(0),
                      "Refinement stops at this level.");
    prm.declare_entry("Refinement threshold",
                      "0.05",
                      Patterns::Double(0.),
                      "Cells whose indicator is above this are refined "
                      "(dimensionless).");
    prm.declare_entry("Coarsening threshold",
                      "0.01",
                      Patterns::Double(0.),
                      "Cells whose indicator is below this are coarsened.");
    prm.declare_entry("Grain cell weight",
                      "2",
                      Patterns::Integer(1, 1000),
                      "For the partition between MPI ranks: a cell that "
                      "holds grains counts as this many empty cells. The "
                      "solid-pressure and friction solves spread their own "
                      "rows evenly over the ranks, so this balances the "
                      "cell loops (transport, assembly), where a grain cell "
                      "costs more than an empty one; weights 2 to 6 measured "
                      "alike within this machine's noise on 2 ranks "
                      "(doc/performance.md). 1: balance the number of "
                      "cells.");
    prm.declare_entry("Criteria",
                      "free surface",
                      Patterns::MultipleSelection(Registry::names()),
                      "Refinement indicators:" + Registry::descriptions());
    Registry::declare_all(prm);
    prm.leave_subsection();
  }

  template <int dim>
  void
  AdaptiveRefinement<dim>::parse_parameters(ParameterHandler &prm)
  {
    using Registry = PluginRegistry<RefinementCriterion<dim>>;
    prm.enter_subsection("Mesh refinement");
    initial_global_refinement = prm.get_integer("Initial global refinement");
    initial_adaptive_refinement =
      prm.get_integer("Initial adaptive refinement");
    frequency         = prm.get_integer("Time steps between refinement");
    min_level         = prm.get_integer("Minimum level");
    max_level         = prm.get_integer("Maximum level");
    refine_threshold  = prm.get_double("Refinement threshold");
    coarsen_threshold = prm.get_double("Coarsening threshold");
    grain_cell_weight = prm.get_integer("Grain cell weight");
    AssertThrow(coarsen_threshold <= refine_threshold,
                ExcMessage("Mesh refinement: the coarsening threshold must "
                           "not exceed the refinement threshold."));
    if (frequency > 0 || initial_adaptive_refinement > 0)
      AssertThrow(min_level <= max_level &&
                    initial_global_refinement <= max_level,
                  ExcMessage("Mesh refinement: need Minimum level <= "
                             "Initial global refinement <= Maximum level."));
    criteria.clear();
    for (const auto &name : Utilities::split_string_list(prm.get("Criteria")))
      {
        criteria.push_back(Registry::create(name));
        prm.enter_subsection(Registry::subsection_name(name));
        criteria.back()->parse_parameters(prm);
        prm.leave_subsection();
      }
    prm.leave_subsection();
  }

  template <int dim>
  bool
  AdaptiveRefinement<dim>::mark(parallel::distributed::Triangulation<dim> &tria,
                                const FiniteVolumeGeometry<dim> &geometry,
                                const State<dim>                &state,
                                const RunParameters             &run,
                                const double                     p_ref) const
  {
    std::vector<double> e(geometry.cells.size(), 0.);
    for (const auto &c : criteria)
      {
        const auto ec = c->indicator(geometry, state, run, p_ref);
        for (unsigned int i = 0; i < e.size(); ++i)
          e[i] = std::max(e[i], ec[i]);
      }
    unsigned int flagged = 0;
    for (unsigned int i = 0; i < geometry.cells.size(); ++i)
      {
        const auto &cell = geometry.cells[i].iterator;
        if (!geometry.cells[i].owned)
          continue;
        const unsigned int level = cell->level();
        if (e[i] > refine_threshold && level < max_level)
          {
            cell->set_refine_flag();
            ++flagged;
          }
        else if (e[i] < coarsen_threshold && level > min_level)
          {
            cell->set_coarsen_flag();
            ++flagged;
          }
      }
    // Also bring cells outside [min, max] back into range.
    for (unsigned int i = 0; i < geometry.cells.size(); ++i)
      if (geometry.cells[i].owned)
        {
          const auto &cell = geometry.cells[i].iterator;
          if (static_cast<unsigned int>(cell->level()) < min_level)
            {
              cell->clear_coarsen_flag();
              cell->set_refine_flag();
              ++flagged;
            }
        }
    return Utilities::MPI::sum(flagged, tria.get_communicator()) > 0;
  }

  template <int dim>
  void
  AdaptiveRefinement<dim>::attach_partition_weights(
    parallel::distributed::Triangulation<dim> &tria)
  {
    using cell_iterator = typename Triangulation<dim>::cell_iterator;
    auto has            = [this](const cell_iterator &cell) {
      return cell->is_active() && cell->active_cell_index() < grains.size() &&
             grains[cell->active_cell_index()];
    };
    // On the 1000 scale deal.II's weights use; a coarsened parent holds
    // grains if a child does, refined children inherit the parent's.
    weight_connection = tria.signals.weight.connect(
      [this, has](const cell_iterator                          &cell,
                  const typename Triangulation<dim>::CellStatus status) {
        bool g = false;
        if (status == Triangulation<dim>::CELL_COARSEN)
          for (unsigned int c = 0; c < cell->n_children(); ++c)
            g = g || has(cell->child(c));
        else
          g = has(cell);
        return 1000u * (g ? grain_cell_weight : 1u);
      });
  }

  template <int dim>
  void
  AdaptiveRefinement<dim>::record_grains(
    const FiniteVolumeGeometry<dim> &geometry,
    const State<dim>                &state)
  {
    if (geometry.cells.empty())
      return;
    grains.assign(
      geometry.cells[0].iterator->get_triangulation().n_active_cells(), 0);
    for (unsigned int i = 0; i < geometry.cells.size(); ++i)
      if (geometry.cells[i].owned)
        grains[geometry.cells[i].iterator->active_cell_index()] =
          state.phi[i] > 0;
  }

  template <int dim>
  double
  AdaptiveRefinement<dim>::execute(
    parallel::distributed::Triangulation<dim> &tria,
    const FiniteVolumeGeometry<dim>           &geometry,
    State<dim>                                &state,
    const RunParameters                       &run,
    const std::function<void()>               &rebuild,
    const std::function<void(State<dim> &)>   &exchange,
    const std::function<void()>               &attach,
    const std::vector<std::vector<double> *>  &carried) const
  {
    const MPI_Comm comm = tria.get_communicator();
    // Fields per active cell: the state's, with v and the friction
    // acceleration mass-weighted (phi v is the momentum per volume; the
    // volume-weighted mean of d(phi)/dt keeps the rate of the solid volume,
    // as phi's keeps the volume; means of positive k and epsilon stay
    // positive), and the carried fields.
    const unsigned int          nstate  = State<dim>::n_cell_fields;
    const unsigned int          nfields = nstate + carried.size();
    std::vector<Vector<double>> in(nfields,
                                   Vector<double>(tria.n_active_cells()));
    double                      volume_before = 0;
    for (unsigned int i = 0; i < geometry.cells.size(); ++i)
      if (geometry.cells[i].owned)
        {
          const unsigned int a =
            geometry.cells[i].iterator->active_cell_index();
          state.write_cell_fields(i, in, a, true);
          for (unsigned int k = 0; k < carried.size(); ++k)
            in[nstate + k][a] = (*carried[k])[i];
          volume_before += state.phi[i] * geometry.cells[i].volume;
        }
    volume_before = Utilities::MPI::sum(volume_before, comm);

    tria.prepare_coarsening_and_refinement();
    parallel::distributed::CellDataTransfer<dim, dim, Vector<double>> transfer(
      tria,
      false,
      &AdaptationStrategies::Refinement::preserve<dim, dim, double>,
      [](const typename Triangulation<dim>::cell_iterator &parent,
         const std::vector<double>                        &children) {
        // Volume-weighted mean: conserves the solid volume exactly and can
        // never exceed the largest child.
        double sum = 0, volume = 0;
        for (unsigned int c = 0; c < children.size(); ++c)
          {
            const double v = parent->child(c)->measure();
            sum += v * children[c];
            volume += v;
          }
        return sum / volume;
      });
    std::vector<const Vector<double> *> in_ptr;
    for (const auto &v : in)
      in_ptr.push_back(&v);
    transfer.prepare_for_coarsening_and_refinement(in_ptr);
    if (attach)
      attach();
    tria.execute_coarsening_and_refinement();
    rebuild();

    std::vector<Vector<double>>   out(nfields,
                                    Vector<double>(tria.n_active_cells()));
    std::vector<Vector<double> *> out_ptr;
    for (auto &v : out)
      out_ptr.push_back(&v);
    transfer.unpack(out_ptr);

    state.resize(geometry.cells.size());
    for (auto *field : carried)
      field->resize(geometry.cells.size());
    double volume_after = 0, room = 0;
    for (unsigned int i = 0; i < geometry.cells.size(); ++i)
      if (geometry.cells[i].owned)
        {
          const unsigned int a =
            geometry.cells[i].iterator->active_cell_index();
          state.read_cell_fields(i, out, a, true);
          for (unsigned int k = 0; k < carried.size(); ++k)
            (*carried[k])[i] = out[nstate + k][a];
          volume_after += state.phi[i] * geometry.cells[i].volume;
        }
    volume_after         = Utilities::MPI::sum(volume_after, comm);
    const double deficit = volume_before - volume_after;

    // Put a drift (curved boundaries only) back where the grains are: a
    // deficit in proportion to phi (phi_max - phi), a surplus in proportion
    // to phi^2, so that traces get (almost) nothing, phi stays within
    // [0, phi_max] and the solid volume is restored exactly.
    auto share = [&](const double phi) {
      return deficit > 0 ? phi * (run.phi_max - phi) / run.phi_max :
                           phi * phi / run.phi_max;
    };
    if (deficit != 0)
      {
        for (unsigned int i = 0; i < geometry.cells.size(); ++i)
          if (geometry.cells[i].owned)
            room += geometry.cells[i].volume * share(state.phi[i]);
        room = Utilities::MPI::sum(room, comm);
        // alpha share(phi) <= phi_max - phi (deficit) or <= phi (surplus)
        // needs |alpha| <= phi_max / phi_max = 1.
        const double alpha = room > 0 ? deficit / room : 0.;
        if (std::abs(alpha) <= 1)
          for (unsigned int i = 0; i < geometry.cells.size(); ++i)
            if (geometry.cells[i].owned)
              state.phi[i] += alpha * share(state.phi[i]);
      }
    exchange(state);
    return volume_before > 0 ? deficit / volume_before : 0.;
  }

  template class AdaptiveRefinement<2>;
  template class AdaptiveRefinement<3>;
} // namespace Sable

SABLE_REGISTER_PLUGIN(Sable::RefinementCriterion,
                      Sable::FreeSurfaceCriterion,
                      "free surface",
                      "largest jump of phi_s/phi_max across the faces")
SABLE_REGISTER_PLUGIN(Sable::RefinementCriterion,
                      Sable::SolidPressureCriterion,
                      "solid pressure",
                      "largest jump of p_s/p_ref across the faces")
SABLE_REGISTER_PLUGIN(Sable::RefinementCriterion,
                      Sable::ShearCriterion,
                      "shear",
                      "largest jump of v_s/sqrt(|g| H) across the faces "
                      "between cells with grains, weighted by phi_s/phi_max")
SABLE_REGISTER_PLUGIN(Sable::RefinementCriterion,
                      Sable::StrainRateCriterion,
                      "strain rate",
                      "h sqrt(2 D':D')/sqrt(|g| H) of the grains' "
                      "least-squares velocity gradient, weighted by "
                      "phi_s/phi_max: like shear, but zero on a rigid "
                      "rotation")
