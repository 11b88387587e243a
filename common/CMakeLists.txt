# common/: the libraries every process shares. One library target per sub-folder.
add_subdirectory(util)
add_subdirectory(sim)
foreach(sub nn rl causal service)
  add_subdirectory(${sub})
endforeach()
