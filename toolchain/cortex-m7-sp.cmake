# Bare-metal Cortex-M7 with the single-precision FPU only (FPv5-SP-D16); pair with LMPC_SCALAR=float.
set(LMPC_M7_FPU fpv5-sp-d16)
include(${CMAKE_CURRENT_LIST_DIR}/cortex-m7-common.cmake)
