if(TARGET vibfuse::engine)
  target_link_libraries(vibfuse-bench PRIVATE vibfuse::engine)
  target_compile_definitions(vibfuse-bench PRIVATE VIBFUSE_BENCH_HAVE_ENGINE=1)
endif()
# The emulated live-view clients (live_clients.hpp) inline Boost.Asio: GCC 12's
# -Wnull-dereference false positive there, as in outputs/stream.
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/commands/daemon.cpp PROPERTIES
                            COMPILE_OPTIONS -Wno-null-dereference)
