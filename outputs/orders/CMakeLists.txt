# Order tracking: the pure computation (tacho decoding, computed order tracking, run-up /
# coast-down capture; no threads, no I/O) as vibfuse::orders. The daemon's fusion thread runs the
# tacho decoder; the `orders` publisher runs the rest (docs/orders.md).
vibfuse_add_library(orders
  SOURCES src/tacho.cpp src/tracker.cpp src/transient.cpp
  PUBLIC_DEPS vibfuse::config nlohmann_json::nlohmann_json
  PRIVATE_DEPS Eigen3::Eigen)
# PulseCounter (the DAQ pulse-counter format) is a header of the acquisition layer.
target_include_directories(vibfuse_orders PUBLIC ${PROJECT_SOURCE_DIR}/acquisition/include)
target_compile_options(vibfuse_orders PRIVATE ${VIBFUSE_HOT_OPT})
vibfuse_add_library(orders_publisher
  SOURCES src/publisher.cpp
  PUBLIC_DEPS vibfuse::orders vibfuse::outputs Threads::Threads
  PRIVATE_DEPS prometheus-cpp::core spdlog::spdlog nlohmann_json::nlohmann_json)
