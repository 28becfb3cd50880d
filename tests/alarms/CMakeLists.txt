# One binary for the alarm and monitoring tests (one unity translation unit, tests/CMakeLists.txt):
# the alarm state machine, webhooks, the monitoring publisher with its HTTP acks (the publisher
# and the server on their own threads, talking through the event bus), operating states and
# learned baselines (the mine-loads scenario through the monitor) with persistence, spectral
# alarms, threshold metrics and the indicator families in base units (docs/metrics.md).
vibfuse_add_test(alarms_tests
  SOURCES alarms_test.cpp webhook_test.cpp publisher_test.cpp threshold_metrics_test.cpp
    ack_e2e_test.cpp states_test.cpp states_support_test.cpp spectral_test.cpp
    publisher_states_test.cpp indicator_series_test.cpp
  DEPS vibfuse::alarms vibfuse::web vibfuse::scenarios prometheus-cpp::core Boost::boost
    Threads::Threads
  LABELS alarms)
# Separate binary: it replaces the global operator new to count the monitors' live heap bytes.
vibfuse_add_test(monitoring_footprint_test
  SOURCES footprint_test.cpp
  DEPS vibfuse::alarms prometheus-cpp::core Threads::Threads
  LABELS alarms)
