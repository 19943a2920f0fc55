# lmpc_simlib: simulated vehicle (plant.*), sensors (sensors.*), drift injection (drift.*) and
# generated routes (routes_gen.*, route_plan.*, route_csv.cpp) for the SIL harness. Included
# from tools/sim/CMakeLists.txt and from tests/tools; the guard lets both include it whichever
# comes first (tests/ is configured before tools/).
include_guard(GLOBAL)

add_library(lmpc_simlib STATIC
  ${CMAKE_CURRENT_LIST_DIR}/plant.cpp
  ${CMAKE_CURRENT_LIST_DIR}/sensors.cpp
  ${CMAKE_CURRENT_LIST_DIR}/drift.cpp
  ${CMAKE_CURRENT_LIST_DIR}/routes_gen.cpp
  ${CMAKE_CURRENT_LIST_DIR}/route_plan.cpp
  ${CMAKE_CURRENT_LIST_DIR}/route_csv.cpp
  ${CMAKE_CURRENT_LIST_DIR}/road_metric.cpp)
# Consumers include "sim/plant.hpp", "sim/sensors.hpp", "sim/drift.hpp", "sim/routes_gen.hpp".
target_include_directories(lmpc_simlib PUBLIC ${CMAKE_CURRENT_LIST_DIR}/..)
target_link_libraries(lmpc_simlib PRIVATE lmpc_host_flags)
