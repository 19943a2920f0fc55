# SIL over CAN (tools/sil --bus): the bus run must equal the in-process run with the CAN codec's
# rounding (--quantize can), and its candump log must decode against docs/lmpc.dbc.
# Label sil: the firmware loop in-process behind the loopback bus, no VM needed. The vcan0 checks
# (lmpc-ecu as a process, can-utils and python3-can clients, outages, replay) join the single
# vcan suite boot of tests/hal/vcan/vcan.cmake.
set(lmpc_bus_tests ${CMAKE_CURRENT_LIST_DIR})
add_test(NAME sil_bus_loopback_equality
         COMMAND ${LMPC_SIL_PYTHON3} ${lmpc_bus_tests}/compare_runs.py --sim $<TARGET_FILE:lmpc_sim> --suite paper
                 --bus loopback --candump ${CMAKE_CURRENT_BINARY_DIR}/sil-paper-loopback.candump
                 --dbc ${PROJECT_SOURCE_DIR}/docs/lmpc.dbc)
set_tests_properties(sil_bus_loopback_equality PROPERTIES LABELS sil TIMEOUT 300)

if(COMMAND lmpc_add_vcan_test AND TARGET lmpc-ecu)
  set(lmpc_bus_wrapper ${CMAKE_CURRENT_BINARY_DIR}/sil_bus_vcan_checks)
  file(GENERATE OUTPUT ${lmpc_bus_wrapper}
       CONTENT "#!/bin/sh\n# Generated from tests/sil/bus/bus.cmake; run by tests/hal/vcan/run-suite where vcan0 exists.\nexec /usr/bin/python3 ${lmpc_bus_tests}/vcan_clients.py --ecu $<TARGET_FILE:lmpc-ecu> --sim $<TARGET_FILE:lmpc_sim> --dbc ${PROJECT_SOURCE_DIR}/docs/lmpc.dbc --log-dir ${CMAKE_CURRENT_BINARY_DIR}\n"
       FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
  lmpc_add_vcan_test(SCRIPT ${lmpc_bus_wrapper})
endif()

# The default in-process run is the firmware loop over the loopback bus: JSON, per-step CSV and
# candump log of both equal to the letter (wall time left out).
add_test(NAME sil_default_is_loop
         COMMAND ${LMPC_SIL_PYTHON3} ${lmpc_bus_tests}/default_is_loop.py --sim $<TARGET_FILE:lmpc_sim>)
set_tests_properties(sil_default_is_loop PROPERTIES LABELS sil TIMEOUT 300)
