# libFuzzer targets (docs/faults.md). Built only by clang; tools/fuzz configures build/fuzz with
# clang, instruments the libraries with -fsanitize=fuzzer-no-link and runs each target for a
# bounded time on a seed corpus generated at run time by fuzz_make_seeds.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang" OR CMAKE_CROSSCOMPILING OR LMPC_BARE_METAL)
  return()
endif()

include(${PROJECT_SOURCE_DIR}/tools/sim/plant.cmake)  # lmpc_simlib, for the seed generator

set(lmpc_fuzz_flags -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g)

function(lmpc_add_fuzzer name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${ARGN} lmpc_host_flags)
  target_compile_options(${name} PRIVATE ${lmpc_fuzz_flags})
  target_link_options(${name} PRIVATE ${lmpc_fuzz_flags})
endfunction()

lmpc_add_fuzzer(fuzz_frame_decode lmpc_protocol)
lmpc_add_fuzzer(fuzz_control_loop lmpc_app)
lmpc_add_fuzzer(fuzz_path_csv lmpc_ecu_support)
lmpc_add_fuzzer(fuzz_lmpc_step lmpc_control)

# Seed corpus from a short closed-loop SIL run (plant, sensors, drift, the loop itself).
add_executable(fuzz_make_seeds make_seeds.cpp)
target_link_libraries(fuzz_make_seeds PRIVATE lmpc_app lmpc_simlib lmpc_host_flags)
