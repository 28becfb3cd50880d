# The shared sample history (outputs/include/vibfuse/outputs/history.hpp).
vibfuse_add_test(history_test
  SOURCES history_test.cpp history_bfp_test.cpp
  DEPS vibfuse::outputs Threads::Threads
  LABELS outputs)
