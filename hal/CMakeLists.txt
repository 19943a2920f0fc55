# Hardware abstraction: interfaces and the in-memory backend build for every target; the
# Linux backends (SocketCAN, CLOCK_MONOTONIC) only where Linux is the target OS.
add_library(lmpc_hal STATIC
  can_bus.cpp
  loopback/loopback_bus.cpp)
target_include_directories(lmpc_hal PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lmpc_hal PRIVATE lmpc_firmware_flags)

if(NOT LMPC_BARE_METAL AND CMAKE_SYSTEM_NAME STREQUAL "Linux")
  add_library(lmpc_hal_socketcan STATIC
    socketcan/socketcan_bus.cpp
    linux/linux_clock.cpp)
  target_link_libraries(lmpc_hal_socketcan PUBLIC lmpc_hal PRIVATE lmpc_firmware_flags)
endif()
