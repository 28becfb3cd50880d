#pragma once
// The source-plugin interface. A plugin turns some input (a simulator, a Modbus device, a CAN bus,
// a recording) into blocks on its declared streams. The host owns the plugin's thread, catches
// every exception at the boundary, and restarts the plugin with backoff (see host.hpp).

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <stop_token>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "vibfuse/acquisition/block.hpp"
#include "vibfuse/config/schema.hpp"
#include "vibfuse/metrics/series.hpp"

namespace vibfuse::acquisition {

/// Calibration from the sensor's raw output to SI acceleration:
/// value_si = sign * (raw - offset) / sensitivity * unit_to_si.
struct Calibration {
  double sensitivity = 1.0;  ///< raw units per `unit` (e.g. V/g); 1 when raw is already in `unit`
  double offset = 0.0;       ///< raw units
  double sign = 1.0;         ///< +1 or -1 (sensors mounted on opposite axes)
  double unit_to_si = 1.0;   ///< 9.80665 for g, 1 for m/s^2
  /// SI units per raw unit, sign included.
  [[nodiscard]] double gain() const { return sign / sensitivity * unit_to_si; }
  /// One multiply per sample by gain() instead of a division: StreamWriter applies this to every
  /// sample on the source thread, with gain() taken once per write (the division made its loop
  /// ~9 % of the 64-channel bench's CPU, half of that after: bench/RESULTS.md, "CPU, third
  /// pass"). Equal to the formula above bit for bit when sensitivity is 1, within an ulp or two
  /// otherwise (test StreamWriter.TheGainFormMatchesTheDivisionForm).
  [[nodiscard]] double apply(double raw) const { return (raw - offset) * gain(); }
};

/// What the daemon tells a plugin about one stream it feeds.
struct StreamBinding {
  std::string name;              ///< stream name from the config
  double nominal_rate_hz = 0.0;  ///< configured sample rate
  Calibration calibration;
};

/// Per-stream writer handed to a plugin: batches samples into blocks and publishes them.
/// Thread-safety: used only from the plugin's thread.
class StreamWriter {
 public:
  StreamWriter(std::uint32_t stream_id, StreamBinding binding, StreamQueue& queue);

  /// Appends raw samples starting at sample index `first_index` acquired at `mono_time_ns`.
  /// Calibration is applied here. A jump in first_index (against the previous write) marks a
  /// gap; the pending block is flushed first so every block holds consecutive indices.
  /// Blocks are published when full; call flush() to publish a partial block (latency).
  void write(std::int64_t first_index, std::span<const double> raw, std::int64_t mono_time_ns,
             std::uint32_t flags = 0);
  void flush();
  /// Wall seconds per signal second of what the plugin writes (1 = real time; 0.05 for a replay
  /// at speed 20), so the per-block acquisition times of a long write stay true.
  void set_time_scale(double wall_per_signal);
  /// Flushes, and flags the next block kBlockRestart (the host calls it when it rebuilds the
  /// plugin, so the consumer knows the sample clock may have restarted).
  void mark_restart();

  [[nodiscard]] std::uint32_t stream_id() const { return stream_id_; }
  /// The queue this writer feeds (a plugin may look at fill() for back-pressure).
  [[nodiscard]] const StreamQueue& queue() const { return queue_; }
  [[nodiscard]] const StreamBinding& binding() const { return binding_; }
  [[nodiscard]] std::int64_t next_index() const { return next_index_; }
  /// Times no free block was available (the samples were dropped). Readable from any thread.
  [[nodiscard]] std::uint64_t dropped_no_block() const {
    return dropped_no_block_.load(std::memory_order_relaxed);
  }
  /// Samples dropped for want of a block. Readable from any thread.
  [[nodiscard]] std::uint64_t dropped_samples_no_block() const {
    return dropped_samples_no_block_.load(std::memory_order_relaxed);
  }
  /// Index jumps seen (each starts a block flagged kBlockGapBefore). Readable from any thread.
  [[nodiscard]] std::uint64_t gaps() const { return gaps_.load(std::memory_order_relaxed); }

 private:
  void publish_pending();
  static void bump(std::atomic<std::uint64_t>& c, std::uint64_t n) {
    // Single writer: a relaxed load+store is enough and cheaper than a locked RMW.
    c.store(c.load(std::memory_order_relaxed) + n, std::memory_order_relaxed);
  }

  std::uint32_t stream_id_;
  StreamBinding binding_;
  StreamQueue& queue_;
  SampleBlock* pending_ = nullptr;
  std::int64_t next_index_ = 0;
  double sample_period_ns_ = 0.0;  ///< acquisition-clock period (nominal x time scale), ns
  std::atomic<std::uint64_t> dropped_no_block_{0};
  std::atomic<std::uint64_t> dropped_samples_no_block_{0};
  std::atomic<std::uint64_t> gaps_{0};
  std::uint32_t pending_flags_ = kBlockRestart;  ///< flags for the next block to start
  bool started_ = false;
};

/// Counters every plugin may bump; the host exports them as metrics with the source's name.
/// Each is written by the plugin thread and read by the metrics thread.
struct SourceCounters {
  std::atomic<std::uint64_t> errors{0};      ///< recoverable errors (timeouts, bad frames, ...)
  std::atomic<std::uint64_t> reconnects{0};  ///< device or socket reopened
  std::atomic<std::uint64_t> bad_input{0};   ///< malformed input skipped
  std::atomic<std::uint64_t> gaps{0};        ///< lost samples detected by the source itself
  std::atomic<int> connected{0};             ///< 1 while the device/socket is up
};

// ---- Plugin metrics: labelled series a plugin declares, exported by the daemon ----------------
// The acquisition side knows nothing of Prometheus: a plugin declares series (name, help, labels)
// in its host's SourceMetrics table (the one metrics mechanism, vibfuse/metrics/series.hpp) and
// writes their cells; the daemon's exporter reads the table at scrape time and adds the `source`
// label. The table belongs to the host and outlives every plugin instance, so counters keep
// growing across plugin restarts. The names below are the plugin-facing names of series.hpp's
// types.

using MetricType = metrics::MetricType;
using MetricLabels = metrics::Labels;
using MetricCell = metrics::MetricCell;
using MetricSeries = metrics::Series;
using CounterMirror = metrics::CounterMirror;

/// A source host's table of its plugin's series: a SeriesTable of kCapacity series in which the
/// label `source` is reserved (the exporter adds it). Thread-safety: as SeriesTable (declared
/// from the host's plugin thread).
class SourceMetrics : public metrics::SeriesTable {
 public:
  static constexpr std::size_t kCapacity = 512;  ///< series per source
  SourceMetrics() : SeriesTable(kCapacity, {"source"}) {}
};

/// States of the standard `vibfuse_source_connection_state` series, in cell order (the `state`
/// label values are the enumerator names).
enum class ConnectionState : std::uint8_t { disconnected = 0, connecting = 1, connected = 2 };
/// Declares the standard connection-state series with `labels`, the same for every plugin
/// (docs/metrics.md, "Source plugin series"); write it with set_state().
MetricCell& declare_connection_state(SourceMetrics& m, MetricLabels labels);
inline void set_state(MetricCell& cell, ConnectionState s) {
  cell.set(static_cast<double>(s));
}

/// The standard falling-behind series: `vibfuse_source_behind_nominal_rate` (1 while the last
/// rate-check window of the plugin delivered less than its streams' nominal rate allows) and
/// `vibfuse_source_behind_nominal_rate_windows_total` (windows that did).
struct BehindSeries {
  MetricCell& flag;
  MetricCell& windows;
  /// Records one closed rate-check window.
  void window(bool behind) const {
    flag.set(behind ? 1.0 : 0.0);
    if (behind) windows.add();
  }
};
BehindSeries declare_behind(SourceMetrics& m, const MetricLabels& labels);

/// What run() gets: its stream writers (in the order the plugin declared its streams), a stop
/// token, its counters, and its metrics table (may be null: declare into a local table then).
struct SourceContext {
  std::vector<StreamWriter*> writers;
  std::stop_token stop;
  SourceCounters* counters = nullptr;
  std::string source_name;
  SourceMetrics* metrics = nullptr;
};

/// A source plugin instance. Lifecycle: constructed from validated settings (the constructor must
/// not open devices or files that may be absent: the config checker builds instances too), run() is
/// called on the host's thread and returns when ctx.stop is requested; it may throw, after which
/// the host destroys the instance and builds a fresh one after a backoff. Thread-safety: run() and
/// the destructor are called from the host's thread only.
class SourcePlugin {
 public:
  virtual ~SourcePlugin() = default;
  /// Names of the streams this instance produces, in writer order.
  [[nodiscard]] virtual std::vector<std::string> stream_names() const = 0;
  virtual void run(SourceContext& ctx) = 0;
};

/// Declares a plugin type: its name, one-line summary, settings schema (documentation), and a
/// factory that validates `settings` (reporting errors to `ctx`, returning nullptr on error).
struct SourceDescriptor {
  std::string type;
  std::string summary;
  std::function<std::string()> settings_markdown;
  std::function<std::unique_ptr<SourcePlugin>(const config::RawNode& settings,
                                              const config::Context& ctx)>
      create;
};

/// The set of known source types. Built once at startup; read-only afterwards (thread-safe).
class SourceRegistry {
 public:
  void add(SourceDescriptor d);
  [[nodiscard]] const SourceDescriptor* find(const std::string& type) const;
  [[nodiscard]] std::vector<std::string> types() const;

 private:
  std::vector<SourceDescriptor> descriptors_;
};

}  // namespace vibfuse::acquisition
