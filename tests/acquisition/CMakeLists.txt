# Acquisition tests. acquisition_stress is the multi-threaded transport test that
# tools/ci-tsan.sh also builds and runs under ThreadSanitizer.
if(NOT TARGET vibfuse::acquisition)
  return()
endif()
vibfuse_add_test(acquisition_tests
  SOURCES queue_test.cpp writer_test.cpp host_test.cpp plugin_metrics_test.cpp ${PROJECT_SOURCE_DIR}/tests/support/watchdog.cpp
  DEPS vibfuse::acquisition
  LABELS acquisition)
vibfuse_add_test(acquisition_stress
  SOURCES stress_test.cpp doorbell_test.cpp ${PROJECT_SOURCE_DIR}/tests/support/watchdog.cpp
  DEPS vibfuse::acquisition
  LABELS acquisition tsan)
if(TARGET vibfuse::source_simulated)
  vibfuse_add_test(acquisition_simulated_tests
    SOURCES simulated_test.cpp ${PROJECT_SOURCE_DIR}/tests/support/watchdog.cpp
    DEPS vibfuse::source_simulated vibfuse::scenarios
    LABELS acquisition)
endif()
if(TARGET acquisition_simulated_tests)
  # The settings tables in docs/acquisition.md are checked against the schemas.
  target_compile_definitions(acquisition_simulated_tests
    PRIVATE VIBFUSE_DOCS_DIR="${PROJECT_SOURCE_DIR}/docs")
endif()
if(TARGET vibfuse::metrics AND TARGET vibfuse::source_modbus AND TARGET vibfuse::source_can)
  # The exporter of the plugin-metrics hook (outputs/metrics), linted with the real plugins'
  # declarations.
  vibfuse_add_test(acquisition_metrics_tests
    SOURCES metrics_export_test.cpp ${PROJECT_SOURCE_DIR}/tests/support/watchdog.cpp
    DEPS vibfuse::acquisition vibfuse::metrics vibfuse::source_modbus vibfuse::source_can
    LABELS acquisition)
endif()
