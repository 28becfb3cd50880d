vibfuse_add_test(indicators_test
  SOURCES indicators_test.cpp workspace_test.cpp shared_history_test.cpp
    displacement_bfp_test.cpp
  DEPS vibfuse::indicators vibfuse::outputs Eigen3::Eigen
  LABELS indicators)
