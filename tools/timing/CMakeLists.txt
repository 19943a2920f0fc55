# lmpc_timing: the SIL closed loops with the controller's pieces called one by one and timed
# (tools/timing-budget, docs/timing.md). Per-step instruction counts under callgrind when
# valgrind's client-request header is present.
include(CheckIncludeFileCXX)
check_include_file_cxx(valgrind/callgrind.h LMPC_HAVE_CALLGRIND_H)

add_executable(lmpc_timing main.cpp phase_loop.cpp stats.cpp)
target_link_libraries(lmpc_timing PRIVATE lmpc_silcore lmpc_simlib lmpc_app lmpc_host_flags)
target_include_directories(lmpc_timing PRIVATE ${PROJECT_SOURCE_DIR}/tools ${PROJECT_SOURCE_DIR}/firmware)
if(LMPC_HAVE_CALLGRIND_H)
  target_compile_definitions(lmpc_timing PRIVATE LMPC_HAVE_CALLGRIND=1)
endif()
