# Replay of a recorded scenario: the generator (build machine only) and the hosted replay
# program, which builds for every hosted target (host and the aarch64 ECU) so that their output
# can be compared with lmpc-m7.elf. Added from the top level, also when cross-compiling.
include(${PROJECT_SOURCE_DIR}/firmware/m7/sources.cmake)

add_executable(lmpc-replay replay_main.cpp ${LMPC_REPLAY_SOURCES})
target_include_directories(lmpc-replay PRIVATE ${PROJECT_SOURCE_DIR}/firmware ${PROJECT_SOURCE_DIR})
target_link_libraries(lmpc-replay PRIVATE lmpc_control lmpc_hal lmpc_firmware_flags)

if(NOT CMAKE_CROSSCOMPILING AND LMPC_SCALAR STREQUAL "double")
  # Regenerate with: cmake --build --preset host-release --target lmpc-replay-scenario
  add_executable(lmpc-replay-gen gen_scenario.cpp)
  target_link_libraries(lmpc-replay-gen PRIVATE lmpc_control lmpc_host_flags)
  add_custom_target(lmpc-replay-scenario
    COMMAND lmpc-replay-gen ${PROJECT_SOURCE_DIR}/firmware/m7/scenario.hpp
    DEPENDS lmpc-replay-gen
    COMMENT "Writing firmware/m7/scenario.hpp")

  # The loop replay of lmpc-m7.elf (docs/targets.md, "Loop replay"): the route of the recorded
  # run and the header made from its candump log. tools/replay/loop-data drives both.
  if(TARGET lmpc_silcore)
    add_executable(lmpc-loop-log-gen loop_log_gen.cpp)
    target_link_libraries(lmpc-loop-log-gen PRIVATE lmpc_silcore lmpc_app lmpc_ecu_support lmpc_host_flags)
  endif()
endif()
