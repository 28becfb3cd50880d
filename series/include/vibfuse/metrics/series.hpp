#pragma once
// The one metrics mechanism (docs/metrics.md, "How a component declares its series"): a
// component declares its labelled series (name, help, type, labels, where the value is read) in a
// SeriesTable, and one exporter (metrics::SeriesExporter, outputs/metrics) copies every bound
// table into the Prometheus registry on the daemon's controlling thread. Writers keep writing
// their own relaxed atomics (or a table's MetricCell): nothing on the hot side locks, allocates
// or knows Prometheus. Source plugins declare cells at run time (acquisition's SourceMetrics);
// source hosts, stream queues, channels and publisher hosts declare series over their atomics.

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace vibfuse::metrics {

/// Kind of a series: a counter only grows (its name ends in `_total`), a gauge is a level, a
/// state set is one gauge per state of an enumeration (label `state`), exactly one reading 1.
enum class MetricType : std::uint8_t { counter, gauge, state_set };

/// Label name/value pairs of one series, besides those its exporter binding adds.
using Labels = std::vector<std::pair<std::string, std::string>>;

/// A value owned by its table (what a source plugin writes). Thread-safety: one writer, any
/// number of readers; relaxed atomics, no locks, no allocation.
class MetricCell {
 public:
  /// Counters: adds `n` (single writer, so a load and a store, no locked read-modify-write).
  void add(double n = 1.0) {
    value_.store(value_.load(std::memory_order_relaxed) + n, std::memory_order_relaxed);
  }
  /// Gauges: the level; state sets: the index of the current state.
  void set(double v) { value_.store(v, std::memory_order_relaxed); }
  [[nodiscard]] double value() const { return value_.load(std::memory_order_relaxed); }

 private:
  static_assert(std::atomic<double>::is_always_lock_free);
  std::atomic<double> value_{0.0};
};

/// One declared series. Immutable once published in a SeriesTable, except its cell (and what its
/// atomic or getter reads). Thread-safety: value() from any thread (getters: see SeriesTable).
struct Series {
  /// Where value() reads: the series' own cell, an atomic of the declaring object, or a getter.
  enum class From : std::uint8_t { cell, u64, f64, i32, getter };

  std::string name;  ///< full Prometheus name, e.g. vibfuse_channel_samples_fused_total
  std::string help;
  MetricType type = MetricType::gauge;
  Labels labels;
  std::vector<std::string> states;  ///< state sets: the values of the `state` label
  MetricCell cell;
  From from = From::cell;
  const void* atomic = nullptr;    ///< the std::atomic of `from` (u64, f64, i32)
  std::function<double()> getter;  ///< From::getter

  /// The current value: a counter's absolute count, a gauge's level, a state set's index.
  [[nodiscard]] double value() const {
    switch (from) {
      case From::u64:
        return static_cast<double>(static_cast<const std::atomic<std::uint64_t>*>(atomic)->load(
            std::memory_order_relaxed));
      case From::f64:
        return static_cast<const std::atomic<double>*>(atomic)->load(std::memory_order_relaxed);
      case From::i32:
        return static_cast<double>(
            static_cast<const std::atomic<int>*>(atomic)->load(std::memory_order_relaxed));
      case From::getter:
        return getter();
      case From::cell:
        break;
    }
    return cell.value();
  }
};

/// A component's declared series, read by the exporter. Declaration appends to a preallocated
/// array and publishes the new length with a release store, so a reader that loads size()
/// (acquire) sees complete, immutable entries below it: no locks anywhere. Declaring a series
/// that exists (same name, labels and states, as a restarted plugin does) returns the existing
/// one. Thread-safety: declare from one thread at a time (a plugin's thread, or the controlling
/// thread before the table is bound); size()/at()/find()/overflow() and the cells from any
/// thread. Series over an atomic or a getter are read on the exporter's thread, so what they read
/// must outlive the table's binding.
class SeriesTable {
 public:
  /// `capacity` series at most; `reserved_labels` are label names the exporter binding adds (a
  /// declaration using one throws).
  explicit SeriesTable(std::size_t capacity, std::vector<std::string> reserved_labels = {});
  SeriesTable(const SeriesTable&) = delete;
  SeriesTable& operator=(const SeriesTable&) = delete;
  ~SeriesTable();

  // Series owning their value (a cell the declarer writes).
  /// Declares a counter; `name` must be a valid metric name ending in `_total`. Throws
  /// std::invalid_argument for an invalid name or label, or a name declared with another type.
  MetricCell& counter(std::string_view name, std::string_view help, Labels labels = {});
  /// Declares a gauge (same rules, without the `_total` requirement).
  MetricCell& gauge(std::string_view name, std::string_view help, Labels labels = {});
  /// Declares a state set: the cell holds the index into `states` (initially `initial`).
  MetricCell& state_set(std::string_view name, std::string_view help, Labels labels,
                        std::vector<std::string> states, std::size_t initial = 0);

  // Series over the declaring object's own atomics or a getter (same rules as above).
  void counter(std::string_view name, std::string_view help, Labels labels,
               const std::atomic<std::uint64_t>& count);
  void counter(std::string_view name, std::string_view help, Labels labels,
               std::function<double()> count);
  void gauge(std::string_view name, std::string_view help, Labels labels,
             const std::atomic<double>& level);
  void gauge(std::string_view name, std::string_view help, Labels labels,
             const std::atomic<int>& level);
  void gauge(std::string_view name, std::string_view help, Labels labels,
             std::function<double()> level);

  /// Series published so far (acquire). Entries [0, size()) never change except their values.
  [[nodiscard]] std::size_t size() const { return size_.load(std::memory_order_acquire); }
  [[nodiscard]] std::size_t capacity() const { return capacity_; }
  [[nodiscard]] const Series& at(std::size_t i) const { return slots_[i]; }
  /// The first published series named `name` whose labels include every pair of `labels`, or
  /// nullptr. Any thread.
  [[nodiscard]] const Series* find(std::string_view name, const Labels& labels = {}) const;
  /// Declarations refused because the table was full (a cell: one that is not exported).
  [[nodiscard]] std::uint64_t overflow() const { return overflow_.load(std::memory_order_relaxed); }

 private:
  /// The series to fill, or nullptr when the table is full; `fresh` tells a new one.
  Series* declare(std::string_view name, std::string_view help, MetricType type, Labels labels,
                  std::vector<std::string> states, Series::From from, bool& fresh);
  void declare_over(std::string_view name, std::string_view help, MetricType type, Labels labels,
                    Series::From from, const void* atomic, std::function<double()> getter);

  std::size_t capacity_;
  std::vector<std::string> reserved_;
  std::unique_ptr<Series[]> slots_;
  std::atomic<std::size_t> size_{0};
  std::atomic<std::uint64_t> overflow_{0};
  MetricCell scratch_;  ///< handed out on overflow, never exported
};

/// Copies the growth of counters that restart at zero with each instance of their owner (a
/// plugin's own atomics) into a table's persistent cells. Thread-safety: the owner's thread only.
class CounterMirror {
 public:
  /// Mirrors `from` (an atomic that outlives this mirror) into `to`.
  void link(const std::atomic<std::uint64_t>& from, MetricCell& to) {
    links_.push_back({&from, &to, from.load(std::memory_order_relaxed)});
  }
  /// Adds what each linked counter grew by since the last sync (cheap: relaxed loads and stores).
  void sync() {
    for (auto& l : links_) {
      const std::uint64_t v = l.from->load(std::memory_order_relaxed);
      if (v != l.last) l.to->add(static_cast<double>(v - l.last));
      l.last = v;
    }
  }

 private:
  struct Link {
    const std::atomic<std::uint64_t>* from;
    MetricCell* to;
    std::uint64_t last;
  };
  std::vector<Link> links_;
};

}  // namespace vibfuse::metrics
