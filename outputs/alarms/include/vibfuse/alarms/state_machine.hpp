#pragma once
// The two-level alarm state machine: hysteresis, on-delay, off-delay, optional latch.
// Pure computation, no allocation; time is passed in (s, any monotonic origin).

#include <cstdint>
#include <optional>

namespace vibfuse::alarms {

/// Alarm state, also the value of the vibfuse_alarm_state gauge.
enum class Level : std::uint8_t { normal = 0, alert = 1, danger = 2 };

[[nodiscard]] const char* to_string(Level l);

/// Thresholds and timing of one alarm. Units are the indicator's. Plain data.
struct AlarmLevels {
  double alert = 0.0;
  std::optional<double> danger;  ///< none: single-level alarm
  /// A level clears only once the value falls below level * (1 - hysteresis) (relative).
  double hysteresis = 0.1;
  double on_delay_s = 0.0;   ///< a level must hold this long before it is raised, s
  double off_delay_s = 0.0;  ///< the value must stay below it this long before it clears, s
  bool latch = false;        ///< once raised, it stays until acknowledge()
};

/// One alarm's state machine. Not thread-safe: one owner thread.
class AlarmStateMachine {
 public:
  explicit AlarmStateMachine(const AlarmLevels& levels) : cfg_(levels) {}

  /// Evaluates one value at time t_s. Non-finite values are ignored (state and timers untouched).
  /// Returns true when the state changed.
  bool update(double t_s, double value);
  /// The condition cannot be judged (sensor fault, machine stopped): timers are cleared and an
  /// unlatched alarm returns to normal at once. Returns true when the state changed.
  bool inhibit();
  /// Releases a latched alarm: it falls to the level the last value supports (no off-delay).
  /// Returns true when the state changed.
  bool acknowledge();
  /// Forgets pending on/off-delay timers but keeps the state (after a gap in the data, time
  /// without data must not count as time the condition held).
  void restart_timers();
  /// Replaces the thresholds (a learnt baseline completed, the operating state changed); the
  /// state and timers are kept and the next update() judges against the new levels.
  void set_levels(const AlarmLevels& levels) { cfg_ = levels; }

  [[nodiscard]] Level state() const { return state_; }
  [[nodiscard]] const AlarmLevels& levels() const { return cfg_; }

 private:
  [[nodiscard]] Level candidate(double value) const;

  AlarmLevels cfg_;
  Level state_ = Level::normal;
  Level last_candidate_ = Level::normal;
  // Since when the value has supported each level above the state (empty = not pending), s.
  std::optional<double> up_since_[3];
  std::optional<double> down_since_;
};

}  // namespace vibfuse::alarms
