# vibfuse::metrics: the exporter of source plugins' declared series (acquisition's SourceMetrics
# tables) and the counter helper. The registry is served by the daemon's HTTP server
# (vibfuse::web, prometheus-cpp core's TextSerializer).
vibfuse_add_library(metrics
  SOURCES src/source_metrics.cpp
  PUBLIC_DEPS prometheus-cpp::core vibfuse::acquisition
  PRIVATE_DEPS spdlog::spdlog)
