// The standard series every source plugin declares the same way (source.hpp); the table itself
// is metrics::SeriesTable (vibfuse/metrics/series.hpp).

#include "vibfuse/acquisition/source.hpp"

namespace vibfuse::acquisition {

MetricCell& declare_connection_state(SourceMetrics& m, MetricLabels labels) {
  return m.state_set("vibfuse_source_connection_state",
                     "Connection state of the source's device, socket or file; the current state "
                     "reads 1.",
                     std::move(labels), {"disconnected", "connecting", "connected"},
                     static_cast<std::size_t>(ConnectionState::disconnected));
}

BehindSeries declare_behind(SourceMetrics& m, const MetricLabels& labels) {
  return BehindSeries{
      m.gauge("vibfuse_source_behind_nominal_rate",
              "1 while the last rate-check window delivered less than the nominal rate allows.",
              labels),
      m.counter("vibfuse_source_behind_nominal_rate_windows_total",
                "Rate-check windows in which the input fell behind the nominal rate.", labels)};
}

}  // namespace vibfuse::acquisition
