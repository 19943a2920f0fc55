# lmpc_longrun (docs/faults.md): the firmware loop over the loopback bus on a long random path
# with random faults and drifts, or laps of a closed route (--route). The CTest runs are 10
# simulated minutes each; `lmpc_longrun` alone drives the hour.
add_executable(lmpc_longrun ${CMAKE_CURRENT_LIST_DIR}/longrun.cpp)
target_link_libraries(lmpc_longrun PRIVATE lmpc_app lmpc_ecu_support lmpc_simlib lmpc_host_flags)
if(LMPC_BUILD_TESTS)
  # Not in single precision: the conditioner refuses the 6 km random road there ("a curve
  # tighter than the steering can drive"; docs/qp.md "Float against double").
  if(NOT LMPC_SCALAR STREQUAL "float")
    add_test(NAME sil_longrun_10min COMMAND lmpc_longrun --duration 600 --seed 1)
    set_tests_properties(sil_longrun_10min PROPERTIES LABELS sil TIMEOUT 600)
  endif()
  # Laps of a generated circuit with the same fault mix (the hour: --duration 3600).
  add_test(NAME sil_longrun_laps_10min COMMAND lmpc_longrun --duration 600 --seed 1 --route circuit-a)
  set_tests_properties(sil_longrun_laps_10min PROPERTIES LABELS sil TIMEOUT 600)
endif()
