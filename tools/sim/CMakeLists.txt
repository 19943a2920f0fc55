include(${CMAKE_CURRENT_SOURCE_DIR}/plant.cmake)

add_library(lmpc_silcore STATIC paths.cpp runner.cpp controllers.cpp report.cpp suites.cpp)
target_include_directories(lmpc_silcore PUBLIC ${PROJECT_SOURCE_DIR}/tools)
target_link_libraries(lmpc_silcore PUBLIC lmpc_control lmpc_simlib PRIVATE lmpc_host_flags)

add_executable(lmpc_sim main.cpp)
target_link_libraries(lmpc_sim PRIVATE lmpc_silcore lmpc_host_flags)
