# One test executable per test_*.cpp file in this directory.
file(GLOB lmpc_control_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${lmpc_control_tests})
  get_filename_component(name ${src} NAME_WE)
  lmpc_add_test(NAME control_${name} SOURCES ${src} LIBS lmpc_control)
endforeach()
