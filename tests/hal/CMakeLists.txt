# One test executable per test_*.cpp file in this directory.
file(GLOB lmpc_hal_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${lmpc_hal_tests})
  get_filename_component(name ${src} NAME_WE)
  lmpc_add_test(NAME hal_${name} SOURCES ${src} LIBS lmpc_hal)
endforeach()

# Linux backends: host-side checks (no CAN needed), and the vcan0 suite.
if(TARGET lmpc_hal_socketcan)
  foreach(name test_socketcan_bus test_linux_clock)
    lmpc_add_test(NAME hal_socketcan_${name} SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/socketcan/${name}.cpp
      LIBS lmpc_hal_socketcan)
  endforeach()
  include(${CMAKE_CURRENT_SOURCE_DIR}/vcan/vcan.cmake)
endif()
