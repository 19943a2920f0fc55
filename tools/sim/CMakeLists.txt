include(${CMAKE_CURRENT_SOURCE_DIR}/plant.cmake)

add_library(lmpc_silcore STATIC paths.cpp runner.cpp controllers.cpp report.cpp suites.cpp)
target_include_directories(lmpc_silcore PUBLIC ${PROJECT_SOURCE_DIR}/tools)
target_link_libraries(lmpc_silcore PUBLIC lmpc_control lmpc_simlib PRIVATE lmpc_host_flags)
target_link_libraries(lmpc_silcore PRIVATE lmpc_ecu_support)  # --path FILE: the firmware's route loader

# SIL over CAN (--bus, --quantize can): the protocol codec, the firmware loop for the loopback
# bus, SocketCAN and lmpc-ecu as the child process for a real interface.
target_sources(lmpc_silcore PRIVATE bus_link.cpp quantize.cpp)
target_sources(lmpc_silcore PRIVATE faults.cpp)  # --suite faults: injection on the loopback send path
target_link_libraries(lmpc_silcore PUBLIC lmpc_app lmpc_hal_socketcan lmpc_ecu_support)
target_compile_definitions(lmpc_silcore PRIVATE LMPC_ECU_PATH="$<TARGET_FILE:lmpc-ecu>"
  LMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_executable(lmpc_sim main.cpp)
target_link_libraries(lmpc_sim PRIVATE lmpc_silcore lmpc_host_flags)
add_dependencies(lmpc_sim lmpc-ecu)  # --bus starts it
include(${CMAKE_CURRENT_SOURCE_DIR}/longrun.cmake)

# lmpc_route_gen (tools/make-route): the generated routes as map-tool CSVs.
add_executable(lmpc_route_gen route_gen_main.cpp)
target_link_libraries(lmpc_route_gen PRIVATE lmpc_simlib lmpc_host_flags)
