vibfuse_add_test(recorder_tests
  SOURCES recorder_test.cpp
  DEPS vibfuse::recorder prometheus-cpp::core
  LABELS recorder)
# The alarm -> event capture path across two publishers (monitoring and recorder).
vibfuse_add_test(alarm_capture_test
  SOURCES alarm_capture_test.cpp
  DEPS vibfuse::alarms vibfuse::recorder prometheus-cpp::core Threads::Threads
  LABELS recorder)
# The capture list and WAV download routes (pure functions over a temporary directory).
vibfuse_add_test(recorder_captures_test
  SOURCES captures_test.cpp
  DEPS vibfuse::recorder nlohmann_json::nlohmann_json
  LABELS recorder)
# Triggered captures (interval, state change, indicator change, request, alarm) and sidecars.
vibfuse_add_test(triggered_capture_test
  SOURCES triggered_capture_test.cpp
  DEPS vibfuse::recorder vibfuse::alarms nlohmann_json::nlohmann_json prometheus-cpp::core
  LABELS recorder)
# The recorder on a disk that fills up (a FileOps seam and RLIMIT_FSIZE) and its retention
# budgets at every write.
vibfuse_add_test(recorder_disk_full_test
  SOURCES disk_full_test.cpp
  DEPS vibfuse::recorder prometheus-cpp::core
  LABELS recorder)
