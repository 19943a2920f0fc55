# One test executable per test_*.cpp file in this directory.
file(GLOB lmpc_protocol_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${lmpc_protocol_tests})
  get_filename_component(name ${src} NAME_WE)
  lmpc_add_test(NAME protocol_${name} SOURCES ${src} LIBS lmpc_protocol)
endforeach()
