# docs/parameters.md from the firmware's parameter tables, and the check that the committed file
# is current.
add_executable(lmpc_params params_main.cpp)
target_link_libraries(lmpc_params PRIVATE lmpc_app lmpc_host_flags)
target_include_directories(lmpc_params PRIVATE ${PROJECT_SOURCE_DIR})

if(LMPC_BUILD_TESTS)
  add_test(NAME params_doc_current
           COMMAND sh -c "$<TARGET_FILE:lmpc_params> --markdown | diff -u ${PROJECT_SOURCE_DIR}/docs/parameters.md -")
  set_tests_properties(params_doc_current PROPERTIES LABELS unit)
  find_program(LMPC_PARAMS_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
  add_test(NAME params_tables_complete
           COMMAND ${LMPC_PARAMS_PYTHON3} ${PROJECT_SOURCE_DIR}/tests/tools/check_param_tables.py ${PROJECT_SOURCE_DIR})
  set_tests_properties(params_tables_complete PROPERTIES LABELS unit)
endif()
