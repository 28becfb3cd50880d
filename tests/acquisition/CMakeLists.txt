# Acquisition tests. acquisition_stress is the multi-threaded transport test that
# tools/ci-tsan.sh also builds and runs under ThreadSanitizer.
if(NOT TARGET vibfuse::acquisition)
  return()
endif()
vibfuse_add_test(acquisition_tests
  SOURCES test_queue.cpp test_writer.cpp test_host.cpp test_plugin_metrics.cpp ${PROJECT_SOURCE_DIR}/tests/support/watchdog.cpp
  DEPS vibfuse::acquisition
  LABELS acquisition)
vibfuse_add_test(acquisition_stress
  SOURCES test_stress.cpp test_doorbell.cpp ${PROJECT_SOURCE_DIR}/tests/support/watchdog.cpp
  DEPS vibfuse::acquisition
  LABELS acquisition tsan)
if(TARGET vibfuse::source_simulated)
  vibfuse_add_test(acquisition_simulated_tests
    SOURCES test_simulated.cpp ${PROJECT_SOURCE_DIR}/tests/support/watchdog.cpp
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
    SOURCES test_metrics_export.cpp ${PROJECT_SOURCE_DIR}/tests/support/watchdog.cpp
    DEPS vibfuse::acquisition vibfuse::metrics vibfuse::source_modbus vibfuse::source_can
    LABELS acquisition)
endif()
