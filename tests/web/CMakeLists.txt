# The HTTP server's routes as pure functions (no sockets).
vibfuse_add_test(web_routes_test
  SOURCES routes_test.cpp
  DEPS vibfuse::web prometheus-cpp::core nlohmann_json::nlohmann_json
  LABELS web)
# The real server on loopback: limits, timeouts, refusals, each answered and counted.
vibfuse_add_test(web_server_test
  SOURCES server_test.cpp
  DEPS vibfuse::web prometheus-cpp::core nlohmann_json::nlohmann_json Threads::Threads
  LABELS web)
# TLS on a self-signed certificate the test makes with the openssl CLI; curl as the client.
vibfuse_add_test(web_tls_test
  SOURCES tls_test.cpp
  DEPS vibfuse::web prometheus-cpp::core Threads::Threads
  LABELS web)
set_source_files_properties(tls_test.cpp PROPERTIES COMPILE_OPTIONS -Wno-null-dereference)
