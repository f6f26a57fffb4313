#ifndef sable_granular_friction_solver_h
#define sable_granular_friction_solver_h

#include <deal.II/base/parameter_handler.h>
#include <deal.II/base/tensor.h>
#include <deal.II/lac/trilinos_precondition.h>
#include <deal.II/lac/trilinos_sparse_matrix.h>
#include <deal.II/lac/trilinos_sparsity_pattern.h>
#include <deal.II/lac/trilinos_vector.h>

#include <sable/core/archive.h>
#include <sable/core/linear_algebra.h>
#include <sable/core/parameters.h>
#include <sable/granular/strain_rate_operator.h>
#include <sable/mesh/finite_volume_geometry.h>
#include <sable/mesh/geometry.h>
#include <sable/mesh/ghost_exchange.h>
#include <sable/rheology/friction_model.h>

#include <memory>
#include <string>
#include <vector>

namespace Sable
{
  /** What one friction step did, for the statistics. */
  struct FrictionResult
  {
    /** Stick-slip passes (dim CG solves each, one in the strain-rate form). */
    unsigned int passes = 0;
    /** CG iterations summed over the components and the passes. */
    unsigned int linear_iterations = 0;
    /**
     * The largest ratio of the traction of a sticking face to its bound
     * mu p_s |f| after the last pass (at most 1 when the passes converged).
     */
    double stress_ratio = 0;
    /** Wall time of the friction step, in s (max over the ranks). */
    double wall_time = 0;

    /**
     * Add the passes, CG iterations and time of an @p earlier friction step
     * of the same time step (an earlier coupling pass) to this result; the
     * stress ratio stays this one's.
     */
    void
    add_work_of(const FrictionResult &earlier)
    {
      passes += earlier.passes;
      linear_iterations += earlier.linear_iterations;
      wall_time += earlier.wall_time;
    }
  };

  /**
   * The frictional stress of the granular phase and the wall friction, as an
   * implicit step on the cell velocities after the pressure correction:
   *
   *   rho phi_s V (v - v*) / dt = sum over faces of t_f + wall shear,
   *
   * with a Coulomb bound on every face, |t_f| <= mu p_f |f| (p_f the solid
   * pressure on the face, mu from the friction model at the face's shear
   * rate |v_b - v_a| / d). A face either sticks, and then carries the
   * traction of a very viscous material, t_f = mu p_f |f| (v_b - v_a) /
   * (2 delta d), implicit (one SPD matrix for all components, AMG-CG); or
   * it slips, and then carries exactly the bound along its slip. The set of
   * slipping faces is found by an active-set iteration, warm-started from the
   * last step (a semismooth Newton method for the friction, as step-41 is for
   * contact). The friction is therefore a bounded multiplier: a pile at rest
   * holds, at the rate delta of regularisation, and a yielding face never
   * carries more than mu p. Walls: Coulomb friction mu_w p_s against the
   * wall velocity, or at a rough (no-slip) wall the bulk friction; both on
   * the tangential slip only.
   *
   * "Stress form = strain rate" replaces the face law by the stress of a
   * granular material, tau = mu p_s D'/|D'| per cell (StrainRateOperator),
   * by Kacanov's method: each pass solves one coupled SPD system (all
   * components, AMG-CG with the rigid motions as near null space) with the
   * viscosity mu p_s / max(rate, 2 delta) of the last pass's rate, which
   * also weighs the fit's residual. (Without that term, alpha = 0, the
   * passes are a majorisation of the convex Huber energy and cannot
   * diverge; with it they are a fixed-point iteration.) What a step leaves
   * unsettled carries over as a lagged rate. See doc/theory.md.
   */
  template <int dim>
  class FrictionSolver
  {
  public:
    /** Declare subsection "Friction" and the entries of every model. */
    static void
    declare_parameters(dealii::ParameterHandler &prm);

    /** Read "Friction" and the chosen model. */
    void
    parse_parameters(dealii::ParameterHandler      &prm,
                     const RunParameters           &run,
                     const BoundaryConditions<dim> &bc);

    /** Whether there is any friction (bulk or wall) to apply. */
    bool
    active() const
    {
      return bulk || wall;
    }

    /**
     * Whether no-slip walls are part of the implicit step (with bulk
     * friction the material next to a rough wall shears internally instead
     * of being set to the wall velocity).
     */
    bool
    handles_no_slip() const
    {
      return bulk;
    }

    /** One line for the banner. */
    std::string
    describe() const;

    /** The sparsity of the current mesh. */
    void
    reinit(const FiniteVolumeGeometry<dim> &geometry);

    /**
     * Drop the AMG hierarchy kept between steps, its rows and what decides
     * its rebuild (none is in a checkpoint: a run and one resumed from its
     * checkpoint then continue from identical data); the stick-slip warm
     * start stays.
     */
    void
    clear_cache()
    {
      amg.reset();
      amg_stale       = false;
      capped          = false;
      step_iterations = step_solves = 0;
      rows                          = dealii::TrilinosWrappers::MPI::Vector();
    }

    /**
     * Apply friction to @p velocity (owned entries valid on entry, ghosts
     * updated on exit), for the mass rho phi of @p phi and the solid
     * pressure @p pressure (ghosts valid), over time step @p dt.
     * @p distance is the pressure distance of every interior face (the
     * centroid distance, or the distance to a free surface inside a cell).
     */
    FrictionResult
    apply(const FiniteVolumeGeometry<dim>     &geometry,
          GhostExchange<dim>                  &exchange,
          const std::vector<double>           &phi,
          const std::vector<double>           &pressure,
          const std::vector<double>           &distance,
          const double                         dt,
          std::vector<dealii::Tensor<1, dim>> &velocity);

    /**
     * Save or load the warm start: the stick/slip sets and slip rates of the
     * last step. They are meaningful on the same mesh and partition only
     * (apply() starts afresh when the face counts differ).
     */
    void
    serialize(Archive &archive)
    {
      archive &face_slip &wall_slip &face_rate &wall_rate &cell_slip &cell_rate;
    }

    /** The number of cell fields of store_rates(). */
    static constexpr unsigned int n_rate_fields = 3 * dim;

    /**
     * The warm start as n_rate_fields cell fields, in 1/s, for a mesh
     * change or a new partition to carry (refinement's CellDataTransfer: a
     * child takes its parent's value, a coarsened cell the volume mean of
     * its children's). Sized to the geometry's cells:
     * - fields[d], d < dim: the lagged shear rate on the cell's axis d,
     *   the face form's mean over the cell's interior faces of that axis
     *   (face number / 2; an axis without interior faces takes the mean
     *   over all of them), or the strain-rate form's rate sqrt(2 D':D');
     * - fields[dim + d]: the mean slip rate of the cell's walls with
     *   friction on axis d, and fields[2 dim + d] 1 where it has such a
     *   wall (0 elsewhere), so that a coarsened cell's rate is their
     *   ratio instead of a mean diluted by the children away from the wall.
     */
    void
    store_rates(const FiniteVolumeGeometry<dim>  &geometry,
                std::vector<std::vector<double>> &fields) const;

    /**
     * Take the warm start from the fields of store_rates(), carried to the
     * current mesh (after reinit(); the ghost entries of the bulk fields
     * valid, a wall face reads only its own, owned cell): a face's rate is
     * the mean of its two cells' on the face's axis in each, a wall face's
     * that of its cell on its axis. Without it the first pass after a mesh
     * change starts from all-stick and builds the AMG hierarchy for that
     * stiff operator, which then serves the later passes, whose
     * viscosities fall by orders of magnitude where the grains flow: in
     * the adaptive drum (doc/performance.md) that step's CG solves took
     * about 290 iterations each.
     */
    void
    restore_rates(const FiniteVolumeGeometry<dim>        &geometry,
                  const std::vector<std::vector<double>> &fields);

    /** How the bulk friction acts (see the class documentation). */
    enum class StressForm
    {
      face,
      strain_rate
    };

  private:
    /**
     * Whether boundary face @p f carries friction: a wall, Coulomb with
     * mu_w > 0, or rough (no-slip) when there is bulk friction.
     */
    bool
    has_wall_friction(
      const typename FiniteVolumeGeometry<dim>::BoundaryFace &f) const;

    /** The pass of a stick-slip iteration: what changed in it. */
    struct PassChange
    {
      double       delta;
      unsigned int changed     = 0;
      double       ratio       = 0;
      double       rate_change = 0;
      /**
       * A face or wall with shear rate @p r after the pass, whose
       * state (@p slip, @p rate of the last pass) set its coefficient:
       * it slips when r > 2 delta; the ratio of its traction to its bound is
       * r over the rate of its coefficient.
       */
      void
      update(const double r, char &slip, double &rate, const bool counts);

      /**
       * The same for a cell of the strain-rate form, where stick and slip
       * are one smooth law (the viscosity mu p / max(r, 2 delta)): a cell
       * crossing 2 delta is no change of its own; the change is that of
       * the viscosity, |max(rate, 2 delta) / max(r, 2 delta) - 1|.
       */
      void
      update_viscosity(const double r, char &slip, double &rate);
    };

    /**
     * The walls' part of a pass's change (see PassChange::update), the
     * statistics' stress ratio, and whether the passes may end: no face or
     * wall changed between stick and slip and no rate (or viscosity)
     * changed by more than the tolerance, on any rank. Collective.
     */
    bool
    settled(const FiniteVolumeGeometry<dim>           &geometry,
            const std::vector<double>                 &wall_bound,
            const std::vector<dealii::Tensor<1, dim>> &velocity,
            PassChange                                &change,
            FrictionResult                            &result);

    /** The rate in the coefficient bound / rate of a face or cell. */
    double
    lagged_rate(const bool slip, const double rate) const
    {
      return slip ? std::max(rate, 2 * delta) : 2 * delta;
    }

    /**
     * The bound mu p_s |f| of every boundary face (zero where the wall
     * has no friction or bears no load).
     */
    std::vector<double>
    wall_bounds(const FiniteVolumeGeometry<dim>           &geometry,
                const std::vector<double>                 &phi,
                const std::vector<double>                 &pressure,
                const std::vector<dealii::Tensor<1, dim>> &velocity) const;

    /** The tangential velocity of boundary face @p j's cell against the wall.
     */
    dealii::Tensor<1, dim>
    wall_slip_velocity(
      const FiniteVolumeGeometry<dim>           &geometry,
      const unsigned int                         j,
      const std::vector<dealii::Tensor<1, dim>> &velocity) const;

    /**
     * Build the AMG hierarchy for the current restricted system: scalar
     * (face form), or for dim components with the rigid motions and the
     * dilation of the cells' centroids @p centroid (restricted rows) as
     * near null space.
     */
    void
    build_amg(const std::vector<dealii::TrilinosWrappers::MPI::Vector>
                *centroid = nullptr);

    /**
     * CG on the restricted system from @p x (kept rows of a full vector)
     * for right-hand side @p rhs; a failure with a hierarchy of an earlier
     * pass or step (@p fresh false) rebuilds it, build_amg(@p centroid), and
     * tries again. Returns the iterations.
     */
    unsigned int
    solve(dealii::TrilinosWrappers::MPI::Vector                    &x,
          const dealii::TrilinosWrappers::MPI::Vector              &rhs,
          bool                                                     &fresh,
          const std::vector<dealii::TrilinosWrappers::MPI::Vector> *centroid =
            nullptr);

    /** The face form of apply() (see there). */
    void
    apply_faces(const FiniteVolumeGeometry<dim>     &geometry,
                GhostExchange<dim>                  &exchange,
                const std::vector<double>           &phi,
                const std::vector<double>           &pressure,
                const std::vector<double>           &distance,
                const std::vector<double>           &wall_bound,
                const double                         dt,
                std::vector<dealii::Tensor<1, dim>> &velocity,
                FrictionResult                      &result);

    /** The strain-rate form of apply() (see there). */
    void
    apply_cells(const FiniteVolumeGeometry<dim>     &geometry,
                GhostExchange<dim>                  &exchange,
                const std::vector<double>           &phi,
                const std::vector<double>           &pressure,
                const std::vector<double>           &wall_bound,
                const double                         dt,
                std::vector<dealii::Tensor<1, dim>> &velocity,
                FrictionResult                      &result);

    /**
     * p_s on interior face @p i: interpolated between the centroids, or to
     * zero at a free surface inside the cell without pressure.
     */
    static double
    face_pressure(const FiniteVolumeGeometry<dim> &geometry,
                  const unsigned int               i,
                  const std::vector<double>       &pressure,
                  const std::vector<double>       &distance);

    RunParameters                       run;
    const BoundaryConditions<dim>      *bc = nullptr;
    std::unique_ptr<FrictionModel<dim>> model;
    std::string                         model_name;
    bool                                bulk = false, wall = false;
    StressForm                          form = StressForm::face;
    /** The factor alpha of the fit's residual in the strain-rate form. */
    double                                    alpha            = 0.5;
    double                                    delta            = 1e-3;
    unsigned int                              max_passes       = 30;
    double                                    slip_tolerance   = 1e-3;
    double                                    linear_tolerance = 1e-8;
    dealii::TrilinosWrappers::SparsityPattern sparsity;
    dealii::TrilinosWrappers::SparseMatrix    matrix;
    /** Where the face form's passes write into matrix. */
    typename FiniteVolumeGeometry<dim>::MatrixEntries entries;
    /** The strain-rate form's operator. */
    StrainRateOperator<dim> strain_rate;
    /** matrix on the cells that friction couples (the others keep v*). */
    RestrictedSystem system;
    /**
     * The rows of system: the coupled rows and the rows that the matrix's
     * pattern couples to them (the extra rows hold only their mass, with
     * b = 0), kept while the coupled rows stay inside; replaced when the
     * hierarchy is rebuilt, by the coupled rows alone after a solve that
     * did not settle. Rows that stay let the system refill its values and
     * keep its AMG hierarchy: the loaded cells at a flowing surface change
     * in most steps, a layer around them rarely.
     */
    dealii::TrilinosWrappers::MPI::Vector rows;

    /**
     * Update rows for @p coupled, once per apply() (a new layer around it
     * when it has left them, or when the hierarchy is to be rebuilt
     * anyway). Collective.
     */
    void
    update_rows(const dealii::TrilinosWrappers::MPI::Vector &coupled);

    /** The CG vectors on its rows, and system.builds() when they were made. */
    dealii::TrilinosWrappers::MPI::Vector xs, bs;
    unsigned int                          vectors_of = 0;
    /**
     * The AMG hierarchy and the matrix it was built on (declared first, so
     * that it outlives the hierarchy). It is kept across passes and
     * friction solves (steps, coupling passes) while the restricted system
     * keeps its rows (system.builds() equals amg_built_for), and rebuilt at
     * the start of a solve (amg_stale) after one whose passes did not
     * settle or whose CG solves needed on average more than
     * 2 amg_fresh_iterations + 10.
     */
    dealii::TrilinosWrappers::SparseMatrix                     amg_matrix;
    std::unique_ptr<dealii::TrilinosWrappers::PreconditionAMG> amg;
    unsigned int amg_built_for = dealii::numbers::invalid_unsigned_int;
    /** The most CG iterations of a solve in the pass that built it. */
    unsigned int amg_fresh_iterations = 0;
    bool         amg_stale            = false;
    /** Whether the passes of the last apply() ended without settling. */
    bool capped = false;
    /** Whether the passes of the current apply() settled. */
    bool settled_passes = false;
    /** The CG iterations and solves of the last apply(). */
    unsigned int step_iterations = 0, step_solves = 0;

    /**
     * Whether the hierarchy is to be (re)built for the current restricted
     * system.
     */
    bool
    needs_amg() const
    {
      return !amg || amg_stale || amg_built_for != system.builds();
    }
    /** Whether each interior and boundary face slipped in the last step
     * (cleared on a new mesh). */
    std::vector<char> face_slip, wall_slip;
    /** The shear (slip) rate of every face in the last pass, in 1/s. */
    std::vector<double> face_rate, wall_rate;
    /** The same for every cell in the strain-rate form (rate sqrt(2 D':D')). */
    std::vector<char>   cell_slip;
    std::vector<double> cell_rate;
  };
} // namespace Sable

#endif
