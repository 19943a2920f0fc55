# Host-side tools: anything goes here (heap, threads, files), never linked into firmware.
foreach(module ${LMPC_TOOL_MODULES})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
