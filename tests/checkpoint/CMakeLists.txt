# Checkpoint/restart and failed steps: scripts that run Sable several times
# and compare (restart.sh, faults.sh; each says what it checks).
set(_dir ${CMAKE_CURRENT_SOURCE_DIR})
set(_collapse ${_dir}/collapse_restart.prm)
set(_packing ${CMAKE_SOURCE_DIR}/tests/granular/column_packing.prm)

function(sable_script_test _name _script)
  add_test(NAME checkpoint.${_name}
    COMMAND bash ${_dir}/${_script} $<TARGET_FILE:sable-bin> ${ARGN})
  set_tests_properties(checkpoint.${_name} PROPERTIES LABELS fast
    PASS_REGULAR_EXPRESSION "resumed run identical|resumed on 1 rank|OK: "
    FAIL_REGULAR_EXPRESSION "FAIL: ")
endfunction()

sable_script_test(restart_kill_in_write.mpirun=1 restart.sh ${_collapse} 1 kill-in-write)
sable_script_test(restart_kill_in_write.mpirun=2 restart.sh ${_collapse} 2 kill-in-write)
sable_script_test(fluid_restart_kill_in_write.mpirun=1 restart.sh ${_dir}/fluid_restart.prm 1 kill-in-write 1e-8)
sable_script_test(fluid_restart_kill_in_write.mpirun=2 restart.sh ${_dir}/fluid_restart.prm 2 kill-in-write 1e-8)
sable_script_test(turbulent_restart_kill_in_write.mpirun=1 restart.sh ${_dir}/turbulent_restart.prm 1 kill-in-write)
sable_script_test(turbulent_restart_kill_in_write.mpirun=2 restart.sh ${_dir}/turbulent_restart.prm 2 kill-in-write)
sable_script_test(restart_kill_anytime restart.sh ${_collapse} 1 kill-anytime)
# The friction impulse of the predictor (State::friction_acceleration) is in
# the checkpoint: the resumed run is identical too (with two coupling passes
# per step, so that the pass loop runs on two ranks).
sable_script_test(restart_friction_impulse.mpirun=2 restart.sh ${_collapse} 2
  kill-in-write exact --set "Transport/Friction coupling=impulse in predictor"
  --set "Transport/Maximum coupling passes=2"
  --set "Transport/Coupling tolerance=0")
# Friction's AMG hierarchy is kept across steps but not saved (both runs drop
# it at a checkpoint): with the strain-rate form and refinement steps that
# miss the checkpoints, so that a hierarchy lives across one, the resumed run
# is identical too (without the drop in the writing run the statistics
# differ).
sable_script_test(restart_strain_rate restart.sh ${_collapse} 1
  kill-in-write exact --set "Friction/Stress form=strain rate"
  --set "Mesh refinement/Time steps between refinement=7")
sable_script_test(restart_other_ranks restart.sh ${_collapse} 2 other-ranks)
sable_script_test(restart_wall_time restart.sh ${_collapse} 1 wall-time)
sable_script_test(fault_nan_once faults.sh ${_packing} nan-once)
sable_script_test(fault_nan_always faults.sh ${_packing} nan-always)
sable_script_test(fault_dt_collapse faults.sh ${_packing} collapse)
sable_script_test(fault_qp faults.sh ${_packing} qp)
