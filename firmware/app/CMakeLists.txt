# The firmware loop: inputs -> supervisor -> MPC -> safety limits -> outputs. Sees only the hal
# interfaces; the ECU program (Linux) constructs the SocketCAN and clock backends. The route
# file parser (route_file.*, decimal_number.*) is pure text in, points out, on every target.
add_library(lmpc_app STATIC input_stage.cpp output_stage.cpp
  decimal_number.cpp route_file.cpp route_file_message.cpp)
target_include_directories(lmpc_app PUBLIC ${PROJECT_SOURCE_DIR}/firmware ${PROJECT_SOURCE_DIR})
target_link_libraries(lmpc_app PUBLIC lmpc_control lmpc_protocol lmpc_hal PRIVATE lmpc_firmware_flags)

if(NOT LMPC_BARE_METAL AND CMAKE_SYSTEM_NAME STREQUAL "Linux")
  # Start-up helpers of the program (route file reader, route texts): files and heap allowed here.
  add_library(lmpc_ecu_support STATIC route_file_linux.cpp route_summary.cpp)
  target_link_libraries(lmpc_ecu_support PUBLIC lmpc_app lmpc_control PRIVATE lmpc_firmware_flags)
  target_include_directories(lmpc_ecu_support PUBLIC ${PROJECT_SOURCE_DIR}/firmware)

  add_executable(lmpc-ecu ecu_main.cpp)
  target_link_libraries(lmpc-ecu PRIVATE lmpc_app lmpc_ecu_support lmpc_hal_socketcan lmpc_firmware_flags)
  install(TARGETS lmpc-ecu RUNTIME DESTINATION bin)
endif()
