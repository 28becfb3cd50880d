vibfuse_add_test(indicators_test
  SOURCES indicators_test.cpp workspace_test.cpp shared_history_test.cpp
  DEPS vibfuse::indicators vibfuse::outputs
  LABELS indicators)
