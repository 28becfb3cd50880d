#pragma once
// The one exporter of the daemon's declared series (docs/metrics.md, "How a component declares
// its series"): every SeriesTable bound here (source plugins', source hosts', stream queues',
// channels', publisher hosts') is mirrored into the prometheus-cpp registry on the daemon's
// controlling thread. The declaring components never see prometheus-cpp: they write atomics or
// cells, and update() picks up newly declared series and copies the values.

#include <prometheus/counter.h>
#include <prometheus/family.h>
#include <prometheus/gauge.h>
#include <prometheus/registry.h>

#include <cstdint>
#include <string>
#include <vector>

#include "vibfuse/metrics/series.hpp"

namespace vibfuse::metrics {

/// Mirrors bound series tables into a registry, each series with its binding's labels added.
/// Thread-safety: bind()/clear()/update() from one controlling thread; the tables' values (and,
/// for a plugin's table, its declarations) are written concurrently by their owners' threads
/// (lock-free, see SeriesTable), and prometheus-cpp serves scrapes concurrently.
class SeriesExporter {
 public:
  explicit SeriesExporter(prometheus::Registry& registry);
  ~SeriesExporter();
  SeriesExporter(const SeriesExporter&) = delete;
  SeriesExporter& operator=(const SeriesExporter&) = delete;

  /// Exports `table` with `labels` added to each of its series (a series' own label of the same
  /// name wins), and copies its values at once. The table, and what its series read, must stay
  /// alive until clear() (or the exporter's destruction).
  void bind(const SeriesTable& table, const prometheus::Labels& labels = {});
  /// Removes every exported series and forgets the tables (call before the tables go away). A
  /// series bound again afterwards restarts from its source's current value.
  void clear();
  /// Adds series declared since the last call, then copies every value (counters only grow:
  /// see sync_counter).
  void update();

  /// Series that could not be exported (name clashing with another type in the registry).
  [[nodiscard]] std::uint64_t rejected() const { return rejected_; }

 private:
  struct Exported {
    const Series* series = nullptr;
    prometheus::Family<prometheus::Counter>* counter_family = nullptr;
    prometheus::Family<prometheus::Gauge>* gauge_family = nullptr;
    prometheus::Counter* counter = nullptr;
    std::vector<prometheus::Gauge*> gauges;  ///< one for a gauge, one per state for a state set
  };
  struct Bound {
    prometheus::Labels labels;
    const SeriesTable* table = nullptr;
    std::size_t seen = 0;  ///< table entries already exported (or rejected)
    std::vector<Exported> series;
  };

  void add(Bound& b, const Series& s);
  static void copy(const Bound& b);

  prometheus::Registry& registry_;
  std::vector<Bound> bound_;
  std::uint64_t rejected_ = 0;
};

}  // namespace vibfuse::metrics
