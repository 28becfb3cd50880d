# mqtt-fleet subcommand: N simulated gateways' uplinks (the real mqtt publisher each) into a
# local mosquitto broker.
if(TARGET vibfuse::mqtt)
  target_link_libraries(vibfuse-bench PRIVATE vibfuse::mqtt vibfuse::recorder prometheus-cpp::core
                        PkgConfig::MOSQUITTO)
  target_compile_definitions(vibfuse-bench PRIVATE VIBFUSE_BENCH_HAVE_MQTT=1)
endif()
