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
