# Bare-metal Cortex-M7 with the double-precision FPU (FPv5-D16), e.g. the MPS2-AN500 image.
set(LMPC_M7_FPU fpv5-d16)
include(${CMAKE_CURRENT_LIST_DIR}/cortex-m7-common.cmake)
