# vibfuse-microbench: Google Benchmark micro-benchmarks of the fusion core and of one channel's
# monitoring.
add_executable(vibfuse-microbench fusion_bench.cpp monitor_bench.cpp)
target_link_libraries(vibfuse-microbench PRIVATE vibfuse::fusion vibfuse::alarms vibfuse::scenarios
                      benchmark::benchmark vibfuse::warnings)
set_target_properties(vibfuse-microbench PROPERTIES RUNTIME_OUTPUT_DIRECTORY
                                                    ${CMAKE_BINARY_DIR}/bin)

# vibfuse-microbench also times order tracking (16 channels at 25.6 kHz, docs/orders.md).
if(TARGET vibfuse::orders)
  target_sources(vibfuse-microbench PRIVATE orders_bench.cpp)
  target_link_libraries(vibfuse-microbench PRIVATE vibfuse::orders)
endif()
