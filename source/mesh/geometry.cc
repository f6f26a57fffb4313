#include <sable/core/parameters.h>
#include <sable/mesh/geometry.h>

#include <algorithm>

namespace Sable
{
  using namespace dealii;

  namespace
  {
    bool
    contains(const std::vector<unsigned int> &v, const unsigned int id)
    {
      return std::find(v.begin(), v.end(), id) != v.end();
    }
  } // namespace

  template <int dim>
  void
  BoundaryConditions<dim>::declare_parameters(ParameterHandler &prm)
  {
    prm.enter_subsection("Boundary conditions");
    prm.declare_entry("Open boundaries",
                      "",
                      Patterns::List(Patterns::Integer(0)),
                      "Boundary ids where grains leave freely with p_s = 0 "
                      "on the face (an open top, an orifice). Every id not "
                      "listed as open or inflow is a wall.");
    prm.declare_entry("Inflow boundaries",
                      "",
                      Patterns::List(Patterns::Integer(0)),
                      "Boundary ids where grains enter with the inflow solid "
                      "fraction and velocity.");
    prm.declare_entry("Inflow solid fraction",
                      "0.3",
                      Patterns::Double(0., 1.),
                      "phi_s of the entering grains (dimensionless, at most "
                      "the maximum packing fraction).");
    prm.declare_entry("Inflow velocity",
                      "",
                      Patterns::Anything(),
                      "Comma-separated velocity of the entering grains, in "
                      "m/s (dim components); needed when there are inflow "
                      "boundaries.");
    prm.declare_entry("No slip boundaries",
                      "",
                      Patterns::List(Patterns::Integer(0)),
                      "Wall ids where the grains take the wall velocity; the "
                      "other walls are free-slip.");
    prm.declare_entry("Wall friction",
                      "",
                      Patterns::Map(Patterns::Integer(0), Patterns::Double(0.)),
                      "Coulomb wall friction, as a list of id:mu_w pairs (for "
                      "example 0:0.3, 1:0.3): the grains slide along wall id "
                      "with a shear stress of at most mu_w p_s. Walls not "
                      "listed (and not no slip) are free-slip.");
    prm.declare_entry(
      "Sliding boundaries",
      "",
      Patterns::Anything(),
      "Walls that slide along themselves at a constant velocity, as "
      "id: velocity entries separated by semicolons, the velocity's dim "
      "components separated by commas, in m/s (for example 0: 0,0.01; 1: "
      "0,0.01). The velocity must be tangential to the wall (the boundary "
      "does not move): checked on the mesh, to 1e-6 of its magnitude. A "
      "sliding wall drags the grains through its friction (Wall friction, or "
      "no slip; a wall with neither does nothing to them) and is the wall "
      "velocity of the fluid (unless listed in Fluid/Slip boundaries).");
    prm.declare_entry("Rotating boundaries",
                      "",
                      Patterns::List(Patterns::Integer(0)),
                      "Wall ids that rotate about the rotation center (about "
                      "+e_z; in 3D about the z axis through the center).");
    prm.declare_entry("Angular velocity",
                      "0",
                      Patterns::Double(),
                      "Rotation rate of the rotating walls, in rad/s; "
                      "positive is counter-clockwise about +e_z.");
    prm.declare_entry("Rotation center",
                      "0,0",
                      Patterns::Anything(),
                      "A point on the rotation axis (x,y), in m.");
    prm.leave_subsection();
  }

  template <int dim>
  void
  BoundaryConditions<dim>::parse_parameters(ParameterHandler &prm)
  {
    prm.enter_subsection("Boundary conditions");
    open_ids     = parse_ids(prm.get("Open boundaries"),
                         "Boundary conditions/Open boundaries");
    inflow_ids   = parse_ids(prm.get("Inflow boundaries"),
                           "Boundary conditions/Inflow boundaries");
    no_slip_ids  = parse_ids(prm.get("No slip boundaries"),
                            "Boundary conditions/No slip boundaries");
    rotating_ids = parse_ids(prm.get("Rotating boundaries"),
                             "Boundary conditions/Rotating boundaries");
    sliding_velocities.clear();
    for (const auto &entry :
         Utilities::split_string_list(prm.get("Sliding boundaries"), ';'))
      {
        const auto pair = Utilities::split_string_list(entry, ':');
        AssertThrow(pair.size() == 2,
                    ExcMessage("Boundary conditions/Sliding boundaries: <" +
                               entry + "> is not of the form id: velocity."));
        int id = -1;
        try
          {
            id = Utilities::string_to_int(pair[0]);
          }
        catch (...)
          {}
        AssertThrow(id >= 0 && !contains(rotating_ids, id) &&
                      sliding_velocities.count(id) == 0 &&
                      kind(id) == BoundaryKind::wall,
                    ExcMessage("Boundary conditions/Sliding boundaries: id <" +
                               pair[0] +
                               "> is not a boundary id, is listed twice, is "
                               "also rotating, or is an open or inflow "
                               "boundary."));
        const auto v =
          parse_doubles(pair[1],
                        dim,
                        "Boundary conditions/Sliding boundaries, id " +
                          pair[0]);
        Tensor<1, dim> &w = sliding_velocities[id];
        for (unsigned int d = 0; d < dim; ++d)
          w[d] = v[d];
      }
    wall_friction_coefficients.clear();
    for (const auto &entry :
         Utilities::split_string_list(prm.get("Wall friction"), ','))
      {
        const auto pair = Utilities::split_string_list(entry, ':');
        AssertThrow(pair.size() == 2,
                    ExcMessage("Boundary conditions/Wall friction: <" + entry +
                               "> is not of the form id:mu_w."));
        wall_friction_coefficients[Utilities::string_to_int(pair[0])] =
          Utilities::string_to_double(pair[1]);
      }
    inflow_solid_fraction = prm.get_double("Inflow solid fraction");
    if (!inflow_ids.empty() ||
        !Utilities::trim(prm.get("Inflow velocity")).empty())
      {
        const auto v = parse_doubles(prm.get("Inflow velocity"),
                                     dim,
                                     "Boundary conditions/Inflow velocity");
        for (unsigned int d = 0; d < dim; ++d)
          inflow_velocity[d] = v[d];
      }
    angular_velocity   = prm.get_double("Angular velocity");
    const auto c       = parse_doubles(prm.get("Rotation center"),
                                 2,
                                 "Boundary conditions/Rotation center");
    rotation_center[0] = c[0];
    rotation_center[1] = c[1];
    prm.leave_subsection();

    for (const unsigned int id : open_ids)
      AssertThrow(!contains(inflow_ids, id),
                  ExcMessage("Boundary id " + std::to_string(id) +
                             " is listed both as open and as inflow."));
  }

  template <int dim>
  BoundaryKind
  BoundaryConditions<dim>::kind(const types::boundary_id id) const
  {
    if (contains(open_ids, id))
      return BoundaryKind::open;
    if (contains(inflow_ids, id))
      return BoundaryKind::inflow;
    return BoundaryKind::wall;
  }

  template <int dim>
  bool
  BoundaryConditions<dim>::no_slip(const types::boundary_id id) const
  {
    return contains(no_slip_ids, id);
  }

  template <int dim>
  double
  BoundaryConditions<dim>::wall_friction(const types::boundary_id id) const
  {
    const auto it = wall_friction_coefficients.find(id);
    return it == wall_friction_coefficients.end() ? 0. : it->second;
  }

  template <int dim>
  Tensor<1, dim>
  BoundaryConditions<dim>::wall_velocity(const types::boundary_id id,
                                         const Point<dim>        &x) const
  {
    Tensor<1, dim> v;
    if (contains(rotating_ids, id))
      {
        // Omega e_z x (x - c): counter-clockwise for Omega > 0.
        v[0] = -angular_velocity * (x[1] - rotation_center[1]);
        v[1] = angular_velocity * (x[0] - rotation_center[0]);
      }
    const auto sliding = sliding_velocities.find(id);
    if (sliding != sliding_velocities.end())
      v = sliding->second;
    return v;
  }

  template <int dim>
  std::vector<unsigned int>
  BoundaryConditions<dim>::named_ids() const
  {
    std::vector<unsigned int> all = open_ids;
    for (const auto *list : {&inflow_ids, &no_slip_ids, &rotating_ids})
      all.insert(all.end(), list->begin(), list->end());
    for (const auto &entry : wall_friction_coefficients)
      all.push_back(entry.first);
    for (const auto &entry : sliding_velocities)
      all.push_back(entry.first);
    return all;
  }

  template <int dim>
  void
  BoundaryConditions<dim>::check_sliding_walls(
    const std::vector<std::pair<unsigned int, Tensor<1, dim>>> &faces,
    const MPI_Comm                                              comm) const
  {
    // The largest |v.n| / |v| of each sliding id over the faces.
    std::vector<double> worst(sliding_velocities.size(), 0.);
    unsigned int        k = 0;
    for (const auto &[id, v] : sliding_velocities)
      {
        for (const auto &[face_id, normal] : faces)
          if (face_id == id && v.norm() > 0)
            worst[k] = std::max(worst[k], std::abs(v * normal) / v.norm());
        ++k;
      }
    Utilities::MPI::max(worst, comm, worst);
    k = 0;
    for (const auto &entry : sliding_velocities)
      {
        AssertThrow(worst[k] <= 1e-6,
                    ExcMessage(
                      "Boundary conditions/Sliding boundaries: the velocity "
                      "of wall " +
                      std::to_string(entry.first) +
                      " is not tangential to it (|v.n| / |v| = " +
                      std::to_string(worst[k]) +
                      " on a face); a sliding wall cannot move the boundary."));
        ++k;
      }
  }

  template class BoundaryConditions<2>;
  template class BoundaryConditions<3>;
} // namespace Sable
