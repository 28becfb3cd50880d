find_program(VIBFUSE_SYSTEM_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT VIBFUSE_SYSTEM_PYTHON)
  set(VIBFUSE_SYSTEM_PYTHON python3)
endif()
vibfuse_add_test(can_decoder_test SOURCES decoder_test.cpp candump_test.cpp regression_test.cpp
  pulse_counter_test.cpp
  ${PROJECT_SOURCE_DIR}/tests/fuzz/fuzz_can_frame.cpp ${PROJECT_SOURCE_DIR}/tests/fuzz/fuzz_candump.cpp
  DEPS vibfuse::can_core vibfuse::orders LABELS can)
target_compile_definitions(can_decoder_test PRIVATE
  VIBFUSE_SYSTEM_PYTHON="${VIBFUSE_SYSTEM_PYTHON}"
  VIBFUSE_CAN_TEST_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
  VIBFUSE_FUZZ_CORPUS_DIR="${PROJECT_SOURCE_DIR}/tests/fuzz/corpus")
if(TARGET vibfuse::source_can)
  vibfuse_add_test(can_source_test SOURCES source_test.cpp DEPS vibfuse::source_can LABELS can)
  target_compile_definitions(can_source_test PRIVATE VIBFUSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()
