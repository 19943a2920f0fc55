# GoogleTest for a cross build: Debian ships it for the build machine only, so build its
# sources (libgtest-dev's /usr/src/googletest) with the cross compiler and let the tests'
# find_package(GTest) resolve to these targets. Host builds never include this file.
set(LMPC_GTEST_SOURCE_DIR /usr/src/googletest CACHE PATH "GoogleTest sources to build for the target")
if(NOT EXISTS ${LMPC_GTEST_SOURCE_DIR}/CMakeLists.txt)
  message(FATAL_ERROR "cross tests need GoogleTest sources at ${LMPC_GTEST_SOURCE_DIR} (libgtest-dev)")
endif()

set(BUILD_GMOCK OFF CACHE BOOL "" FORCE)
set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
add_subdirectory(${LMPC_GTEST_SOURCE_DIR} ${CMAKE_BINARY_DIR}/_deps/googletest EXCLUDE_FROM_ALL SYSTEM)

# find_package() reads a config file in this directory before any module or search path.
file(WRITE ${CMAKE_FIND_PACKAGE_REDIRECTS_DIR}/gtest-config.cmake
  "# Targets GTest::gtest and GTest::gtest_main come from ${LMPC_GTEST_SOURCE_DIR}.\n")
file(WRITE ${CMAKE_FIND_PACKAGE_REDIRECTS_DIR}/gtest-config-version.cmake
  "set(PACKAGE_VERSION_COMPATIBLE TRUE)\nset(PACKAGE_VERSION_EXACT FALSE)\n")
