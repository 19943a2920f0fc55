# Linux ECU on a 64-bit Arm application core (Debian's g++-aarch64-linux-gnu).
# Test binaries run on an x86-64 build machine through qemu-user-static.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)

set(LMPC_TRIPLE aarch64-linux-gnu)
set(CMAKE_C_COMPILER ${LMPC_TRIPLE}-gcc)
set(CMAKE_CXX_COMPILER ${LMPC_TRIPLE}-g++)

set(LMPC_AARCH64_ROOT /usr/${LMPC_TRIPLE})
set(CMAKE_FIND_ROOT_PATH ${LMPC_AARCH64_ROOT})
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
# Debian's cross gcc finds its own headers and libraries there without --sysroot; CMake
# searches it for libraries and headers only. Eigen's CMake package is header-only and
# architecture-independent, so packages may also come from the build machine's /usr.
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE BOTH)

set(CMAKE_CROSSCOMPILING_EMULATOR qemu-aarch64-static -L ${LMPC_AARCH64_ROOT})
