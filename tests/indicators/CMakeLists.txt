vibfuse_add_test(indicators_test
  SOURCES indicators_test.cpp workspace_test.cpp
  DEPS vibfuse::indicators
  LABELS indicators)
