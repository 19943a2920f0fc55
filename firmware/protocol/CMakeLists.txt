# CAN codec for the frames in docs/lmpc.dbc: tables, generic encode/decode, E2E CRC and counter.
add_library(lmpc_protocol STATIC codec.cpp e2e.cpp messages.cpp)
target_include_directories(lmpc_protocol PUBLIC ${PROJECT_SOURCE_DIR}/firmware ${PROJECT_SOURCE_DIR})
target_link_libraries(lmpc_protocol PRIVATE lmpc_firmware_flags)
