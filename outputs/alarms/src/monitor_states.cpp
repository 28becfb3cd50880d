// ChannelMonitor's operating states and learned baselines (docs/alarms.md, "Operating states",
// "Learned baselines"): which state the machine is in, which thresholds each learned rule has in
// it, and the learning itself. Kept apart from monitor.cpp, which judges and records.
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "vibfuse/alarms/monitor.hpp"

namespace vibfuse::alarms {

namespace {
constexpr std::size_t kNone = std::numeric_limits<std::size_t>::max();
// Longest time one window may add to a learning period, s: a gap in the data (or a stop between
// two windows) is not running time.
constexpr double kMaxLearnStepS = 5.0;
const std::string kNoState = kUnknownState;
}  // namespace

void ChannelMonitor::setup_learned(const indicators::IndicatorSettings& /*ind*/,
                                   const std::vector<RuleSettings>& rules) {
  has_levels_.assign(rules.size(), true);
  rule_learned_.assign(rules.size(), kNone);
  if (cfg_.states) {
    state_.emplace(*cfg_.states);
    if (cfg_.states->process_indicator) {
      const auto& names = names_;
      const auto it = std::find(names.begin(), names.end(), *cfg_.states->process_indicator);
      if (it == names.end()) {
        throw std::invalid_argument("states.process_indicator: unknown indicator '" +
                                    *cfg_.states->process_indicator + "'");
      }
      process_indicator_ = static_cast<std::size_t>(it - names.begin());
    }
  }
  for (std::size_t i = 0; i < rules.size(); ++i) {
    const auto& r = rules[i];
    if (!r.learned) continue;
    if (!state_) throw std::invalid_argument("rule '" + r.indicator + "': learned needs states");
    Learned l;
    l.rule = i;
    l.cfg = *r.learned;
    l.zones = zone_boundaries(*r.learned, r.indicator);
    if (l.cfg.method == "iso_20816" && !l.zones) {
      throw std::invalid_argument("rule '" + r.indicator +
                                  "': learned iso_20816 needs zone_bc/zone_cd");
    }
    l.fixed = r.levels();
    l.has_fixed = r.has_fixed();
    for (const auto& st : cfg_.states->list) {
      l.per_state.emplace_back(cfg_.baselines, st.fingerprint());
    }
    rule_learned_[i] = learned_.size();
    has_levels_[i] = l.has_fixed;
    learned_.push_back(std::move(l));
  }
}

const std::string& ChannelMonitor::state_name() const {
  return state_ ? state_->state_name() : kNoState;
}

void ChannelMonitor::apply_state_levels() {
  const std::size_t s = state_ ? state_->state() : OperatingStateMachine::kUnknown;
  for (auto& l : learned_) {
    const bool learnt = s != OperatingStateMachine::kUnknown && l.per_state[s].done();
    const AlarmLevels next =
        learnt ? learned_levels(l.cfg, l.zones, l.per_state[s], l.fixed) : l.fixed;
    const bool have = learnt || l.has_fixed;
    const AlarmLevels& now = rules_[l.rule].levels();
    if (have != has_levels_[l.rule] || now.alert != next.alert || now.danger != next.danger) {
      levels_changed_ = true;
    }
    rules_[l.rule].set_levels(next);
    has_levels_[l.rule] = have;
  }
}

void ChannelMonitor::update_state(double t_s, std::span<const double> values) {
  const double speed = speed_ ? speed_() : engine_.shaft_speed_hz();
  double process = std::numeric_limits<double>::quiet_NaN();
  if (process_) {
    process = process_();
  } else if (process_indicator_ && *process_indicator_ < values.size()) {
    process = values[*process_indicator_];
  } else {
    process = block_process_;  // channels[].process_stream (NaN without one)
  }
  if (state_->update(t_s, speed, process)) {
    state_changed_ = true;
    learn_started_ = false;  // the new state's learning clock starts when it has settled
    apply_state_levels();
    for (const auto& l : learned_) rules_[l.rule].restart_timers();
  }
}

bool ChannelMonitor::holding(std::size_t rule, double t_s) const {
  return rule_learned_[rule] != kNone && state_ &&
         state_->state() != OperatingStateMachine::kUnknown && !state_->settled(t_s);
}

void ChannelMonitor::learn(double t_s, std::span<const double> values) {
  const std::size_t s = state_->state();
  if (!running_ || suppressed_ || s == OperatingStateMachine::kUnknown || !state_->settled(t_s)) {
    learn_started_ = false;
    return;
  }
  const double dt = learn_started_ ? std::clamp(t_s - learn_t_s_, 0.0, kMaxLearnStepS) : 0.0;
  learn_started_ = true;
  learn_t_s_ = t_s;
  bool completed = false;
  for (auto& l : learned_) {
    const std::size_t ind = rule_indicator_[l.rule];
    if (ind < values.size() && l.per_state[s].add(values[ind], dt)) completed = true;
  }
  if (completed) {
    apply_state_levels();
    levels_changed_ = true;
  }
}

std::vector<BaselineRecord> ChannelMonitor::baseline_records() const {
  std::vector<BaselineRecord> out;
  for (std::size_t li = 0; li < learned_.size(); ++li) {
    for (std::size_t s = 0; s < learned_[li].per_state.size(); ++s) {
      auto r = learned_[li].per_state[s].record();
      r.indicator = learned_indicator(li);
      r.state = state_->name(s);
      out.push_back(std::move(r));
    }
  }
  return out;
}

std::size_t ChannelMonitor::restore_baselines(const std::vector<BaselineRecord>& records) {
  std::size_t taken = 0;
  for (const auto& r : records) {
    for (std::size_t li = 0; li < learned_.size(); ++li) {
      if (learned_indicator(li) != r.indicator) continue;
      for (std::size_t s = 0; s < learned_[li].per_state.size(); ++s) {
        if (state_->name(s) == r.state && learned_[li].per_state[s].restore(r)) ++taken;
      }
    }
  }
  apply_state_levels();
  levels_changed_ = true;
  return taken;
}

void ChannelMonitor::relearn() {
  for (auto& l : learned_) {
    for (auto& b : l.per_state) b.reset();
  }
  learn_started_ = false;
  apply_state_levels();
  levels_changed_ = true;
}

}  // namespace vibfuse::alarms
