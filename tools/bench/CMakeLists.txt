# Host benchmarks: every bench_*.cpp in this directory goes into one executable, lmpc_bench.
find_package(benchmark REQUIRED)
file(GLOB lmpc_bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
add_executable(lmpc_bench ${lmpc_bench_sources})
target_link_libraries(lmpc_bench PRIVATE lmpc_control lmpc_host_flags benchmark::benchmark benchmark::benchmark_main)
target_include_directories(lmpc_bench PRIVATE ${PROJECT_SOURCE_DIR})
