# Alarms: state machines and sensor-health checks (pure), the Alertmanager webhook sender (own
# thread, Boost.Beast) and the "monitoring" publisher that runs indicators and alarms together.
vibfuse_add_library(alarms
  SOURCES src/state_machine.cpp src/settings.cpp src/monitor.cpp src/webhook.cpp src/publisher.cpp
    src/operating_state.cpp src/baseline.cpp src/monitor_states.cpp src/baseline_store.cpp
    src/states_support.cpp src/capture_triggers.cpp src/spectral.cpp
  PUBLIC_DEPS vibfuse::indicators vibfuse::outputs Boost::boost Threads::Threads
  PRIVATE_DEPS spdlog::spdlog prometheus-cpp::core nlohmann_json::nlohmann_json)
