# Tests that need a SocketCAN vcan0 share ONE CTest test (label vcan): one tools/vcan-run call,
# so CI boots the VM once for all of them. Any module registers its test executables with
#   lmpc_add_vcan_test(TARGET target)
# or an executable script without arguments (e.g. one written by file(GENERATE)) with
#   lmpc_add_vcan_test(SCRIPT path)
# and the suite test is created when the top-level directory has been read.

function(lmpc_add_vcan_test)
  cmake_parse_arguments(V "" "TARGET;SCRIPT" "" ${ARGN})
  if(V_SCRIPT)
    set_property(GLOBAL APPEND PROPERTY LMPC_VCAN_TESTS "${V_SCRIPT}")
  else()
    set_property(GLOBAL APPEND PROPERTY LMPC_VCAN_TESTS "$<TARGET_FILE:${V_TARGET}>")
  endif()
endfunction()

function(lmpc_register_vcan_suite)
  get_property(binaries GLOBAL PROPERTY LMPC_VCAN_TESTS)
  # The VM is x86-64 and runs the host's own userland: cross-built binaries are not for it.
  if(NOT binaries OR CMAKE_CROSSCOMPILING)
    return()
  endif()
  add_test(NAME vcan_suite
    COMMAND ${PROJECT_SOURCE_DIR}/tools/vcan-run --timeout 1500 --
            ${PROJECT_SOURCE_DIR}/tests/hal/vcan/run-suite ${binaries})
  set_tests_properties(vcan_suite PROPERTIES LABELS vcan TIMEOUT 1600 RUN_SERIAL TRUE)
endfunction()

get_property(lmpc_vcan_deferred GLOBAL PROPERTY LMPC_VCAN_DEFERRED)
if(NOT lmpc_vcan_deferred)
  set_property(GLOBAL PROPERTY LMPC_VCAN_DEFERRED TRUE)
  cmake_language(DEFER DIRECTORY ${PROJECT_SOURCE_DIR} CALL lmpc_register_vcan_suite)
endif()

add_executable(hal_vcan_socketcan ${CMAKE_CURRENT_LIST_DIR}/test_vcan_socketcan.cpp)
target_link_libraries(hal_vcan_socketcan PRIVATE lmpc_hal_socketcan lmpc_host_flags
  GTest::gtest GTest::gtest_main)
lmpc_add_vcan_test(TARGET hal_vcan_socketcan)
