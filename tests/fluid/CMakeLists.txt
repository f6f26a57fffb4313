deal_ii_pickup_tests()

# Settling against the drag law (tests/fluid/settling.py solves the balance
# with its own implementation of the law and asserts the bounds).
set(_settling /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/settling.py)
set(_settling_args --sable $<TARGET_FILE:sable-bin>
    --prm ${CMAKE_SOURCE_DIR}/prm/settling/settling.prm
    --runs ${CMAKE_CURRENT_BINARY_DIR}/settling-runs)
add_test(NAME fluid.settling_terminal
  COMMAND ${_settling} terminal ${_settling_args})
add_test(NAME fluid.settling_terminal_np2
  COMMAND ${_settling} terminal ${_settling_args} --np 2)
add_test(NAME fluid.settling_hindered
  COMMAND ${_settling} hindered ${_settling_args})
add_test(NAME fluid.packed_bed_flow
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/packed_bed_flow.py
          --sable $<TARGET_FILE:sable-bin>
          --prm ${CMAKE_SOURCE_DIR}/prm/fluidised_bed/fluidised_bed.prm
          --runs ${CMAKE_CURRENT_BINARY_DIR}/packed-bed-flow-runs)
# Turbulent channel flow with k-epsilon: force balance, friction factor
# (Dean), log law, positivity and convergence over 8-128 cells across.
add_test(NAME fluid.channel_k_epsilon
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/channel.py
          --sable $<TARGET_FILE:sable-bin>
          --prm ${CMAKE_SOURCE_DIR}/prm/channel/channel.prm
          --runs ${CMAKE_CURRENT_BINARY_DIR}/channel-runs)
add_test(NAME fluid.channel_k_epsilon_np2
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/channel.py
          --sable $<TARGET_FILE:sable-bin>
          --prm ${CMAKE_SOURCE_DIR}/prm/channel/channel.prm
          --runs ${CMAKE_CURRENT_BINARY_DIR}/channel-runs-np2
          --np 2 --cells 16,32)
# The chute-charging case for 0.3 s: inflow balance, packing bound, k and
# epsilon positive.
add_test(NAME fluid.chute_charging
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/chute.py
          --sable $<TARGET_FILE:sable-bin>
          --case ${CMAKE_SOURCE_DIR}/prm/chute_charging
          --runs ${CMAKE_CURRENT_BINARY_DIR}/chute-run)
sable_label_tests(fast)
# 3D (about a minute and a half: not in CI).
add_test(NAME fluid.settling_terminal_3d
  COMMAND ${_settling} terminal-3d ${_settling_args})
set_tests_properties(fluid.settling_terminal_3d PROPERTIES LABELS validation)
