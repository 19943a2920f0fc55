# Each module owns its CMakeLists.txt; a module appears once its directory has one.
foreach(module control protocol app)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
if(LMPC_BARE_METAL)
  add_subdirectory(m7)  # lmpc-m7.elf: startup, linker script, semihosting replay
endif()
