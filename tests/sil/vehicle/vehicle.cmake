# The vehicle suite (docs/vehicle.md): lmpc-ecu --rt in periodic mode against a vehicle of our
# own on vcan0 that knows only docs/lmpc.dbc. Label unit: the suite's model, geometry and gates
# without a bus. The CI subset (--cases ci --gate ci, a few minutes) joins the single vcan suite
# boot of tests/hal/vcan/vcan.cmake; the full sweep is the long run `tools/vehicle-suite`.
set(lmpc_vehicle_tests ${CMAKE_CURRENT_LIST_DIR})
add_test(NAME sil_vehicle_model COMMAND ${LMPC_SIL_PYTHON3} ${lmpc_vehicle_tests}/test_model.py)
set_tests_properties(sil_vehicle_model PROPERTIES LABELS unit TIMEOUT 60)

if(COMMAND lmpc_add_vcan_test AND TARGET lmpc-ecu)
  set(lmpc_vehicle_wrapper ${CMAKE_CURRENT_BINARY_DIR}/sil_vehicle_vcan_ci)
  file(GENERATE OUTPUT ${lmpc_vehicle_wrapper}
       CONTENT "#!/bin/sh\n# Generated from tests/sil/vehicle/vehicle.cmake; run by tests/hal/vcan/run-suite where vcan0 exists.\nexec /usr/bin/python3 ${lmpc_vehicle_tests}/suite.py --ecu $<TARGET_FILE:lmpc-ecu> --dbc ${PROJECT_SOURCE_DIR}/docs/lmpc.dbc --cases ci --gate ci --log-dir ${CMAKE_CURRENT_BINARY_DIR}/vehicle-ci\n"
       FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
  lmpc_add_vcan_test(SCRIPT ${lmpc_vehicle_wrapper})
endif()
