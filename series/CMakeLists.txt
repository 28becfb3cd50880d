# vibfuse::series: the declared-series table (metrics::SeriesTable) through which every component
# (source plugins, source hosts, stream queues, channels, publisher hosts) declares its metrics.
# It knows nothing of Prometheus and depends on nothing, so acquisition and the daemon both use it;
# outputs/metrics (vibfuse::metrics) exports the tables into the prometheus-cpp registry.
vibfuse_add_library(series
  SOURCES src/series.cpp)
