# Unit tests of the SIL harness's host-side libraries; skipped when the tools are not built.
if(NOT LMPC_BUILD_TOOLS OR CMAKE_CROSSCOMPILING)
  return()
endif()

# tests/ is configured before tools/, so define lmpc_simlib here if nobody has yet.
include(${PROJECT_SOURCE_DIR}/tools/sim/plant.cmake)

foreach(name plant sensors drift routes_gen road_metric)
  lmpc_add_test(NAME tools_test_${name} SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/test_${name}.cpp
    LIBS lmpc_simlib LABELS unit)
endforeach()
# lmpc_longrun's safe-stop table (tools/sim/cause_tally.hpp, header-only over the firmware loop).
lmpc_add_test(NAME tools_test_cause_tally SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/test_cause_tally.cpp
  LIBS lmpc_app LABELS unit)
target_include_directories(tools_test_cause_tally PRIVATE ${PROJECT_SOURCE_DIR}/tools)

# lmpc-m7.elf's loop replay (docs/targets.md, "Loop replay"): the vcan suite boot records the
# candump log of an lmpc-ecu --lockstep run into the build tree (build/host-release/m7-loop),
# where tools/test-cross and tools/timing-budget take it (tools/replay/loop-data).
if(TARGET lmpc-loop-log-gen)
  find_program(LMPC_LOOP_PYTHON3 NAMES python3 REQUIRED)
  # Both log readers refuse a log that is not a lockstep run, and split a valid one alike.
  add_test(NAME tools_loop_log
           COMMAND ${LMPC_LOOP_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/test_loop_log.py $<TARGET_FILE:lmpc-loop-log-gen>
                   ${PROJECT_SOURCE_DIR}/tools/replay/check_loop.py)
  set_tests_properties(tools_loop_log PROPERTIES LABELS unit TIMEOUT 60)
endif()
if(COMMAND lmpc_add_vcan_test AND TARGET lmpc-loop-log-gen)
  set(lmpc_loop_record ${CMAKE_CURRENT_BINARY_DIR}/record_m7_loop_log)
  file(GENERATE OUTPUT ${lmpc_loop_record}
       CONTENT "#!/bin/sh\n# Generated from tests/tools/CMakeLists.txt; run by tests/hal/vcan/run-suite where vcan0 exists.\nexec ${PROJECT_SOURCE_DIR}/tools/replay/record-loop-log $<TARGET_FILE:lmpc_sim> $<TARGET_FILE:lmpc-loop-log-gen> ${CMAKE_BINARY_DIR}/m7-loop\n"
       FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
  lmpc_add_vcan_test(SCRIPT ${lmpc_loop_record})
endif()
