#include "vibfuse/metrics/series_exporter.hpp"

#include <spdlog/spdlog.h>

#include <cmath>
#include <exception>
#include <utility>

#include "vibfuse/metrics/counters.hpp"

namespace vibfuse::metrics {

SeriesExporter::SeriesExporter(prometheus::Registry& registry) : registry_(registry) {}

SeriesExporter::~SeriesExporter() {
  clear();
}

void SeriesExporter::bind(const SeriesTable& table, const prometheus::Labels& labels) {
  bound_.push_back(Bound{labels, &table, 0, {}});
  Bound& b = bound_.back();
  const std::size_t n = table.size();
  for (; b.seen < n; ++b.seen) add(b, table.at(b.seen));
  copy(b);  // no scrape sees a rebound counter at zero until the next update()
}

void SeriesExporter::clear() {
  for (auto& b : bound_) {
    for (auto& e : b.series) {
      if (e.counter != nullptr) e.counter_family->Remove(e.counter);
      for (auto* g : e.gauges) e.gauge_family->Remove(g);
    }
  }
  bound_.clear();
}

void SeriesExporter::add(Bound& b, const Series& s) {
  prometheus::Labels labels = b.labels;
  for (const auto& [k, v] : s.labels) labels[k] = v;
  Exported e;
  e.series = &s;
  try {
    // The registry merges families of the same name (several objects of one kind share them);
    // a name already registered with another type throws.
    if (s.type == MetricType::counter) {
      e.counter_family = &prometheus::BuildCounter().Name(s.name).Help(s.help).Register(registry_);
      e.counter = &e.counter_family->Add(labels);
    } else {
      e.gauge_family = &prometheus::BuildGauge().Name(s.name).Help(s.help).Register(registry_);
      if (s.type == MetricType::gauge) {
        e.gauges.push_back(&e.gauge_family->Add(labels));
      } else {
        for (const auto& state : s.states) {
          prometheus::Labels l = labels;
          l["state"] = state;
          e.gauges.push_back(&e.gauge_family->Add(l));
        }
      }
    }
  } catch (const std::exception& ex) {
    ++rejected_;
    std::string where;
    for (const auto& [k, v] : b.labels) where += fmt::format(" {}={}", k, v);
    spdlog::error("metrics:{}: series {} not exported: {}", where, s.name, ex.what());
    return;
  }
  b.series.push_back(std::move(e));
}

void SeriesExporter::copy(const Bound& b) {
  for (const auto& e : b.series) {
    const double v = e.series->value();
    if (e.counter != nullptr) {
      sync_counter(*e.counter, v);
    } else if (e.series->type == MetricType::gauge) {
      e.gauges.front()->Set(v);
    } else {
      // One read of the state index; the others are cleared before the current one is set,
      // so a scrape racing this update sees at most one state at 1.
      const auto cur = static_cast<long long>(std::llround(v));
      for (std::size_t i = 0; i < e.gauges.size(); ++i) {
        if (static_cast<long long>(i) != cur) e.gauges[i]->Set(0.0);
      }
      if (cur >= 0 && static_cast<std::size_t>(cur) < e.gauges.size()) {
        e.gauges[static_cast<std::size_t>(cur)]->Set(1.0);
      }
    }
  }
}

void SeriesExporter::update() {
  for (auto& b : bound_) {
    const std::size_t n = b.table->size();
    for (; b.seen < n; ++b.seen) add(b, b.table->at(b.seen));
    copy(b);
  }
}

}  // namespace vibfuse::metrics
