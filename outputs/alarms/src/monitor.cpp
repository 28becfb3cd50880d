#include "vibfuse/alarms/monitor.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <utility>

namespace vibfuse::alarms {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr const char* kHealthNames[kHealthCount] = {
    "stream_stalled", "low_rate_lost", "drift_out_of_range", "sensors_disagree",
    "clipping",       "flat_line",     "tacho_lost"};
// The machine counts as stopped once the running indicator falls below this share of the
// threshold, so a machine idling at the threshold does not toggle every window.
constexpr double kRunningHysteresis = 0.8;
constexpr std::size_t kNoBand = std::numeric_limits<std::size_t>::max();

std::size_t find_indicator(const std::vector<std::string>& names, const std::string& want) {
  const auto it = std::find(names.begin(), names.end(), want);
  if (it == names.end()) {
    std::string list;
    for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
    throw std::invalid_argument("unknown indicator '" + want + "'; this channel has: " + list);
  }
  return static_cast<std::size_t>(it - names.begin());
}
}  // namespace

ChannelMonitor::ChannelMonitor(const indicators::IndicatorSettings& ind,
                               const AlarmsSettings& alarms, double fs_hz,
                               indicators::EngineOptions engine)
    : engine_(ind, fs_hz, std::move(engine)), cfg_(alarms), fs_(fs_hz) {
  names_ = engine_.names();
  if (!cfg_.spectral.empty()) {
    spectral_.emplace(cfg_.spectral, ind);
    for (const auto& b : cfg_.spectral) names_.push_back(b.value_name());
  }
  ext_.assign(names_.size(), kNaN);
  // Health faults are binary conditions fed as 0/1 into a single-level machine: raised at once,
  // cleared after the health off-delay (a flapping connection then shows as one fault).
  AlarmLevels h;
  h.alert = 0.5;
  h.hysteresis = 0.0;
  h.off_delay_s = cfg_.health.off_delay_s;
  for (const char* n : kHealthNames) {
    alarm_names_.emplace_back(n);
    health_.emplace_back(h);
  }
  auto rules = cfg_.rules;
  const bool has_velocity = std::any_of(rules.begin(), rules.end(), [](const RuleSettings& r) {
    return r.indicator == "velocity_rms_mm_s";
  });
  if (!has_velocity) {
    RuleSettings v;
    v.indicator = "velocity_rms_mm_s";
    v.iso_10816_3 = cfg_.iso_10816_3;
    rules.insert(rules.begin(), v);
  }
  // Each spectral band is one more rule, on its own value.
  const std::size_t first_spectral = rules.size();
  for (const auto& b : cfg_.spectral) {
    RuleSettings r;
    r.indicator = b.value_name();
    r.alert = b.alert;
    r.danger = b.danger;
    r.learned = b.learned;
    r.hysteresis = b.hysteresis;
    r.on_delay_s = b.on_delay_s;
    r.off_delay_s = b.off_delay_s;
    r.latch = b.latch;
    rules.push_back(r);
  }
  for (std::size_t i = 0; i < rules.size(); ++i) {
    rule_spectral_.push_back(i >= first_spectral ? i - first_spectral : kNoBand);
  }
  for (const auto& r : rules) {
    rule_indicator_.push_back(find_indicator(names_, r.indicator));
    rules_.emplace_back(r.levels());
    alarm_names_.push_back(r.indicator);
  }
  setup_learned(ind, rules);
  running_indicator_ = find_indicator(names_, cfg_.running.indicator);
  if (cfg_.running.min_speed_hz && !ind.shaft_speed_hz) {
    throw std::invalid_argument(
        "running.min_speed_hz needs indicators.shaft_speed_hz (and speed_search to measure it)");
  }
  running_by_speed_ = !cfg_.running.min_speed_hz;  // with one: stopped until a speed is measured
  baselines_.assign(names_.size(), kNaN);
  transitions_.reserve(16 + 8 * alarm_names_.size());
}

Level ChannelMonitor::alarm_state(std::size_t i) const {
  return i < kHealthCount ? health_[i].state() : rules_[i - kHealthCount].state();
}

void ChannelMonitor::record(std::size_t alarm, Level from, Level to, double value, double t) {
  if (transitions_.size() == transitions_.capacity()) {
    ++counters_.transitions_dropped;
    return;
  }
  Transition tr{alarm, from, to, value, t};
  if (alarm >= kHealthCount && spectral_ && rule_spectral_[alarm - kHealthCount] != kNoBand) {
    tr.frequency_hz = spectral_->frequency_hz(rule_spectral_[alarm - kHealthCount]);
  }
  transitions_.push_back(tr);
}

void ChannelMonitor::health(std::size_t which, double t, bool fault) {
  const Level before = health_[which].state();
  if (health_[which].update(t, fault ? 1.0 : 0.0)) {
    record(which, before, health_[which].state(), fault ? 1.0 : 0.0, t);
  }
}

void ChannelMonitor::tick(double now_s) {
  if (!seen_block_) {
    // Never heard from: count the stall from the first tick.
    seen_block_ = true;
    last_block_s_ = now_s;
  }
  health(kStalled, now_s, now_s - last_block_s_ > cfg_.health.stall_timeout_s);
  if (health_[kStalled].state() != Level::normal) {
    // No data, no judgement: a stalled stream holds its vibration alarms at normal.
    suppressed_ = true;
    for (std::size_t i = 0; i < rules_.size(); ++i) {
      const Level before = rules_[i].state();
      if (rules_[i].inhibit()) record(kHealthCount + i, before, rules_[i].state(), kNaN, now_s);
    }
  }
}

void ChannelMonitor::on_block(const outputs::FusedBlock& b, double now_s) {
  ++counters_.blocks;
  seen_block_ = true;
  last_block_s_ = now_s;
  health(kStalled, now_s, false);

  constexpr auto gap_flags = static_cast<std::uint32_t>(outputs::kFusedGapBefore) |
                             static_cast<std::uint32_t>(acquisition::kBlockGapBefore) |
                             static_cast<std::uint32_t>(acquisition::kBlockRestart);
  if (counters_.blocks > 1 && (b.first_index != expected_index_ || (b.flags & gap_flags) != 0)) {
    engine_.reset();
    ++counters_.gaps;
    for (auto& h : health_) h.restart_timers();
    for (auto& r : rules_) r.restart_timers();
  }
  const std::uint32_t count = std::min(b.count, acquisition::kBlockCapacity);
  expected_index_ = b.first_index + count;
  // Signal time at the block's end, s.
  const double t = static_cast<double>(b.first_index + count) / fs_;

  health(kLowRateLost, t, (b.flags & outputs::kFusedDegraded) != 0);
  health(kClipping, t, (b.flags & acquisition::kBlockClipped) != 0);
  health(kDriftRange, t, !std::isfinite(b.drift) || std::abs(b.drift) > cfg_.health.drift_max_m_s2);
  health(kDisagree, t,
         !std::isfinite(b.innovation_rms) || b.innovation_rms > cfg_.health.innovation_gate_m_s2);

  // A tacho that works gives the speed; otherwise (none, or lost) speed_search measures it.
  health(kTachoLost, t, b.tacho_state == static_cast<std::uint8_t>(3));  // orders::TachoState::lost
  engine_.set_external_speed(b.shaft_speed_hz);
  block_process_ = b.process_value;  // the channel's process stream, if the daemon wires one
  const auto r = engine_.push(std::span<const double>(b.samples.data(), count), b.first_index);
  if (r.short_windows > 0) {
    const double rms = engine_.values()[indicators::kAccRms];
    if (std::isfinite(rms)) health(kFlatLine, t, rms < cfg_.health.flat_line_rms_m_s2);
  }
  if (r.short_windows > 0 || r.displacement_windows > 0) {
    const auto v = engine_.values();
    std::copy(v.begin(), v.end(), ext_.begin());
    if (spectral_ && r.short_windows > 0) {
      spectral_->compute(engine_, speed_ ? speed_() : engine_.shaft_speed_hz(),
                         std::isfinite(v[indicators::kAccRms]));
      for (std::size_t i = 0; i < spectral_->size(); ++i) ext_[v.size() + i] = spectral_->value(i);
    }
    evaluate(t, ext_);
  }
}

void ChannelMonitor::evaluate(double t_s, std::span<const double> values) {
  const double run_v = running_indicator_ < values.size() ? values[running_indicator_] : kNaN;
  if (std::isfinite(run_v)) {
    if (running_by_indicator_ && run_v < kRunningHysteresis * cfg_.running.threshold) {
      running_by_indicator_ = false;
    }
    if (!running_by_indicator_ && run_v >= cfg_.running.threshold) running_by_indicator_ = true;
  }
  if (cfg_.running.min_speed_hz) {
    // A speed condition on top (e.g. a crusher creeping at a speed its ISO limits do not cover).
    // A window without a measured speed decides nothing, like a non-finite indicator.
    const double speed = engine_.shaft_speed_hz();
    if (std::isfinite(speed)) running_by_speed_ = speed >= *cfg_.running.min_speed_hz;
  }
  running_ = running_by_indicator_ && running_by_speed_;
  // A lost tacho says nothing about the vibration sensors: it does not hold their alarms.
  suppressed_ = false;
  for (std::size_t h = 0; h < health_.size(); ++h) {
    if (h != kTachoLost && health_[h].state() != Level::normal) suppressed_ = true;
  }
  if (state_) update_state(t_s, values);
  for (std::size_t i = 0; i < rules_.size(); ++i) {
    const Level before = rules_[i].state();
    const bool inhibited = !running_ || suppressed_ || !has_levels_[i];
    if (!inhibited && holding(i, t_s)) {
      rules_[i].restart_timers();  // the state is changing: its windows prove nothing
      continue;
    }
    // A caller's value list may stop before the spectral values: those then judge nothing.
    const double v = rule_indicator_[i] < values.size() ? values[rule_indicator_[i]] : kNaN;
    const bool changed = inhibited ? rules_[i].inhibit() : rules_[i].update(t_s, v);
    if (changed) record(kHealthCount + i, before, rules_[i].state(), inhibited ? kNaN : v, t_s);
  }
  if (state_) learn(t_s, values);
  // Baselines learn only what a healthy running machine looks like.
  if (running_ && !suppressed_) {
    const double dt = baseline_started_ ? std::max(0.0, t_s - baseline_t_s_) : 0.0;
    const double alpha = 1.0 - std::exp(-dt / cfg_.baseline_time_constant_s);
    for (std::size_t i = 0; i < baselines_.size() && i < values.size(); ++i) {
      if (!std::isfinite(values[i])) continue;
      baselines_[i] = std::isfinite(baselines_[i])
                          ? baselines_[i] + alpha * (values[i] - baselines_[i])
                          : values[i];
    }
    baseline_started_ = true;
    baseline_t_s_ = t_s;
  } else {
    baseline_started_ = false;  // a stop is not learnt across: restart the clock when running again
  }
}

void ChannelMonitor::acknowledge_all(double t_s) {
  for (std::size_t i = 0; i < rules_.size(); ++i) {
    const Level before = rules_[i].state();
    if (rules_[i].acknowledge()) record(kHealthCount + i, before, rules_[i].state(), kNaN, t_s);
  }
}

}  // namespace vibfuse::alarms
