# Target-independent sources of the replay program: firmware/m7 (bare metal) and
# tools/replay (hosted: host reference, aarch64) compile the same list.
set(LMPC_REPLAY_SOURCES
  ${CMAKE_CURRENT_LIST_DIR}/console.cpp
  ${CMAKE_CURRENT_LIST_DIR}/replay.cpp
  ${CMAKE_CURRENT_LIST_DIR}/mmio_can_bus.cpp
  ${CMAKE_CURRENT_LIST_DIR}/can_selftest.cpp)
