# lmpc_simlib: simulated vehicle (plant.*), sensors (sensors.*) and drift injection (drift.*)
# for the SIL harness. Included from tools/sim/CMakeLists.txt and from tests/tools; the guard
# lets both include it whichever comes first (tests/ is configured before tools/).
include_guard(GLOBAL)

add_library(lmpc_simlib STATIC
  ${CMAKE_CURRENT_LIST_DIR}/plant.cpp
  ${CMAKE_CURRENT_LIST_DIR}/sensors.cpp
  ${CMAKE_CURRENT_LIST_DIR}/drift.cpp)
# Consumers include "sim/plant.hpp", "sim/sensors.hpp", "sim/drift.hpp".
target_include_directories(lmpc_simlib PUBLIC ${CMAKE_CURRENT_LIST_DIR}/..)
target_link_libraries(lmpc_simlib PRIVATE lmpc_host_flags)
