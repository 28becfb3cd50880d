#pragma once
// Settings of the alarms and of the monitoring publisher (docs/alarms.md).

#include <optional>
#include <string>
#include <vector>

#include "vibfuse/alarms/baseline.hpp"
#include "vibfuse/alarms/capture_triggers.hpp"
#include "vibfuse/alarms/operating_state.hpp"
#include "vibfuse/alarms/spectral.hpp"
#include "vibfuse/alarms/state_machine.hpp"
#include "vibfuse/config/schema.hpp"
#include "vibfuse/indicators/settings.hpp"

namespace vibfuse::alarms {

/// ISO 10816-3 machine classification, for default velocity thresholds. Plain data.
struct Iso10816Settings {
  int group = 1;                     ///< 1: large (300 kW .. 50 MW), 2: medium (15 .. 300 kW)
  std::string foundation = "rigid";  ///< rigid or flexible
  static const config::Schema<Iso10816Settings>& schema();
};

/// ISO 10816-3 zone boundaries of broadband velocity RMS (10-1000 Hz), mm/s.
struct IsoZones {
  double ab = 0, bc = 0, cd = 0;
};
/// Zone boundaries of ISO 10816-3:2009, Annex A, Tables A.1 (group 1) and A.2 (group 2).
IsoZones iso_10816_3_zones(int group, bool rigid);

/// One vibration alarm on one indicator (name as published, unit suffix included). Plain data.
struct RuleSettings {
  std::string indicator;
  std::optional<double> alert;   ///< indicator's unit
  std::optional<double> danger;  ///< indicator's unit
  /// Thresholds from ISO 10816-3 (only for velocity_rms_mm_s): alert = B/C, danger = C/D.
  std::optional<Iso10816Settings> iso_10816_3;
  double hysteresis = 0.1;
  double on_delay_s = 5.0;
  double off_delay_s = 10.0;
  bool latch = false;
  /// Levels learnt per operating state (alarms.states); the fixed ones above, if any, apply
  /// until a state's baseline is learnt (without them the rule waits).
  std::optional<LearnedSettings> learned;
  static const config::Schema<RuleSettings>& schema();
  /// The thresholds in effect (explicit values win over the ISO ones).
  [[nodiscard]] AlarmLevels levels() const;
  /// Whether fixed thresholds are configured (alert or iso_10816_3).
  [[nodiscard]] bool has_fixed() const { return alert.has_value() || iso_10816_3.has_value(); }
};

/// When is the machine running: an indicator above a threshold (with 20 % hysteresis).
struct RunningSettings {
  std::string indicator = "velocity_rms_mm_s";
  double threshold = 0.3;  ///< indicator's unit
  /// Also require the shaft speed (indicators.shaft_speed_hz, measured with speed_search) to be
  /// at least this, Hz; a window without a measured speed leaves the decision as it was.
  std::optional<double> min_speed_hz;
  static const config::Schema<RunningSettings>& schema();
};

/// Sensor-health checks of each channel. Plain data.
struct HealthSettings {
  double stall_timeout_s = 2.0;       ///< no fused block for this long: stream stalled
  double drift_max_m_s2 = 20.0;       ///< |drift estimate| above this is implausible
  double innovation_gate_m_s2 = 2.0;  ///< stage-1 innovation RMS above this: sensors disagree
  double flat_line_rms_m_s2 = 1e-6;   ///< window acceleration RMS below this: flat line
  double off_delay_s = 5.0;           ///< a health fault clears after this long without it
  static const config::Schema<HealthSettings>& schema();
};

/// Everything the alarms need. Plain data.
struct AlarmsSettings {
  /// When no rule names velocity_rms_mm_s, one is added with these ISO thresholds.
  Iso10816Settings iso_10816_3;
  std::vector<RuleSettings> rules;
  RunningSettings running;
  HealthSettings health;
  /// Time constant of the per-indicator baseline (exponential mean learnt while running), s.
  double baseline_time_constant_s = 3600.0;
  /// Operating states of the machine; rules with `learned` learn one baseline per state.
  std::optional<StatesSettings> states;
  BaselineSettings baselines;
  /// Spectral alarms: the highest line of a band (Hz or orders) of a spectrum.
  std::vector<SpectralBandSettings> spectral;
  static const config::Schema<AlarmsSettings>& schema();
};

/// The webhook receiver (Alertmanager /api/v2/alerts or anything accepting that JSON).
struct WebhookSettings {
  std::string url;         ///< http://host[:port]/path (plain HTTP)
  double timeout_s = 2.0;  ///< per attempt (connect + send + response), s
  int max_attempts = 5;    ///< attempts per batch before it is given up (counted)
  double backoff_s = 0.5;  ///< wait after the first failure, doubled each time, s
  double backoff_max_s = 30.0;
  int queue_capacity = 256;       ///< alerts waiting; when full new ones are dropped (counted)
  double resend_period_s = 60.0;  ///< active alarms are re-sent this often; endsAt = now + 4x
  static const config::Schema<WebhookSettings>& schema();
};

/// Settings of the "monitoring" publisher: indicators, alarms, optional webhook.
struct MonitoringSettings {
  indicators::IndicatorSettings indicators;
  AlarmsSettings alarms;
  std::optional<WebhookSettings> webhook;
  /// Captures asked of the recorder beyond alarms (interval, state change, indicator change).
  std::optional<CaptureTriggerSettings> captures;
  static const config::Schema<MonitoringSettings>& schema();
};

}  // namespace vibfuse::alarms
