vibfuse_add_test(config_schema_test SOURCES schema_test.cpp load_test.cpp DEPS vibfuse::config LABELS unit)
