# Pure control math: header-only templates sized at compile time.
add_library(lmpc_control INTERFACE)
target_include_directories(lmpc_control INTERFACE ${PROJECT_SOURCE_DIR}/firmware)
target_link_libraries(lmpc_control INTERFACE Eigen3::Eigen)
target_compile_definitions(lmpc_control INTERFACE LMPC_SCALAR=${LMPC_SCALAR})
