# Host-side tools: anything goes here (heap, threads, files), never linked into firmware.
foreach(module sim bench qpgen timing params)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
