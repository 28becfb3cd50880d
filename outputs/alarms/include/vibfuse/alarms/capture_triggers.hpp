#pragma once
// When the monitoring publisher asks the recorder for a capture beyond alarms (docs/recorder.md,
// "Triggered captures"): every interval_s, on an operating-state change, and when an indicator
// moved by more than indicator_change_pct since the last capture. Pure computation, no
// allocation after construction; time is signal time, s.

#include <optional>
#include <span>
#include <string>
#include <vector>

#include "vibfuse/config/schema.hpp"

namespace vibfuse::alarms {

/// Settings of the triggered captures. Plain data; immutable after parsing.
struct CaptureTriggerSettings {
  double interval_s = 0.0;  ///< 0: off
  bool on_state_change = false;
  double indicator_change_pct = 0.0;  ///< 0: off
  /// Indicators watched for change and written into every capture's sidecar.
  std::vector<std::string> indicators = {"velocity_rms_mm_s"};
  static const config::Schema<CaptureTriggerSettings>& schema();
};

/// Decides the captures of one channel. Not thread-safe: one owner thread.
class CaptureTriggers {
 public:
  /// Throws std::invalid_argument for an indicator the channel does not compute.
  CaptureTriggers(CaptureTriggerSettings s, const std::vector<std::string>& indicator_names);
  /// After an indicator window at t_s: the trigger that fires ("state_change", "interval",
  /// "indicator_change"), or nullptr. A firing trigger resets the interval and the reference
  /// values of the change trigger.
  const char* on_window(double t_s, bool state_changed, std::span<const double> values);
  /// Indices (into the indicator values) of the sidecar's indicators.
  [[nodiscard]] const std::vector<std::size_t>& indicators() const { return idx_; }

 private:
  void mark(double t_s, std::span<const double> values);
  CaptureTriggerSettings cfg_;
  std::vector<std::size_t> idx_;
  std::vector<double> ref_;
  std::optional<double> last_s_;
};

}  // namespace vibfuse::alarms
