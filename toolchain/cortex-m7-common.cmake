# Shared part of the bare-metal Cortex-M7 toolchain files: arm-none-eabi GCC with newlib-nano.
# The including file sets LMPC_M7_FPU (fpv5-d16 or fpv5-sp-d16) first.
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)

set(CMAKE_C_COMPILER arm-none-eabi-gcc)
set(CMAKE_CXX_COMPILER arm-none-eabi-g++)
set(CMAKE_ASM_COMPILER arm-none-eabi-gcc)
set(CMAKE_AR arm-none-eabi-ar)
set(CMAKE_RANLIB arm-none-eabi-ranlib)
set(CMAKE_OBJCOPY arm-none-eabi-objcopy)
set(CMAKE_SIZE arm-none-eabi-size)
set(CMAKE_NM arm-none-eabi-nm)

# No OS to run a test executable on: configure checks only compile and archive.
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)

set(LMPC_M7_ARCH "-mcpu=cortex-m7 -mfpu=${LMPC_M7_FPU} -mfloat-abi=hard -mthumb")
set(CMAKE_C_FLAGS_INIT "${LMPC_M7_ARCH} -ffunction-sections -fdata-sections")
set(CMAKE_CXX_FLAGS_INIT
    "${LMPC_M7_ARCH} -ffunction-sections -fdata-sections -fno-exceptions -fno-rtti -fno-threadsafe-statics")
set(CMAKE_ASM_FLAGS_INIT "${LMPC_M7_ARCH}")
set(CMAKE_EXE_LINKER_FLAGS_INIT "${LMPC_M7_ARCH} --specs=nano.specs -Wl,--gc-sections")

# Only the toolchain's own newlib sysroot for libraries and headers; Eigen's CMake package
# is header-only and architecture-independent, so packages may come from /usr as well.
set(CMAKE_FIND_ROOT_PATH /usr/lib/arm-none-eabi)
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE BOTH)
