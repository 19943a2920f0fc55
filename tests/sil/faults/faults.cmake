# tools/sil --suite faults: the firmware loop behind the loopback bus under injected faults
# (tools/sim/faults.*); every reaction against the expected one, no command-limit violation.
add_test(NAME sil_faults
         COMMAND ${LMPC_SIL_PYTHON3} ${CMAKE_CURRENT_LIST_DIR}/check_faults.py --sim $<TARGET_FILE:lmpc_sim>)
set_tests_properties(sil_faults PROPERTIES LABELS sil TIMEOUT 300)
