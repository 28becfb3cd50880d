#pragma once
// One channel's condition monitoring: its indicator engine, its sensor-health alarms and its
// vibration alarms, with suppression on sensor faults and inhibition while the machine is stopped.
// Pure computation: no threads, no I/O, no logging; time is passed in (s, monotonic).

#include <array>
#include <cstdint>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "vibfuse/alarms/baseline.hpp"
#include "vibfuse/alarms/operating_state.hpp"
#include "vibfuse/alarms/settings.hpp"
#include "vibfuse/alarms/spectral.hpp"
#include "vibfuse/alarms/state_machine.hpp"
#include "vibfuse/indicators/engine.hpp"
#include "vibfuse/outputs/publisher.hpp"

namespace vibfuse::alarms {

/// Sensor-health alarms, first in every channel's alarm list (in this order).
enum Health : std::size_t {
  kStalled = 0,  ///< no fused block for stall_timeout_s
  kLowRateLost,  ///< block flagged degraded: the drift-free stream is missing
  kDriftRange,   ///< |drift estimate| beyond drift_max_m_s2
  kDisagree,     ///< stage-1 innovation RMS beyond innovation_gate_m_s2
  kClipping,     ///< block flagged clipped
  kFlatLine,     ///< window RMS below flat_line_rms_m_s2
  kTachoLost,    ///< the channel's tacho gave no pulse for its timeout_s (docs/orders.md)
  kHealthCount,
};

/// One state change of one alarm. Plain data.
struct Transition {
  std::size_t alarm = 0;  ///< index into ChannelMonitor::alarm_names()
  Level from = Level::normal;
  Level to = Level::normal;
  double value = 0.0;  ///< the value that caused it (NaN when inhibited or acknowledged)
  double t_s = 0.0;
  /// A spectral alarm: the frequency of the band's highest line when it changed, Hz (else NaN).
  double frequency_hz = std::numeric_limits<double>::quiet_NaN();
};

/// Counters of one monitor. Plain data.
struct MonitorCounters {
  std::uint64_t blocks = 0;
  std::uint64_t gaps = 0;                 ///< discontinuities that reset the indicator windows
  std::uint64_t transitions_dropped = 0;  ///< transition list overflowed (not drained)
};

/// Monitors one channel. Not thread-safe: one owner thread. The constructor validates the rules
/// against the indicators the engine computes and throws std::invalid_argument.
/// Two clocks: alarm delays run on the signal's own time (sample index / fs), so a replayed or
/// back-logged stream is judged exactly as live; only the stall check uses arrival time.
class ChannelMonitor {
 public:
  /// `engine` shares the indicator engine's workspace with the other channels of the owner
  /// thread and staggers its windows (indicators::EngineOptions).
  ChannelMonitor(const indicators::IndicatorSettings& ind, const AlarmsSettings& alarms,
                 double fs_hz, indicators::EngineOptions engine = {});

  /// A fused block of this channel, received at now_s (arrival, for the stall check).
  void on_block(const outputs::FusedBlock& block, double now_s);
  /// Periodic check for a stalled stream (call every ~100 ms).
  void tick(double now_s);
  /// Evaluates running condition, baselines and vibration alarms on one set of indicator values
  /// (same order as indicator_names()). on_block() calls it after each window.
  void evaluate(double t_s, std::span<const double> values);
  /// Releases every latched alarm whose condition is gone.
  void acknowledge_all(double t_s);
  /// Signal time at the end of the latest block, s (0 before the first); the time to stamp an
  /// operator's acknowledgement with, so its transitions sit on the channel's sample clock.
  [[nodiscard]] double signal_time_s() const { return static_cast<double>(expected_index_) / fs_; }

  /// Transitions since the last clear_transitions() (never allocates: bounded list).
  [[nodiscard]] std::span<const Transition> transitions() const { return transitions_; }
  void clear_transitions() { transitions_.clear(); }

  /// Health alarm names, then one per rule ("<indicator>").
  [[nodiscard]] const std::vector<std::string>& alarm_names() const { return alarm_names_; }
  [[nodiscard]] Level alarm_state(std::size_t i) const;
  [[nodiscard]] std::size_t alarm_count() const { return alarm_names_.size(); }
  /// Whether alarm i is a sensor-health alarm (else a vibration alarm).
  [[nodiscard]] bool is_health(std::size_t i) const { return i < kHealthCount; }
  /// Thresholds of alarm i (indicator's unit); nullptr for a sensor-health alarm, whose level is
  /// a 0/1 condition rather than an indicator value.
  /// nullptr too for a learned rule that has no levels yet (its state is still learning).
  [[nodiscard]] const AlarmLevels* levels(std::size_t i) const {
    return is_health(i) || i >= alarm_count() || !has_levels_[i - kHealthCount]
               ? nullptr
               : &rules_[i - kHealthCount].levels();
  }

  // --- Operating states and learned baselines (docs/alarms.md) ---
  /// Replaces where the speed is read (default: the engine's speed_search). Set before the
  /// first block; called on the owner thread once per indicator window.
  void set_speed_source(SpeedSource s) { speed_ = std::move(s); }
  /// Replaces where the process value is read (default: states.process_indicator, else the
  /// blocks' FusedBlock::process_value, the daemon's channels[].process_stream, or NaN).
  void set_process_source(ProcessSource s) { process_ = std::move(s); }
  /// The operating-state machine; nullptr without alarms.states.
  [[nodiscard]] const OperatingStateMachine* states() const { return state_ ? &*state_ : nullptr; }
  /// Name of the current operating state ("unknown" without states).
  [[nodiscard]] const std::string& state_name() const;
  /// True once after each state change, thresholds change or baseline completion (then
  /// cleared): the publisher refreshes its gauges and saves.
  [[nodiscard]] bool take_state_changed() { return std::exchange(state_changed_, false); }
  [[nodiscard]] bool take_levels_changed() { return std::exchange(levels_changed_, false); }
  /// Rules with learned levels: their count, alarm index, indicator and learner of state s.
  [[nodiscard]] std::size_t learned_count() const { return learned_.size(); }
  [[nodiscard]] std::size_t learned_alarm(std::size_t li) const {
    return kHealthCount + learned_[li].rule;
  }
  [[nodiscard]] const std::string& learned_indicator(std::size_t li) const {
    return names_[rule_indicator_[learned_[li].rule]];
  }
  [[nodiscard]] const BaselineLearner& learner(std::size_t li, std::size_t state) const {
    return learned_[li].per_state[state];
  }
  /// Every learner's state, for persistence.
  [[nodiscard]] std::vector<BaselineRecord> baseline_records() const;
  /// Takes over stored learners (matched by indicator and state name; a record whose state's
  /// ranges changed is refused). Returns how many were taken.
  std::size_t restore_baselines(const std::vector<BaselineRecord>& records);
  /// Forgets every learned baseline: learned rules fall back to their fixed levels (or wait).
  void relearn();

  [[nodiscard]] bool running() const { return running_; }
  /// A sensor fault is active: vibration alarms are held at normal.
  [[nodiscard]] bool suppressed() const { return suppressed_; }
  [[nodiscard]] std::span<const double> baselines() const { return baselines_; }
  [[nodiscard]] const indicators::ChannelEngine& engine() const { return engine_; }
  /// The engine's indicators, then one value per spectral band (spectral_<band>_<unit>).
  [[nodiscard]] const std::vector<std::string>& indicator_names() const { return names_; }
  /// Latest values, same order as indicator_names().
  [[nodiscard]] std::span<const double> values() const { return ext_; }
  /// The spectral bands; nullptr without alarms.spectral.
  [[nodiscard]] const SpectralBands* spectral() const { return spectral_ ? &*spectral_ : nullptr; }
  [[nodiscard]] const MonitorCounters& counters() const { return counters_; }

 private:
  void record(std::size_t alarm, Level from, Level to, double value, double t);
  /// Thresholds of every learned rule for the current state.
  void apply_state_levels();
  void learn(double t_s, std::span<const double> values);
  void setup_learned(const indicators::IndicatorSettings& ind,
                     const std::vector<RuleSettings>& rules);
  void update_state(double t_s, std::span<const double> values);
  /// A learned rule while the state is changing or settling: neither judged nor inhibited.
  [[nodiscard]] bool holding(std::size_t rule, double t_s) const;

  struct Learned {
    std::size_t rule = 0;  // index into rules_
    LearnedSettings cfg;
    std::optional<ZoneBoundaries> zones;
    AlarmLevels fixed;  // configured levels (timing and hysteresis always from here)
    bool has_fixed = false;
    std::vector<BaselineLearner> per_state;
  };
  void health(std::size_t which, double t, bool fault);

  indicators::ChannelEngine engine_;
  AlarmsSettings cfg_;
  double fs_;
  std::vector<std::string> alarm_names_;
  std::vector<AlarmStateMachine> health_;
  std::vector<AlarmStateMachine> rules_;
  std::vector<std::size_t> rule_indicator_;  // index into the engine's values
  std::vector<bool> has_levels_;             // per rule: thresholds in effect (else waiting)
  std::vector<std::string> names_;           // engine names + spectral values
  std::vector<double> ext_;                  // engine values + spectral values
  std::optional<SpectralBands> spectral_;
  std::vector<std::size_t> rule_spectral_;  // per rule: spectral band or npos
  std::vector<std::size_t> rule_learned_;   // per rule: index into learned_ or npos
  std::optional<OperatingStateMachine> state_;
  std::optional<std::size_t> process_indicator_;
  SpeedSource speed_;
  ProcessSource process_;
  double block_process_ = std::numeric_limits<double>::quiet_NaN();  // latest block's
  std::vector<Learned> learned_;
  bool state_changed_ = false;
  bool levels_changed_ = false;
  double learn_t_s_ = 0.0;
  bool learn_started_ = false;
  std::size_t running_indicator_ = 0;
  bool running_ = false;
  bool running_by_indicator_ = false;
  bool running_by_speed_ = true;  // no min_speed_hz: the speed never stops the machine
  bool suppressed_ = false;
  std::vector<double> baselines_;
  double baseline_t_s_ = 0.0;
  bool baseline_started_ = false;
  double last_block_s_ = 0.0;
  bool seen_block_ = false;
  std::int64_t expected_index_ = 0;
  std::vector<Transition> transitions_;
  MonitorCounters counters_;
};

}  // namespace vibfuse::alarms
