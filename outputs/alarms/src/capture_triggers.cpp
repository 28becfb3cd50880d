#include "vibfuse/alarms/capture_triggers.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace vibfuse::alarms {

const config::Schema<CaptureTriggerSettings>& CaptureTriggerSettings::schema() {
  static const config::Schema<CaptureTriggerSettings> s = [] {
    config::Schema<CaptureTriggerSettings> c("captures");
    c.field("interval_s", &CaptureTriggerSettings::interval_s,
            {.doc = "A capture every this much signal time, s; 0: off.", .min = 0.0})
        .field("on_state_change", &CaptureTriggerSettings::on_state_change,
               {.doc = "A capture when the operating state changes."})
        .field("indicator_change_pct", &CaptureTriggerSettings::indicator_change_pct,
               {.doc = "A capture when a watched indicator moved by more than this since the "
                       "last capture, %; 0: off.",
                .min = 0.0})
        .field("indicators", &CaptureTriggerSettings::indicators,
               {.doc = "Indicators watched for change and written into each capture's sidecar."});
    return c;
  }();
  return s;
}

CaptureTriggers::CaptureTriggers(CaptureTriggerSettings s, const std::vector<std::string>& names)
    : cfg_(std::move(s)) {
  for (const auto& want : cfg_.indicators) {
    const auto it = std::find(names.begin(), names.end(), want);
    if (it == names.end())
      throw std::invalid_argument("captures.indicators: unknown '" + want + "'");
    idx_.push_back(static_cast<std::size_t>(it - names.begin()));
  }
  ref_.assign(idx_.size(), std::nan(""));
}

void CaptureTriggers::mark(double t_s, std::span<const double> values) {
  last_s_ = t_s;
  for (std::size_t k = 0; k < idx_.size(); ++k) {
    if (idx_[k] < values.size() && std::isfinite(values[idx_[k]])) ref_[k] = values[idx_[k]];
  }
}

const char* CaptureTriggers::on_window(double t_s, bool state_changed,
                                       std::span<const double> values) {
  if (!last_s_) mark(t_s, values);  // the interval and the change count from the first window
  const char* why = nullptr;
  if (cfg_.on_state_change && state_changed) {
    why = "state_change";
  } else if (cfg_.interval_s > 0 && t_s - *last_s_ >= cfg_.interval_s) {
    why = "interval";
  } else if (cfg_.indicator_change_pct > 0) {
    for (std::size_t k = 0; k < idx_.size(); ++k) {
      const double v = idx_[k] < values.size() ? values[idx_[k]] : std::nan("");
      if (!std::isfinite(v)) continue;
      if (!std::isfinite(ref_[k])) {
        ref_[k] = v;
        continue;
      }
      if (std::abs(v - ref_[k]) > cfg_.indicator_change_pct / 100.0 * std::abs(ref_[k])) {
        why = "indicator_change";
        break;
      }
    }
  }
  if (why != nullptr) mark(t_s, values);
  return why;
}

}  // namespace vibfuse::alarms
