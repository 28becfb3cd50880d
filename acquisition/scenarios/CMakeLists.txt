# The scenario generator: pure computation, no I/O; used by the simulated source plugin, the
# paper/response benches and the tests.
vibfuse_add_library(scenarios
  SOURCES src/scenario.cpp src/mine_loads.cpp
  PUBLIC_DEPS vibfuse::config)

# The evaluation library needs the fusion core (added before acquisition in the root CMakeLists).
if(TARGET vibfuse::fusion)
  add_subdirectory(eval)
endif()
