# Bad input: each case must end with a non-zero exit and a message that names
# the problem (checked by contrib/expect_failure.sh).
set(_check ${CMAKE_SOURCE_DIR}/contrib/expect_failure.sh)
set(_dir ${CMAKE_CURRENT_SOURCE_DIR})
function(sable_bad_input _name _regex)
  add_test(NAME input.${_name}
    COMMAND bash ${_check} "${_regex}" $<TARGET_FILE:sable-bin> ${ARGN}
    WORKING_DIRECTORY ${_dir})
  set_tests_properties(input.${_name} PROPERTIES LABELS fast)
endfunction()

sable_bad_input(unknown_entry "No entry with name <Grain densty>"
  ${_dir}/unknown_entry.prm)
sable_bad_input(out_of_range "entry value 1.5 for the entry named Maximum packing fraction does not match"
  ${_dir}/out_of_range.prm)
sable_bad_input(missing_mesh "cannot open the mesh file <does-not-exist.msh>"
  ${_dir}/missing_mesh.prm)
sable_bad_input(missing_prm "Cannot open the parameter file <no-such-file.prm>"
  no-such-file.prm)
sable_bad_input(bad_override "does not name a valid entry"
  ${_dir}/valid.prm --set "Time stepping/End tme=1")
sable_bad_input(unknown_boundary "boundary id 7 does not exist"
  ${_dir}/unknown_boundary.prm)
sable_bad_input(overfull_initial_condition "exceeds Material/Maximum packing fraction"
  ${_dir}/overfull.prm)
sable_bad_input(bad_dimension "override --set <Dimension=4> does not name a valid entry and value: The string <4> does not match the given pattern"
  ${_dir}/valid.prm --set "Dimension=4")
sable_bad_input(silo_orifice_width "orifice of width 0.04 m is not a whole number of floor cells.*use for example 0.0375 or 0.05 m"
  ${CMAKE_SOURCE_DIR}/prm/silo_discharge/silo_discharge.prm
  --set "Geometry/Silo/Orifice width=0.04" --set "Time stepping/End time=0.01")
sable_bad_input(closed_domain_full "closed domain is full.*fed through the inflow boundaries 3"
  ${_dir}/closed_inflow.prm)
sable_bad_input(sliding_wall_normal "velocity of wall 2 is not tangential to it"
  ${CMAKE_SOURCE_DIR}/tests/friction/sliding_floor.prm
  --set "Boundary conditions/Sliding boundaries=2: 0.6,0.8")
sable_bad_input(sliding_wall_twice "id <2> is not a boundary id, is listed twice"
  ${CMAKE_SOURCE_DIR}/tests/friction/sliding_floor.prm
  --set "Boundary conditions/Sliding boundaries=2: 1,0\;2: 0.5,0")
sable_bad_input(bed_rotation_zero "Bed rotation/Expected rotation rate must not be 0"
  ${CMAKE_SOURCE_DIR}/tests/friction/drum_wall_drag.prm
  --set "Postprocess/Bed rotation/Expected rotation rate=0")
sable_bad_input(bed_rotation_window "Bed rotation/Check window needs 2 comma-separated numbers"
  ${CMAKE_SOURCE_DIR}/tests/friction/drum_wall_drag.prm
  --set "Postprocess/Bed rotation/Check window=0.1")
sable_bad_input(sliding_wall_components "Sliding boundaries, id 2.*2"
  ${CMAKE_SOURCE_DIR}/tests/friction/sliding_floor.prm
  --set "Boundary conditions/Sliding boundaries=2: 1")

# The fluid's entries.
set(_fluid ${CMAKE_SOURCE_DIR}/prm/settling/settling.prm)
sable_bad_input(fluid_bad_inlet "Fluid/Inlet velocity <0.0.1\\*> is not a valid expression"
  ${_fluid} --set "Fluid/Inlet boundaries=2" --set "Fluid/Inlet velocity=0\;0.1*")
sable_bad_input(fluid_inlet_components "Fluid/Inlet velocity must have 2 expressions"
  ${_fluid} --set "Fluid/Inlet boundaries=2" --set "Fluid/Inlet velocity=0.1")
sable_bad_input(fluid_unknown_boundary "boundary id 9 does not exist"
  ${_fluid} --set "Fluid/Outlet boundaries=9")
sable_bad_input(fluid_without_density "Fluid/Enabled = true needs Material/Fluid density > 0"
  ${_fluid} --set "Material/Fluid density=0")
sable_bad_input(fluid_unknown_drag "Drag model/Model name.*does not match"
  ${_fluid} --set "Drag model/Model name=stokes")
sable_bad_input(fluid_driving_gradient "Fluid/Driving pressure gradient must have 2 components"
  ${_fluid} --set "Fluid/Driving pressure gradient=-8")
sable_bad_input(turbulence_unknown_model "Turbulence/Model name.*does not match"
  ${_fluid} --set "Turbulence/Model name=k-omega")
sable_bad_input(turbulence_wall_distance "Wall distance.*does not match"
  ${_fluid} --set "Turbulence/Model name=k-epsilon" --set "Turbulence/K-epsilon/Wall distance=0")
