vibfuse_add_test(fusion_test
  SOURCES ${PROJECT_SOURCE_DIR}/tests/support/watchdog.cpp design_test.cpp stage1_test.cpp stage2_test.cpp channel_test.cpp
          longrun_test.cpp observation_test.cpp quartz_aided_test.cpp channel_input_test.cpp
  DEPS vibfuse::fusion Eigen3::Eigen
  LABELS fusion)
# Separate binary: it replaces the global operator new to count allocations.
vibfuse_add_test(fusion_alloc_test
  SOURCES ${PROJECT_SOURCE_DIR}/tests/support/watchdog.cpp alloc_test.cpp
  DEPS vibfuse::fusion
  LABELS fusion)
