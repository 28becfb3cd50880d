#pragma once
// IndicatorFamilies: registers the per-indicator Prometheus families in base units
// (vibfuse/outputs/indicator_series.hpp) on demand and hands out gauges that convert from the
// indicator's unit (mm/s, µm) when set, so the monitoring publisher and its states support keep
// working in the engine's units. Used by one thread (the monitoring publisher's); the gauges are
// prometheus-cpp's (thread-safe to set).

#include <prometheus/family.h>
#include <prometheus/gauge.h>
#include <prometheus/labels.h>
#include <prometheus/registry.h>
#include <spdlog/spdlog.h>

#include <map>
#include <string>

#include "vibfuse/outputs/indicator_series.hpp"

namespace vibfuse::alarms {

/// A gauge of an indicator family and the factor from the indicator's unit to its base unit.
struct IndicatorGauge {
  prometheus::Gauge* gauge = nullptr;  ///< nullptr: no registry, or a name without a family
  double per_base = 1.0;               ///< indicator units per base unit (outputs::IndicatorSeries)
  /// Sets the gauge from a value in the indicator's own unit (NaN stays NaN).
  void set(double v) const {
    if (gauge != nullptr) gauge->Set(v / per_base);
  }
  explicit operator bool() const { return gauge != nullptr; }
};

class IndicatorFamilies {
 public:
  enum class Kind { kValue, kBaseline, kSpread, kThreshold };

  explicit IndicatorFamilies(prometheus::Registry* r) : registry_(r) {}

  /// The series of `indicator` of this kind with `labels` (plus the family's band/defect label).
  IndicatorGauge add(Kind kind, const std::string& indicator, prometheus::Labels labels) {
    if (registry_ == nullptr) return {};
    const auto s = outputs::indicator_series(indicator);
    if (!s) {
      spdlog::error("monitoring: indicator '{}' has no metric family; not exported", indicator);
      return {};
    }
    std::string name;
    std::string help;
    const std::string what = s->stem.substr(8);  // without "vibfuse_": one help per family
    switch (kind) {
      case Kind::kValue:
        name = s->value_family();
        help = "Condition indicator " + what + " of a channel, in " + s->unit;
        break;
      case Kind::kBaseline:
        name = s->baseline_family();
        help = "Baseline of " + what + " (exponential mean; with state: learnt median)";
        break;
      case Kind::kSpread:
        name = s->spread_family();
        help = "Robust spread (1.4826 x MAD) of the learnt baseline of " + what;
        break;
      case Kind::kThreshold:
        name = s->threshold_family();
        help = "Alarm levels (alert, danger) on " + what;
        break;
    }
    if (!s->label_key.empty()) labels[s->label_key] = s->label_value;
    auto it = families_.find(name);
    if (it == families_.end()) {
      // Registry merges a family registered again under the same name (the states support
      // and the publisher both add baselines), so two IndicatorFamilies share one family.
      it = families_
               .emplace(name, &prometheus::BuildGauge().Name(name).Help(help).Register(*registry_))
               .first;
    }
    return {&it->second->Add(labels), s->per_base};
  }

 private:
  prometheus::Registry* registry_;
  std::map<std::string, prometheus::Family<prometheus::Gauge>*> families_;
};

}  // namespace vibfuse::alarms
