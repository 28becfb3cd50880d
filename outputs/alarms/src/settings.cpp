#include "vibfuse/alarms/settings.hpp"

namespace vibfuse::alarms {

using config::Context;
using config::Schema;

IsoZones iso_10816_3_zones(int group, bool rigid) {
  if (group == 1) return rigid ? IsoZones{2.3, 4.5, 7.1} : IsoZones{3.5, 7.1, 11.0};
  return rigid ? IsoZones{1.4, 2.8, 4.5} : IsoZones{2.3, 4.5, 7.1};
}

const Schema<Iso10816Settings>& Iso10816Settings::schema() {
  static const Schema<Iso10816Settings> s = [] {
    Schema<Iso10816Settings> i("iso_10816_3");
    i.field("group", &Iso10816Settings::group,
            {.doc = "Machine group: 1 large (300 kW-50 MW), 2 medium (15-300 kW).",
             .min = 1,
             .max = 2})
        .field("foundation", &Iso10816Settings::foundation,
               {.doc = "Support.", .choices = {"rigid", "flexible"}});
    return i;
  }();
  return s;
}

AlarmLevels RuleSettings::levels() const {
  AlarmLevels l;
  if (iso_10816_3) {
    const auto z = iso_10816_3_zones(iso_10816_3->group, iso_10816_3->foundation == "rigid");
    l.alert = z.bc;
    l.danger = z.cd;
  }
  if (alert) l.alert = *alert;
  if (danger) l.danger = *danger;
  l.hysteresis = hysteresis;
  l.on_delay_s = on_delay_s;
  l.off_delay_s = off_delay_s;
  l.latch = latch;
  return l;
}

const Schema<RuleSettings>& RuleSettings::schema() {
  static const Schema<RuleSettings> s = [] {
    Schema<RuleSettings> r("rule");
    r.field("indicator", &RuleSettings::indicator,
            {.doc = "Indicator name as published (e.g. velocity_rms_mm_s).", .required = true})
        .field("alert", &RuleSettings::alert,
               {.doc = "Alert level, indicator's unit.", .positive = true})
        .field("danger", &RuleSettings::danger,
               {.doc = "Danger level, indicator's unit.", .positive = true})
        .field("iso_10816_3", &RuleSettings::iso_10816_3,
               {.doc = "Take alert/danger from ISO 10816-3 zones B/C and C/D."})
        .field("hysteresis", &RuleSettings::hysteresis,
               {.doc = "Clears below level*(1-hysteresis).", .min = 0.0, .max = 0.9})
        .field("on_delay_s", &RuleSettings::on_delay_s, {.doc = "On-delay, s.", .min = 0.0})
        .field("off_delay_s", &RuleSettings::off_delay_s, {.doc = "Off-delay, s.", .min = 0.0})
        .field("latch", &RuleSettings::latch, {.doc = "Stay raised until acknowledged."})
        .field("learned", &RuleSettings::learned,
               {.doc = "Levels from the baseline learnt in each operating state."})
        .check([](const RuleSettings& v, const YAML::Node& n, const Context& c) {
          if (!v.alert && !v.iso_10816_3 && !v.learned)
            c.error(n, "needs alert (or iso_10816_3, or learned)");
          if (v.learned && v.learned->method == "iso_20816" &&
              !zone_boundaries(*v.learned, v.indicator))
            c.error(n,
                    "learned.method iso_20816 needs zone_bc and zone_cd (or iso_group for "
                    "velocity_rms_mm_s)");
          if (v.iso_10816_3 && v.indicator != "velocity_rms_mm_s")
            c.error(n, "iso_10816_3 thresholds apply to velocity_rms_mm_s only");
          const auto l = v.levels();
          if (v.has_fixed() && l.danger && *l.danger <= l.alert)
            c.error(n, "danger must be above alert");
        });
    return r;
  }();
  return s;
}

const Schema<RunningSettings>& RunningSettings::schema() {
  static const Schema<RunningSettings> s = [] {
    Schema<RunningSettings> r("running");
    r.field("indicator", &RunningSettings::indicator, {.doc = "Indicator that tells running."})
        .field("threshold", &RunningSettings::threshold,
               {.doc = "Running at or above this (indicator's unit); stopped below 80 % of it.",
                .min = 0.0})
        .field("min_speed_hz", &RunningSettings::min_speed_hz,
               {.doc = "Also require the shaft speed (indicators.shaft_speed_hz, measured with "
                       "speed_search) at or above this, Hz.",
                .positive = true});
    return r;
  }();
  return s;
}

const Schema<HealthSettings>& HealthSettings::schema() {
  static const Schema<HealthSettings> s = [] {
    Schema<HealthSettings> h("health");
    h.field("stall_timeout_s", &HealthSettings::stall_timeout_s,
            {.doc = "No block for this long: stream_stalled, s.", .positive = true})
        .field("drift_max_m_s2", &HealthSettings::drift_max_m_s2,
               {.doc = "|drift| above this: drift_out_of_range, m/s^2.", .positive = true})
        .field("innovation_gate_m_s2", &HealthSettings::innovation_gate_m_s2,
               {.doc = "Innovation RMS above this: sensors_disagree, m/s^2.", .positive = true})
        .field("flat_line_rms_m_s2", &HealthSettings::flat_line_rms_m_s2,
               {.doc = "Window RMS below this: flat_line, m/s^2.", .min = 0.0})
        .field("off_delay_s", &HealthSettings::off_delay_s,
               {.doc = "A health fault clears after this long without it, s.", .min = 0.0});
    return h;
  }();
  return s;
}

const Schema<AlarmsSettings>& AlarmsSettings::schema() {
  static const Schema<AlarmsSettings> s = [] {
    Schema<AlarmsSettings> a("alarms");
    a.field("iso_10816_3", &AlarmsSettings::iso_10816_3,
            {.doc = "Default velocity_rms_mm_s alarm from ISO 10816-3 (unless a rule names it)."})
        .field("rules", &AlarmsSettings::rules, {.doc = "Vibration alarms."})
        .field("running", &AlarmsSettings::running, {.doc = "Running condition."})
        .field("health", &AlarmsSettings::health, {.doc = "Sensor-health checks."})
        .field("baseline_time_constant_s", &AlarmsSettings::baseline_time_constant_s,
               {.doc = "Baseline exponential-mean time constant, s.", .positive = true})
        .field("states", &AlarmsSettings::states,
               {.doc = "Operating states (speed and process-value ranges, minimum dwell)."})
        .field("baselines", &AlarmsSettings::baselines,
               {.doc = "Learning period and persistence of learned baselines."})
        .field("spectral", &AlarmsSettings::spectral,
               {.doc = "Spectral alarms: highest line of a band (Hz or orders) of a spectrum."})
        .check([](const AlarmsSettings& v, const YAML::Node& n, const Context& c) {
          for (const auto& r : v.rules) {
            if (r.learned && !v.states)
              c.error(n,
                      "rule '" + r.indicator + "' has learned levels but alarms.states is missing");
          }
          for (const auto& b : v.spectral) {
            if (b.learned && !v.states)
              c.error(n, "spectral band '" + b.name +
                             "' has learned levels but alarms.states is missing");
          }
        });
    return a;
  }();
  return s;
}

const Schema<WebhookSettings>& WebhookSettings::schema() {
  static const Schema<WebhookSettings> s = [] {
    Schema<WebhookSettings> w("webhook");
    w.field("url", &WebhookSettings::url,
            {.doc = "http://host[:port]/path, e.g. http://alertmanager:9093/api/v2/alerts.",
             .required = true})
        .field("timeout_s", &WebhookSettings::timeout_s,
               {.doc = "Per attempt, s.", .positive = true})
        .field("max_attempts", &WebhookSettings::max_attempts,
               {.doc = "Attempts per batch.", .min = 1, .max = 100})
        .field("backoff_s", &WebhookSettings::backoff_s,
               {.doc = "First retry delay (doubled each retry), s.", .min = 0.0})
        .field("backoff_max_s", &WebhookSettings::backoff_max_s,
               {.doc = "Largest retry delay, s.", .min = 0.0})
        .field("queue_capacity", &WebhookSettings::queue_capacity,
               {.doc = "Alerts waiting to be sent; full: dropped and counted.",
                .min = 1,
                .max = 100000})
        .field("resend_period_s", &WebhookSettings::resend_period_s,
               {.doc = "Active alarms are re-sent this often, s.", .positive = true})
        .check([](const WebhookSettings& v, const YAML::Node& n, const Context& c) {
          if (v.url.rfind("http://", 0) != 0)
            c.error(n, "url must start with http:// (HTTPS is not supported; use a local proxy)");
        });
    return w;
  }();
  return s;
}

const Schema<MonitoringSettings>& MonitoringSettings::schema() {
  static const Schema<MonitoringSettings> s = [] {
    Schema<MonitoringSettings> m("monitoring");
    m.field("indicators", &MonitoringSettings::indicators, {.doc = "Indicator settings."})
        .field("alarms", &MonitoringSettings::alarms, {.doc = "Alarm settings."})
        .field("webhook", &MonitoringSettings::webhook, {.doc = "Optional alert webhook."})
        .field(
            "captures", &MonitoringSettings::captures,
            {.doc = "Captures asked of the recorder: interval, state change, indicator change."});
    return m;
  }();
  return s;
}

}  // namespace vibfuse::alarms
