# soak subcommand: the daemon pipeline (daemon.cmake links vibfuse::engine) and the scenario's
# drift model.
if(TARGET vibfuse::engine)
  target_link_libraries(vibfuse-bench PRIVATE vibfuse::scenarios)
endif()
