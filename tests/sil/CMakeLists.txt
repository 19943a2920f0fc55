# SIL tests: the closed loop in-process, judged against the issue's figures. Label `sil`.
if(NOT TARGET lmpc_sim)
  return()
endif()
find_program(LMPC_SIL_PYTHON3 NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT LMPC_SIL_PYTHON3)
  set(LMPC_SIL_PYTHON3 python3)
endif()
set(check ${CMAKE_CURRENT_SOURCE_DIR}/check_sil.py)

# Closed-loop QPs of every scenario, checked by KKT residuals and against cvxopt.
set(qp_dump ${CMAKE_CURRENT_BINARY_DIR}/closed_loop_qps.jsonl)
add_test(NAME sil_qp_dump COMMAND lmpc_sim --suite qp --json --dump-qp ${qp_dump})
add_test(NAME sil_qp_certificate
         COMMAND ${LMPC_SIL_PYTHON3} ${PROJECT_SOURCE_DIR}/tools/qp_check.py ${qp_dump} --min-count 1000)
set_tests_properties(sil_qp_dump PROPERTIES LABELS sil FIXTURES_SETUP sil_qps)
set_tests_properties(sil_qp_certificate PROPERTIES LABELS sil FIXTURES_REQUIRED sil_qps TIMEOUT 900)
# The form the solver works on: conditioned for single precision (docs/qp.md "Input form").
add_test(NAME sil_qp_conditioning
         COMMAND ${LMPC_SIL_PYTHON3} ${PROJECT_SOURCE_DIR}/tools/qp_conditioning.py ${qp_dump} --max-cond 2e6)
set_tests_properties(sil_qp_conditioning PROPERTIES LABELS sil FIXTURES_REQUIRED sil_qps TIMEOUT 300)

foreach(suite core paper noise drifts odolies)
  add_test(NAME sil_${suite} COMMAND ${LMPC_SIL_PYTHON3} ${check} --sim $<TARGET_FILE:lmpc_sim> --suite ${suite})
  set_tests_properties(sil_${suite} PROPERTIES LABELS sil TIMEOUT 900)
endforeach()

# A misaligned steering (issue 14, item 4): identified and removed, docs/deviations.md.
add_test(NAME sil_steer_offset COMMAND ${LMPC_SIL_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/check_offset.py
         --sim $<TARGET_FILE:lmpc_sim>)
set_tests_properties(sil_steer_offset PROPERTIES LABELS sil TIMEOUT 900)

# Real-shaped routes against the road (docs/routes.md): 3 noise seeds per circuit here; the
# full 20 seeds are the documented run (tools/make-results, docs/results.md).
add_test(NAME sil_routes COMMAND ${LMPC_SIL_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/check_routes.py
         --sim $<TARGET_FILE:lmpc_sim> --ecu $<TARGET_FILE:lmpc-ecu> --seeds 3)
set_tests_properties(sil_routes PROPERTIES LABELS sil TIMEOUT 1200)

# The handling envelope (docs/results.md "Envelope"): 2 noise seeds per case here, judged on the
# part the supervisor meets today (--gate met); the full 10-seed table with every open cell is
# the documented run (tools/make-results).
add_test(NAME sil_envelope COMMAND ${LMPC_SIL_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/check_envelope.py
         --sim $<TARGET_FILE:lmpc_sim> --seeds 2 --gate met)
set_tests_properties(sil_envelope PROPERTIES LABELS sil TIMEOUT 1200)

# Speed changes (docs/results.md "Speed changes"): from rest and 30->50, 30->60, 50->30 km/h on an
# arc and a lane change, speed loops lagging 0.4 and 0.8 s, 1 noise seed here (the suite's 3 are
# the documented run), and one case over the loopback bus equal to the in-process run.
add_test(NAME sil_speed COMMAND ${LMPC_SIL_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/check_speed.py
         --sim $<TARGET_FILE:lmpc_sim> --seeds 1)
set_tests_properties(sil_speed PROPERTIES LABELS sil TIMEOUT 600)

# SIL over CAN: loopback equality (sil) and the vcan0 checks (vcan suite).
include(${CMAKE_CURRENT_SOURCE_DIR}/bus/bus.cmake)

# Fault injection over the loopback bus (tools/sil --suite faults).
include(${CMAKE_CURRENT_SOURCE_DIR}/faults/faults.cmake)

# A vehicle of our own on vcan0 against lmpc-ecu --rt (docs/vehicle.md): model tests (unit), the
# CI subset in the vcan suite boot.
include(${CMAKE_CURRENT_SOURCE_DIR}/vehicle/vehicle.cmake)
