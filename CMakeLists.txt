cmake_minimum_required(VERSION 3.25)
project(lmpc VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

set(LMPC_SCALAR "double" CACHE STRING "Scalar type of the control core (double or float)")
set_property(CACHE LMPC_SCALAR PROPERTY STRINGS double float)
option(LMPC_BUILD_TESTS "Build unit and SIL tests" ON)
option(LMPC_BUILD_TOOLS "Build host-side tools (SIL harness, benchmarks)" ON)
# Which of tools/ (host-float: the SIL alone, to run its suites in single precision).
set(LMPC_TOOL_MODULES "sim;bench;qpgen;timing;params" CACHE STRING "tools/ subdirectories built with LMPC_BUILD_TOOLS")
option(LMPC_BARE_METAL "Target is bare metal (no OS, no SocketCAN)" OFF)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)

# Flags every firmware translation unit gets, on every target.
add_library(lmpc_firmware_flags INTERFACE)
target_compile_options(lmpc_firmware_flags INTERFACE
  -Wall -Wextra -Werror
  $<$<COMPILE_LANGUAGE:CXX>:-fno-exceptions -fno-rtti>)
target_compile_definitions(lmpc_firmware_flags INTERFACE
  EIGEN_NO_MALLOC EIGEN_NO_IO LMPC_SCALAR=${LMPC_SCALAR})
target_link_libraries(lmpc_firmware_flags INTERFACE Eigen3::Eigen)

# Flags for host-side code (tests, tools): warnings as errors too, exceptions allowed.
add_library(lmpc_host_flags INTERFACE)
target_compile_options(lmpc_host_flags INTERFACE -Wall -Wextra -Werror)
target_compile_definitions(lmpc_host_flags INTERFACE LMPC_SCALAR=${LMPC_SCALAR})

# The bare-metal image's tests (firmware/m7: QEMU runs) are found from the top of the build tree
# (ctest --preset cortex-m7) only when testing is enabled here.
if(LMPC_BARE_METAL)
  enable_testing()
endif()
add_subdirectory(firmware)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/hal/CMakeLists.txt)
  add_subdirectory(hal)
endif()

# Tools before tests: SIL tests drive the tools' programs.
if(LMPC_BUILD_TESTS)
  enable_testing()
endif()
if(LMPC_BUILD_TOOLS AND NOT CMAKE_CROSSCOMPILING)
  add_subdirectory(tools)
endif()
# Replay program for the cross-target comparison (docs/targets.md): hosted targets only,
# including cross builds; the bare-metal build has firmware/m7 instead.
if(NOT LMPC_BARE_METAL)
  add_subdirectory(tools/replay)
endif()
if(LMPC_BUILD_TESTS)
  if(CMAKE_CROSSCOMPILING)
    include(toolchain/cross_gtest.cmake)
  endif()
  add_subdirectory(tests)
endif()
