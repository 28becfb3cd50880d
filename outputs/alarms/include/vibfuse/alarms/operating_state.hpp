#pragma once
// Operating states of a machine (docs/alarms.md, "Operating states"): named ranges of shaft speed
// and, optionally, of a process value (load, motor current), with a minimum dwell so that a
// speed dithering at a range edge does not flap. Pure computation, no allocation after
// construction; time is passed in (s, signal time).

#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "vibfuse/config/schema.hpp"

namespace vibfuse::alarms {

/// One named state: the ranges [min, max) its inputs must lie in (an absent bound is open).
/// Plain data; immutable after parsing.
struct StateSettings {
  std::string name;
  std::optional<double> min_speed_hz;  ///< shaft speed, Hz
  std::optional<double> max_speed_hz;
  std::optional<double> min_process;  ///< process value, its own unit (StatesSettings::process_*)
  std::optional<double> max_process;
  static const config::Schema<StateSettings>& schema();
  /// Whether the inputs lie in this state's ranges (a needed input that is NaN never matches).
  [[nodiscard]] bool matches(double speed_hz, double process) const;
  /// The ranges as text; a stored baseline learnt under other ranges is not reused.
  [[nodiscard]] std::string fingerprint() const;
};

/// The states of one machine. Plain data; immutable after parsing.
struct StatesSettings {
  std::vector<StateSettings> list;  ///< the first state whose ranges match is the candidate
  /// A candidate must hold this long before the state changes (hysteresis), s.
  double min_dwell_s = 10.0;
  /// After a change, learnt levels are judged (and learnt) only this much later, so indicator
  /// windows that straddle the change count for neither state, s.
  double settle_s = 2.0;
  /// Where the process value comes from: one of the channel's own indicators (e.g. the RMS of
  /// a gear-mesh band, which follows the load). Absent: no process value (NaN) unless the host
  /// plugs one in (ChannelMonitor::set_process_source).
  std::optional<std::string> process_indicator;
  static const config::Schema<StatesSettings>& schema();
};

/// Name of the state before any has been decided or when no range matches.
inline constexpr const char* kUnknownState = "unknown";

/// Decides the operating state of one machine from its inputs. Not thread-safe: one owner thread.
class OperatingStateMachine {
 public:
  static constexpr std::size_t kUnknown = std::numeric_limits<std::size_t>::max();

  explicit OperatingStateMachine(StatesSettings s);

  /// One decision at signal time t_s. A non-finite speed (no line found, no tacho pulse) decides
  /// nothing: state and pending candidate are kept. Returns true when the state changed.
  bool update(double t_s, double speed_hz, double process);
  /// Current state (kUnknown before the first dwell completed or when no range matches).
  [[nodiscard]] std::size_t state() const { return state_; }
  /// Name of state i (kUnknownState for kUnknown).
  [[nodiscard]] const std::string& name(std::size_t i) const;
  [[nodiscard]] const std::string& state_name() const { return name(state_); }
  [[nodiscard]] std::size_t count() const { return cfg_.list.size(); }
  /// The state is known, no other candidate is pending and settle_s has passed since it began.
  [[nodiscard]] bool settled(double t_s) const;
  /// State changes so far.
  [[nodiscard]] std::uint64_t transitions() const { return transitions_; }
  [[nodiscard]] const StatesSettings& settings() const { return cfg_; }

 private:
  StatesSettings cfg_;
  std::string unknown_ = kUnknownState;
  std::size_t state_ = kUnknown;
  std::size_t pending_ = kUnknown;
  double pending_since_s_ = 0.0;
  bool has_pending_ = false;
  double since_s_ = 0.0;
  std::uint64_t transitions_ = 0;
};

/// Where a monitor reads the shaft speed, Hz (NaN = not measured this window). The default reads
/// the indicator engine's speed_search; a tachometer (issue 13) plugs in here.
using SpeedSource = std::function<double()>;
/// Where a monitor reads the process value (its own unit; NaN = unknown).
using ProcessSource = std::function<double()>;

}  // namespace vibfuse::alarms
