# lmpc-m7.elf: bare-metal Cortex-M7 image for the MPS2-AN500 (QEMU mps2-an500). Only with
# LMPC_BARE_METAL and the toolchain/cortex-m7*.cmake files.
include(${CMAKE_CURRENT_LIST_DIR}/sources.cmake)

set(LMPC_M7_LINKER_SCRIPT ${CMAKE_CURRENT_SOURCE_DIR}/mps2_an500.ld)

add_executable(lmpc-m7 main.cpp startup.cpp syscalls.cpp semihosting.cpp ${LMPC_REPLAY_SOURCES})
set_target_properties(lmpc-m7 PROPERTIES SUFFIX .elf LINK_DEPENDS ${LMPC_M7_LINKER_SCRIPT})
target_include_directories(lmpc-m7 PRIVATE ${PROJECT_SOURCE_DIR}/firmware ${PROJECT_SOURCE_DIR})
target_link_libraries(lmpc-m7 PRIVATE lmpc_control lmpc_hal lmpc_firmware_flags)
# The loop replay (docs/targets.md, "Loop replay"): LMPC_M7_LOOP_DIR holds the candump log of an
# lmpc-ecu --lockstep run and the header made from it (tools/replay/loop-data writes both).
set(LMPC_M7_LOOP_DIR "" CACHE PATH "directory with ecu-lockstep.candump and loop_log.hpp (tools/replay/loop-data)")
if(LMPC_M7_LOOP_DIR)
  foreach(f ecu-lockstep.candump loop_log.hpp)
    if(NOT EXISTS ${LMPC_M7_LOOP_DIR}/${f})
      message(FATAL_ERROR "LMPC_M7_LOOP_DIR=${LMPC_M7_LOOP_DIR} has no ${f}: run tools/replay/loop-data ${LMPC_M7_LOOP_DIR}")
    endif()
  endforeach()
  target_sources(lmpc-m7 PRIVATE loop_replay.cpp)
  target_include_directories(lmpc-m7 PRIVATE ${LMPC_M7_LOOP_DIR})
  target_link_libraries(lmpc-m7 PRIVATE lmpc_app)
  target_compile_definitions(lmpc-m7 PRIVATE LMPC_M7_LOOP=1)
  set_property(SOURCE loop_replay.cpp main.cpp APPEND PROPERTY OBJECT_DEPENDS ${LMPC_M7_LOOP_DIR}/loop_log.hpp)
else()
  message(STATUS "lmpc-m7.elf without the loop replay (LMPC_M7_LOOP_DIR not set; tools/replay/loop-data)")
  target_compile_definitions(lmpc-m7 PRIVATE LMPC_M7_LOOP=0)
endif()
# Stack frames per function (.su files next to the objects) for tools/memcheck.
target_compile_options(lmpc-m7 PRIVATE -fstack-usage)
target_link_options(lmpc-m7 PRIVATE
  -nostartfiles -T${LMPC_M7_LINKER_SCRIPT}
  -Wl,-Map=$<TARGET_FILE_DIR:lmpc-m7>/lmpc-m7.map -Wl,--print-memory-usage)

# The image as a CTest test (ctest --preset cortex-m7): QEMU's AN500 model with semihosting.
find_program(LMPC_QEMU_SYSTEM_ARM qemu-system-arm)
if(LMPC_QEMU_SYSTEM_ARM)
  enable_testing()
  add_test(NAME m7_replay
    COMMAND ${LMPC_QEMU_SYSTEM_ARM} -M mps2-an500 -cpu cortex-m7 -nographic -monitor none -serial none
      -semihosting-config enable=on,target=native -kernel $<TARGET_FILE:lmpc-m7>)
  set_tests_properties(m7_replay PROPERTIES LABELS target TIMEOUT 120
    PASS_REGULAR_EXPRESSION "# can selftest ok.*# done steps=[0-9]+ ")
endif()

# The loop replay against lmpc-ecu's frames in the log, read by tools/replay/check_loop.py on its
# own (not through the header the image was built from). m7_loop_planted: the same check with one
# SteerAngleCmd of the log 4 raw units off must fail.
if(LMPC_QEMU_SYSTEM_ARM AND LMPC_M7_LOOP_DIR)
  find_program(LMPC_PYTHON3 python3 REQUIRED)
  foreach(t m7_loop_replay m7_loop_planted)
    set(plant)
    if(t STREQUAL "m7_loop_planted")
      set(plant --plant 100)
    endif()
    add_test(NAME ${t}
      COMMAND ${LMPC_PYTHON3} ${PROJECT_SOURCE_DIR}/tools/replay/check_loop.py ${LMPC_M7_LOOP_DIR}/ecu-lockstep.candump
              --elf $<TARGET_FILE:lmpc-m7> --qemu ${LMPC_QEMU_SYSTEM_ARM} ${plant})
    set_tests_properties(${t} PROPERTIES LABELS "target;cross" TIMEOUT 300)
  endforeach()
  # Fails for that reason only: the planted step named, the verdict DIFFERENT.
  set_tests_properties(m7_loop_planted PROPERTIES PASS_REGULAR_EXPRESSION "FAIL step 100: 200#.*check_loop: DIFFERENT")
endif()
