# The HTTP server: its routes as pure functions (no sockets); the real server on loopback (limits,
# timeouts, refusals, each answered and counted); TLS on a self-signed certificate the test makes
# with the openssl CLI, curl as the client.
vibfuse_add_test(web_tests
  SOURCES routes_test.cpp server_test.cpp tls_test.cpp
  DEPS vibfuse::web prometheus-cpp::core nlohmann_json::nlohmann_json Threads::Threads
  LABELS web)
# Asio inlined through the TLS stream: GCC 12's -Wnull-dereference false positive.
target_compile_options(web_tests PRIVATE -Wno-null-dereference)
