# common/: the libraries every process shares. One library target per sub-folder.
add_subdirectory(util)
add_subdirectory(sim)
foreach(sub nn rl causal service)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt)
    add_subdirectory(${sub})
  endif()
endforeach()
