# QP problem generator for tools/qp_check.py, and a compile check of the solver with the
# firmware flags.
add_executable(lmpc_qpgen qpgen_main.cpp)
target_link_libraries(lmpc_qpgen PRIVATE lmpc_control lmpc_host_flags)
target_include_directories(lmpc_qpgen PRIVATE ${PROJECT_SOURCE_DIR})

add_library(lmpc_qp_firmware_flags_check OBJECT firmware_flags_check.cpp)
target_link_libraries(lmpc_qp_firmware_flags_check PRIVATE lmpc_control lmpc_firmware_flags)

if(LMPC_BUILD_TESTS)
  # The Debian interpreter carries python3-cvxopt and python3-numpy.
  find_program(LMPC_DEBIAN_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
  if(NOT LMPC_DEBIAN_PYTHON3)
    set(LMPC_DEBIAN_PYTHON3 python3)
  endif()
  set(dump ${CMAKE_CURRENT_BINARY_DIR}/qpgen_random.jsonl)
  add_test(NAME qpgen_random_generate COMMAND lmpc_qpgen --out ${dump} --count 1200 --seed 1)
  add_test(NAME qpgen_random_check
           COMMAND ${LMPC_DEBIAN_PYTHON3} ${PROJECT_SOURCE_DIR}/tools/qp_check.py ${dump} --min-count 1000)
  set_tests_properties(qpgen_random_generate PROPERTIES LABELS unit FIXTURES_SETUP qpgen_dump)
  set_tests_properties(qpgen_random_check PROPERTIES LABELS unit FIXTURES_REQUIRED qpgen_dump TIMEOUT 600)
endif()
