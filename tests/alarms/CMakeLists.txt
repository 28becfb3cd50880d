vibfuse_add_test(alarms_test
  SOURCES alarms_test.cpp
  DEPS vibfuse::alarms
  LABELS alarms)
vibfuse_add_test(webhook_test
  SOURCES webhook_test.cpp
  DEPS vibfuse::alarms Boost::boost Threads::Threads
  LABELS alarms)
vibfuse_add_test(monitoring_publisher_test
  SOURCES publisher_test.cpp
  DEPS vibfuse::alarms prometheus-cpp::core Boost::boost Threads::Threads
  LABELS alarms)
vibfuse_add_test(alarm_threshold_metrics_test
  SOURCES threshold_metrics_test.cpp
  DEPS vibfuse::alarms prometheus-cpp::core Threads::Threads
  LABELS alarms)
# The monitoring publisher and the HTTP server on their own threads, talking through the event bus.
vibfuse_add_test(alarm_ack_e2e_test
  SOURCES ack_e2e_test.cpp
  DEPS vibfuse::alarms vibfuse::web prometheus-cpp::core Boost::boost Threads::Threads
  LABELS alarms)
# Operating states, learned baselines (the mine-loads scenario through the monitor), persistence.
vibfuse_add_test(alarm_states_test
  SOURCES states_test.cpp
  DEPS vibfuse::alarms vibfuse::scenarios
  LABELS alarms)
vibfuse_add_test(alarm_states_support_test
  SOURCES states_support_test.cpp
  DEPS vibfuse::alarms prometheus-cpp::core Boost::boost Threads::Threads
  LABELS alarms)
vibfuse_add_test(alarm_spectral_test
  SOURCES spectral_test.cpp
  DEPS vibfuse::alarms
  LABELS alarms)
# The monitoring publisher on its thread with states, baselines, capture requests and relearn.
vibfuse_add_test(monitoring_publisher_states_test
  SOURCES publisher_states_test.cpp
  DEPS vibfuse::alarms prometheus-cpp::core Boost::boost Threads::Threads
  LABELS alarms)
# Separate binary: it replaces the global operator new to count the monitors' live heap bytes.
vibfuse_add_test(monitoring_footprint_test
  SOURCES footprint_test.cpp
  DEPS vibfuse::alarms prometheus-cpp::core Threads::Threads
  LABELS alarms)
# Indicator families in base units (docs/metrics.md, "Indicator families") and their inverse.
vibfuse_add_test(indicator_series_test
  SOURCES indicator_series_test.cpp
  DEPS vibfuse::alarms prometheus-cpp::core
  LABELS alarms)
