# lmpc_longrun (docs/faults.md): the firmware loop over the loopback bus on a long random path
# with random faults and drifts. The CTest run is 10 simulated minutes; `lmpc_longrun` alone
# drives the hour.
add_executable(lmpc_longrun ${CMAKE_CURRENT_LIST_DIR}/longrun.cpp)
target_link_libraries(lmpc_longrun PRIVATE lmpc_app lmpc_simlib lmpc_host_flags)
if(LMPC_BUILD_TESTS)
  add_test(NAME sil_longrun_10min COMMAND lmpc_longrun --duration 600 --seed 1)
  set_tests_properties(sil_longrun_10min PROPERTIES LABELS sil TIMEOUT 600)
endif()
