# One test executable per test_*.cpp file in this directory.
file(GLOB lmpc_protocol_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${lmpc_protocol_tests})
  get_filename_component(name ${src} NAME_WE)
  lmpc_add_test(NAME protocol_${name} SOURCES ${src} LIBS lmpc_protocol)
endforeach()

# Tables and sample frames as JSON, checked against docs/lmpc.dbc with canmatrix.
add_executable(protocol_table_dump protocol_table_dump.cpp)
target_link_libraries(protocol_table_dump PRIVATE lmpc_protocol lmpc_host_flags)
add_test(NAME protocol_dbc_canmatrix
  COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_dbc.py
    --dump $<TARGET_FILE:protocol_table_dump> --dbc ${PROJECT_SOURCE_DIR}/docs/lmpc.dbc)
set_tests_properties(protocol_dbc_canmatrix PROPERTIES LABELS unit)
