# One binary for the recorder: files, rotation and retention; the alarm -> event capture path
# across two publishers (monitoring and recorder); the capture list and WAV download routes;
# triggered captures (interval, state change, indicator change, request, alarm) and sidecars;
# a disk that fills up (a FileOps seam and RLIMIT_FSIZE, per test process: ctest runs each test
# alone) and the retention budgets at every write.
vibfuse_add_test(recorder_tests
  SOURCES recorder_test.cpp alarm_capture_test.cpp captures_test.cpp triggered_capture_test.cpp
    disk_full_test.cpp
  DEPS vibfuse::recorder vibfuse::alarms nlohmann_json::nlohmann_json prometheus-cpp::core
    Threads::Threads
  LABELS recorder)
