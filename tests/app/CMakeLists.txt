# One test executable per test_*.cpp file in this directory.
file(GLOB lmpc_app_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${lmpc_app_tests})
  get_filename_component(name ${src} NAME_WE)
  lmpc_add_test(NAME app_${name} SOURCES ${src} LIBS lmpc_app)
endforeach()
