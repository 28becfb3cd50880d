#pragma once
// Helpers for the daemon's metrics registry (prometheus-cpp core). The registry is thread-safe,
// so publishers add their own families to it (PublisherContext::registry); the daemon's one HTTP
// server (vibfuse/web/server.hpp) serves it at /metrics.

#include <prometheus/counter.h>

namespace vibfuse::metrics {

/// Mirrors a monotonically growing count kept elsewhere (an atomic written by a hot thread) into
/// a prometheus Counter, which only supports increments. A smaller value (the source was rebuilt)
/// is ignored: Prometheus counters never go down.
inline void sync_counter(prometheus::Counter& c, double absolute) {
  const double now = c.Value();
  if (absolute > now) c.Increment(absolute - now);
}

}  // namespace vibfuse::metrics
