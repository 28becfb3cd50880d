#pragma once
// The monitoring publisher's part for operating states and learned baselines: their Prometheus
// series, the baseline file (load at start, periodic atomic save, refuse-and-relearn), relearn
// commands and the state-change log line. Runs on the publisher's thread only (not
// thread-safe); prometheus-cpp metrics are atomics, so the scraper never waits for it.

#include <prometheus/family.h>
#include <prometheus/gauge.h>
#include <prometheus/labels.h>
#include <prometheus/registry.h>

#include <chrono>
#include <optional>
#include <string>
#include <vector>

#include "vibfuse/alarms/indicator_families.hpp"
#include "vibfuse/alarms/monitor.hpp"
#include "vibfuse/alarms/settings.hpp"

namespace vibfuse::alarms {

class StatesSupport {
 public:
  /// Registers the families (registry may be null: no series).
  StatesSupport(const AlarmsSettings& cfg, prometheus::Registry* registry);

  /// Adds channel `name` (its index is the order of calls); `base` are its labels. m may be null
  /// (a channel that could not be monitored).
  void add_channel(const std::string& name, const prometheus::Labels& base, ChannelMonitor* m);
  /// Reads the baseline file into the monitors (refuses a corrupt or future file with one log
  /// line and relearns). Call after every add_channel().
  void load();
  /// After an indicator window of channel i (levels_changed: its monitor reported new
  /// thresholds): state change (log, gauges), baselines and progress. Returns true when the
  /// operating state changed.
  bool after_window(std::size_t i, bool levels_changed);
  /// Writes the baselines when they changed and save_period_s has passed (force: now).
  void maybe_save(bool force);
  /// Forgets the baselines of channel i (kAll: every channel) and saves.
  static constexpr std::size_t kAll = static_cast<std::size_t>(-1);
  void relearn(std::size_t i);
  /// Whether any channel has learned rules (else nothing is saved).
  [[nodiscard]] bool active() const { return active_; }

 private:
  struct Channel {
    std::string name;
    ChannelMonitor* m = nullptr;
    std::vector<prometheus::Gauge*> state;     // per state, then "unknown"
    std::vector<IndicatorGauge> baseline;      // per learned rule x state, base units
    std::vector<prometheus::Gauge*> progress;  // per learned rule x state
    std::vector<IndicatorGauge> spread;        // per learned rule x state, base units
    std::size_t shown_state = static_cast<std::size_t>(-2);
  };
  void refresh(Channel& c);

  AlarmsSettings cfg_;
  prometheus::Family<prometheus::Gauge>* f_state_ = nullptr;
  std::optional<IndicatorFamilies> f_ind_;  // baseline and spread families per indicator
  prometheus::Family<prometheus::Gauge>* f_progress_ = nullptr;
  prometheus::Gauge* file_refused_ = nullptr;
  std::vector<Channel> ch_;
  bool active_ = false;
  bool dirty_ = false;
  std::chrono::steady_clock::time_point last_save_ = std::chrono::steady_clock::now();
};

}  // namespace vibfuse::alarms
