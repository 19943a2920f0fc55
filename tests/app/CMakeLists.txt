# One test executable per test_*.cpp file in this directory.
# test_route_file links the ECU program's start-up library (the file reader); test_bus_sil* link
# the SIL plant and in-process runner of tools/sim and carry the `sil` label.
file(GLOB lmpc_app_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${lmpc_app_tests})
  get_filename_component(name ${src} NAME_WE)
  if(name MATCHES "^test_route_file")
    if(TARGET lmpc_ecu_support)
      lmpc_add_test(NAME app_${name} SOURCES ${src} LIBS lmpc_app lmpc_ecu_support)
    endif()
  elseif(name MATCHES "^test_bus_sil")
    # lmpc_silcore comes from tools/, configured after tests/: decide by the same condition.
    if(LMPC_BUILD_TOOLS AND NOT CMAKE_CROSSCOMPILING)
      include(${PROJECT_SOURCE_DIR}/tools/sim/plant.cmake)
      lmpc_add_test(NAME app_${name} SOURCES ${src} LIBS lmpc_app lmpc_silcore lmpc_simlib LABELS sil)
    endif()
  else()
    lmpc_add_test(NAME app_${name} SOURCES ${src} LIBS lmpc_app)
  endif()
endforeach()

# A subset of the mutation run of the safety layer and the transmit gate (tools/mutate-safety,
# docs/safety.md): every 16th mutant, built from the tests' own compile commands. The full run
# (all mutants) is a long run: tools/mutate-safety.
if(NOT CMAKE_CROSSCOMPILING AND TARGET app_test_safety_limits AND TARGET app_test_transmit_gate)
  find_package(Python3 COMPONENTS Interpreter)
  if(Python3_FOUND)
    add_test(NAME app_mutation_subset
      COMMAND Python3::Interpreter ${PROJECT_SOURCE_DIR}/tools/mutate-safety --build ${PROJECT_BINARY_DIR} --every 16)
    set_tests_properties(app_mutation_subset PROPERTIES LABELS mutation TIMEOUT 900)
  endif()
endif()
