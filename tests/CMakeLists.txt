find_package(GTest REQUIRED)
include(GoogleTest)

# lmpc_add_test(NAME name SOURCES ... [LIBS ...] [LABELS ...])
function(lmpc_add_test)
  cmake_parse_arguments(T "" "NAME" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${T_NAME} ${T_SOURCES})
  target_link_libraries(${T_NAME} PRIVATE ${T_LIBS} lmpc_host_flags GTest::gtest GTest::gtest_main)
  target_compile_definitions(${T_NAME} PRIVATE EIGEN_NO_MALLOC
    LMPC_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data"
    LMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  if(NOT T_LABELS)
    set(T_LABELS unit)
  endif()
  gtest_discover_tests(${T_NAME} PROPERTIES LABELS "${T_LABELS}" DISCOVERY_TIMEOUT 60)
endfunction()

# The single-precision build proves the control core on a float FPU: only its tests run there.
set(lmpc_test_modules control protocol hal app sil tools fuzz)
if(LMPC_SCALAR STREQUAL "float")
  set(lmpc_test_modules control)
endif()
foreach(module ${lmpc_test_modules})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
