// SeriesTable: the lock-free table of labelled series a component declares (series.hpp).
// Declaration happens when a component starts or is bound (not per sample), so it may allocate
// and compare strings; what runs per sample is the writer's own atomic or MetricCell::add/set.
#include "vibfuse/metrics/series.hpp"

#include <algorithm>
#include <stdexcept>

namespace vibfuse::metrics {

namespace {

bool valid_name(std::string_view n, bool allow_colon) {
  if (n.empty()) return false;
  for (std::size_t i = 0; i < n.size(); ++i) {
    const char c = n[i];
    const bool alpha =
        (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_' || (allow_colon && c == ':');
    const bool digit = c >= '0' && c <= '9';
    if (!alpha && !(digit && i > 0)) return false;
  }
  return true;
}

[[noreturn]] void invalid(std::string_view name, const std::string& why) {
  throw std::invalid_argument("metric '" + std::string(name) + "': " + why);
}

}  // namespace

SeriesTable::SeriesTable(std::size_t capacity, std::vector<std::string> reserved_labels)
    : capacity_(capacity),
      reserved_(std::move(reserved_labels)),
      slots_(std::make_unique<Series[]>(capacity)) {}

SeriesTable::~SeriesTable() = default;

MetricCell& SeriesTable::counter(std::string_view name, std::string_view help, Labels labels) {
  bool fresh = false;
  Series* s =
      declare(name, help, MetricType::counter, std::move(labels), {}, Series::From::cell, fresh);
  return s != nullptr ? s->cell : scratch_;
}

MetricCell& SeriesTable::gauge(std::string_view name, std::string_view help, Labels labels) {
  bool fresh = false;
  Series* s =
      declare(name, help, MetricType::gauge, std::move(labels), {}, Series::From::cell, fresh);
  return s != nullptr ? s->cell : scratch_;
}

MetricCell& SeriesTable::state_set(std::string_view name, std::string_view help, Labels labels,
                                   std::vector<std::string> states, std::size_t initial) {
  if (states.empty() || initial >= states.size()) invalid(name, "a state set needs its states");
  for (const auto& s : states) {
    if (s.empty()) invalid(name, "empty state name");
  }
  for (const auto& [k, v] : labels) {
    if (k == "state") invalid(name, "label 'state' is the state set's own");
  }
  bool fresh = false;
  Series* s = declare(name, help, MetricType::state_set, std::move(labels), std::move(states),
                      Series::From::cell, fresh);
  if (s == nullptr) return scratch_;
  // A fresh series starts in `initial`; a re-declared one keeps the state its writer left.
  if (fresh) s->cell.set(static_cast<double>(initial));
  return s->cell;
}

void SeriesTable::counter(std::string_view name, std::string_view help, Labels labels,
                          const std::atomic<std::uint64_t>& count) {
  declare_over(name, help, MetricType::counter, std::move(labels), Series::From::u64, &count, {});
}

void SeriesTable::counter(std::string_view name, std::string_view help, Labels labels,
                          std::function<double()> count) {
  declare_over(name, help, MetricType::counter, std::move(labels), Series::From::getter, nullptr,
               std::move(count));
}

void SeriesTable::gauge(std::string_view name, std::string_view help, Labels labels,
                        const std::atomic<double>& level) {
  declare_over(name, help, MetricType::gauge, std::move(labels), Series::From::f64, &level, {});
}

void SeriesTable::gauge(std::string_view name, std::string_view help, Labels labels,
                        const std::atomic<int>& level) {
  declare_over(name, help, MetricType::gauge, std::move(labels), Series::From::i32, &level, {});
}

void SeriesTable::gauge(std::string_view name, std::string_view help, Labels labels,
                        std::function<double()> level) {
  declare_over(name, help, MetricType::gauge, std::move(labels), Series::From::getter, nullptr,
               std::move(level));
}

void SeriesTable::declare_over(std::string_view name, std::string_view help, MetricType type,
                               Labels labels, Series::From from, const void* atomic,
                               std::function<double()> getter) {
  bool fresh = false;
  Series* s = declare(name, help, type, std::move(labels), {}, from, fresh);
  if (s == nullptr || !fresh) return;  // full, or declared before: the first declaration stays
  s->atomic = atomic;
  s->getter = std::move(getter);
  s->from = from;
  size_.store(size_.load(std::memory_order_relaxed) + 1, std::memory_order_release);
}

const Series* SeriesTable::find(std::string_view name, const Labels& labels) const {
  const std::size_t n = size();
  for (std::size_t i = 0; i < n; ++i) {
    const Series& s = slots_[i];
    if (s.name != name) continue;
    const auto has = [&s](const auto& kv) {
      return std::find(s.labels.begin(), s.labels.end(), kv) != s.labels.end();
    };
    if (std::all_of(labels.begin(), labels.end(), has)) return &s;
  }
  return nullptr;
}

Series* SeriesTable::declare(std::string_view name, std::string_view help, MetricType type,
                             Labels labels, std::vector<std::string> states, Series::From from,
                             bool& fresh) {
  // Programming errors in a component: thrown so it fails loudly at its first start (a plugin's
  // host logs and counts it) instead of exporting a series promtool would reject.
  if (!valid_name(name, true)) invalid(name, "not a valid metric name");
  const bool total = name.size() > 6 && name.substr(name.size() - 6) == "_total";
  if (type == MetricType::counter && !total) invalid(name, "a counter's name ends in _total");
  if (type != MetricType::counter && total) invalid(name, "only counters end in _total");
  for (const auto& [k, v] : labels) {
    if (!valid_name(k, false) || k.rfind("__", 0) == 0) invalid(name, "bad label name '" + k + "'");
    if (std::find(reserved_.begin(), reserved_.end(), k) != reserved_.end()) {
      invalid(name, "label '" + k + "' is added by the exporter");
    }
  }
  const std::size_t n = size_.load(std::memory_order_relaxed);  // this thread is the only writer
  for (std::size_t i = 0; i < n; ++i) {
    Series& s = slots_[i];
    if (s.name != name) continue;
    if (s.type != type) invalid(name, "declared before with another type");
    if (s.labels == labels && s.states == states) return &s;
  }
  if (n == capacity_) {
    overflow_.store(overflow_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
    return nullptr;
  }
  Series& s = slots_[n];
  s.name = std::string(name);
  s.help = std::string(help);
  s.type = type;
  s.labels = std::move(labels);
  s.states = std::move(states);
  s.from = from;
  fresh = true;
  // A cell is complete now: publish it to readers. A series over an atomic or a getter is
  // published by declare_over once its source is set.
  if (from == Series::From::cell) size_.store(n + 1, std::memory_order_release);
  return &s;
}

}  // namespace vibfuse::metrics
