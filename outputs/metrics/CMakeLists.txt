# vibfuse::metrics: the one exporter of declared series (metrics::SeriesTable, vibfuse::series)
# into the prometheus-cpp registry, and the counter helper. The registry is served by the daemon's
# HTTP server (vibfuse::web, prometheus-cpp core's TextSerializer).
vibfuse_add_library(metrics
  SOURCES src/series_exporter.cpp
  PUBLIC_DEPS prometheus-cpp::core vibfuse::series
  PRIVATE_DEPS spdlog::spdlog)
