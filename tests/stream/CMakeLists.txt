vibfuse_add_test(stream_tests
  SOURCES protocol_test.cpp server_test.cpp live_test.cpp
  DEPS vibfuse::stream vibfuse::web prometheus-cpp::core Threads::Threads
  LABELS stream)
# The tap test runs the real vibfuse-tap binary as a peer.
add_dependencies(stream_tests vibfuse-tap)
target_compile_definitions(stream_tests PRIVATE
  VIBFUSE_TAP_PATH="$<TARGET_FILE:vibfuse-tap>")
# GCC 12's -Wnull-dereference false positive inside inlined Boost.Asio (see outputs/stream).
set_source_files_properties(live_test.cpp PROPERTIES COMPILE_OPTIONS -Wno-null-dereference)
