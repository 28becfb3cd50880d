// The daemon's configuration model: the section schemas (keys, types, bounds, docs; unknown keys
// rejected by config::Schema) and the mapping of a channel's section onto fusion::ChannelParams.
// The cross-checks between sections (load_config) are in config.cpp.
#include <algorithm>

#include "vibfuse/daemon/config.hpp"

namespace vibfuse::daemon {

using config::Context;
using config::Schema;

const Schema<CalibrationConfig>& CalibrationConfig::schema() {
  static const auto s =
      Schema<CalibrationConfig>("calibration")
          .field("sensitivity", &CalibrationConfig::sensitivity,
                 {.doc = "Raw units per stream unit (e.g. V/g).", .positive = true})
          .field("offset", &CalibrationConfig::offset,
                 {.doc = "Raw zero offset, raw units, subtracted first."})
          .field("sign", &CalibrationConfig::sign,
                 {.doc = "+1, or -1 for a sensor mounted on the opposite axis."})
          .check([](const CalibrationConfig& c, const YAML::Node& map, const Context& ctx) {
            if (c.sign != 1.0 && c.sign != -1.0) {
              ctx.child("sign").error(map["sign"], "must be 1 or -1");
            }
          });
  return s;
}

const Schema<StreamConfig>& StreamConfig::schema() {
  static const auto s =
      Schema<StreamConfig>("stream")
          .field("name", &StreamConfig::name, {.doc = "Stream name.", .required = true})
          .field("unit", &StreamConfig::unit,
                 {.doc = "Unit of the calibrated value.", .choices = {"g", "m/s2"}})
          .field("rate_hz", &StreamConfig::rate_hz,
                 {.doc = "Nominal sample rate, Hz.", .required = true, .positive = true})
          .field("calibration", &StreamConfig::calibration, {.doc = "Raw to unit conversion."})
          .field("queue_blocks", &StreamConfig::queue_blocks,
                 {.doc = "Depth of the stream's ring to the fusion thread, blocks.",
                  .min = 2,
                  .max = 65536})
          .field("kind", &StreamConfig::kind,
                 {.doc = "`samples` (a sensor) or `pulses` (a tacho: pulse positions as sample "
                         "indices at rate_hz; docs/orders.md).",
                  .choices = {"samples", "pulses"}})
          .field("tacho", &StreamConfig::tacho,
                 {.doc = "kind pulses: pulses_per_rev and the pulse checks (docs/orders.md)."})
          .check([](const StreamConfig& v, const YAML::Node& n, const Context& c) {
            if (v.tacho && v.kind != "pulses") {
              c.child("tacho").error(n["tacho"], "only for a stream of kind: pulses");
            }
          });
  return s;
}

const Schema<SourceConfig>& SourceConfig::schema() {
  static const auto s =
      Schema<SourceConfig>("source")
          .field("name", &SourceConfig::name, {.doc = "Source name.", .required = true})
          .field("type", &SourceConfig::type,
                 {.doc = "Plugin type (simulated, modbus, can, ...).", .required = true})
          .field("settings", &SourceConfig::settings,
                 {.doc = "Plugin settings, validated by the plugin (docs/plugins)."})
          .field("backoff", &SourceConfig::backoff, {.doc = "Restart backoff."});
  return s;
}

const Schema<DriftConfig>& DriftConfig::schema() {
  static const auto s =
      Schema<DriftConfig>("drift")
          .field("method", &DriftConfig::method,
                 {.doc = "Stage-1 design.",
                  .choices = {"faithful", "local_poly", "complementary", "none"}})
          .field("order_q", &DriftConfig::order_q,
                 {.doc = "Polynomial order q.", .min = 1, .max = 5})
          .field("faithful_q1", &DriftConfig::faithful_q1,
                 {.doc = "faithful: Q1 diagonal per low-rate step.", .min = 0})
          .field("process_noise_per_s", &DriftConfig::process_noise_per_s,
                 {.doc = "local_poly: white-noise intensity on the q-th drift derivative, "
                         "(unit/s^q)^2 per s.",
                  .min = 0})
          .field("anchor_period_s", &DriftConfig::anchor_period_s,
                 {.doc = "local_poly: re-anchoring period, s.", .positive = true})
          .field("observation", &DriftConfig::observation,
                 {.doc = "What stage 1 observes: the piezo window mean against the filtered "
                         "quartz (window), the paper's point difference (point), or auto "
                         "(point for faithful, window otherwise).",
                  .choices = {"auto", "window", "point"}})
          .field("observation_var", &DriftConfig::observation_var,
                 {.doc = "R1 = sigma1^2 + sigma2^2 of the point difference, (m/s^2)^2; window "
                         "mode splits it with sigma2^2 = denoise.measurement_var.",
                  .positive = true})
          .field("quartz_corner_hz", &DriftConfig::quartz_corner_hz,
                 {.doc = "window: the quartz channel's own low-pass corner, Hz, modelled on the "
                         "piezo before its window (0: flat to fs1/2).",
                  .min = 0})
          .field("quartz_order", &DriftConfig::quartz_order,
                 {.doc = "window: Butterworth order of that response (even).", .min = 2, .max = 8})
          .field("initial_var", &DriftConfig::initial_var,
                 {.doc = "Initial covariance diagonal.", .positive = true})
          .field("crossover_hz", &DriftConfig::crossover_hz,
                 {.doc = "complementary: crossover frequency, Hz.", .positive = true})
          .field("crossover_order", &DriftConfig::crossover_order,
                 {.doc = "complementary: Butterworth order (even).", .min = 2, .max = 8});
  return s;
}

const Schema<DenoiseConfig>& DenoiseConfig::schema() {
  static const auto s =
      Schema<DenoiseConfig>("denoise")
          .field("method", &DenoiseConfig::method,
                 {.doc = "Stage-2 design.",
                  .choices = {"faithful_window", "steady_state", "full_covariance", "none"}})
          .field("order_p", &DenoiseConfig::order_p,
                 {.doc = "Linear-prediction order p.", .min = 1, .max = 8})
          .field("signal_bandwidth_hz", &DenoiseConfig::signal_bandwidth_hz,
                 {.doc = "Band of the vibration to keep, Hz; 0 (default) keeps the whole band "
                         "(stage 2 passes the signal through).",
                  .min = 0})
          .field("signal_rms", &DenoiseConfig::signal_rms,
                 {.doc = "Expected signal RMS in that band, m/s^2.", .positive = true})
          .field("measurement_var", &DenoiseConfig::measurement_var,
                 {.doc = "High-rate measurement noise variance, (m/s^2)^2.", .positive = true})
          .field("faithful_process_var", &DenoiseConfig::faithful_process_var,
                 {.doc = "faithful_window: prediction-error variance Q, (m/s^2)^2.",
                  .positive = true});
  return s;
}

const Schema<FusionConfig>& FusionConfig::schema() {
  static const auto s =
      Schema<FusionConfig>("fusion")
          .field("method", &FusionConfig::method,
                 {.doc = "joint: one estimator over both streams (default); two_stage: the "
                         "paper's drift stage then denoiser (docs/fusion.md).",
                  .choices = {"joint", "two_stage"}})
          .field("lag_s", &FusionConfig::lag_s,
                 {.doc = "joint: fixed output lag, s, a whole number of high-rate samples; 0 = "
                         "causal. The lag buys the quartz's low-band noise (docs/fusion.md).",
                  .min = 0,
                  .max = 1})
          .field("noise_window_s", &FusionConfig::noise_window_s,
                 {.doc = "joint: window over which both sensors' noise densities are estimated "
                         "from the innovations, s (0: off); vibfuse_channel_sensor_noise_density.",
                  .min = 0})
          .field("noise", &FusionConfig::noise,
                 {.doc = "joint: sensor noise levels the filter runs with: config "
                         "(drift.observation_var, denoise.measurement_var) or auto (the "
                         "estimates of each noise window, adopted once they move > 10 %).",
                  .choices = {"config", "auto"}})
          .field("drift", &FusionConfig::drift, {.doc = "Stage 1: drift estimation."})
          .field("denoise", &FusionConfig::denoise, {.doc = "Stage 2: denoising."});
  return s;
}

const Schema<ChannelConfig>& ChannelConfig::schema() {
  static const auto s =
      Schema<ChannelConfig>("channel")
          .field("name", &ChannelConfig::name, {.doc = "Channel name.", .required = true})
          .field("high", &ChannelConfig::high,
                 {.doc = "High-rate (piezo) stream name.", .required = true})
          .field("low", &ChannelConfig::low,
                 {.doc = "Low-rate (quartz) stream name.", .required = true})
          .field("ratio", &ChannelConfig::ratio,
                 {.doc = "rate_hz of high / rate_hz of low; must be that exact integer.",
                  .required = true,
                  .min = 1})
          .field("labels", &ChannelConfig::labels,
                 {.doc = "Static labels added to the channel's metrics (machine, point, axis, "
                         "...)."})
          .field("fusion", &ChannelConfig::fusion, {.doc = "Fusion settings."})
          .field(
              "degraded_after_periods", &ChannelConfig::degraded_after_periods,
              {.doc = "Degraded after this many low-rate periods without a low sample.", .min = 1})
          .field("max_low_delay_s", &ChannelConfig::max_low_delay_s,
                 {.doc = "How late a low-rate sample may arrive and still be paired, s.",
                  .max = 10,
                  .positive = true})
          .field("tacho", &ChannelConfig::tacho,
                 {.doc = "The kind: pulses stream of this channel's shaft (order tracking, "
                         "docs/orders.md); pulse positions on the high stream's clock."})
          .field("process_stream", &ChannelConfig::process_stream,
                 {.doc = "A low-rate stream fused by no channel (e.g. a Modbus load or motor "
                         "current register) whose latest value is the process value of this "
                         "channel's operating states (docs/alarms.md); unknown (NaN) after 10 "
                         "of its periods, at least 2 s, without a sample."});
  return s;
}

const Schema<MetricsConfig>& MetricsConfig::schema() {
  static const auto s = Schema<MetricsConfig>("metrics").field(
      "window_s", &MetricsConfig::window_s,
      {.doc = "Window of the fused RMS and peak gauges, s.", .positive = true});
  return s;
}

const Schema<PublisherConfig>& PublisherConfig::schema() {
  static const auto s =
      Schema<PublisherConfig>("publisher")
          .field("name", &PublisherConfig::name, {.doc = "Publisher name.", .required = true})
          .field("type", &PublisherConfig::type, {.doc = "Publisher type.", .required = true})
          .field("settings", &PublisherConfig::settings, {.doc = "Publisher settings."})
          .field("queue_blocks", &PublisherConfig::queue_blocks,
                 {.doc = "Depth of this publisher's ring of fused blocks.", .min = 2, .max = 65536})
          .field("backoff", &PublisherConfig::backoff, {.doc = "Restart backoff."});
  return s;
}

const Schema<OutputsConfig>& OutputsConfig::schema() {
  static const auto s =
      Schema<OutputsConfig>("outputs")
          .field("metrics", &OutputsConfig::metrics,
                 {.doc = "The daemon's own series (served at /metrics, section http)."})
          .field("publishers", &OutputsConfig::publishers, {.doc = "Publisher instances."});
  return s;
}

const Schema<LoggingConfig>& LoggingConfig::schema() {
  static const auto s =
      Schema<LoggingConfig>("logging")
          .field("level", &LoggingConfig::level,
                 {.doc = "Minimum level.",
                  .choices = {"trace", "debug", "info", "warn", "error", "critical", "off"}})
          .field("journal", &LoggingConfig::journal,
                 {.doc = "Log to the systemd journal: auto (when started by systemd), on, off.",
                  .choices = {"auto", "on", "off"}});
  return s;
}

const Schema<DaemonConfig>& DaemonConfig::schema() {
  static const auto s =
      Schema<DaemonConfig>("vibfused")
          .field("sources", &DaemonConfig::sources,
                 {.doc = "Acquisition sources.", .required = true})
          .field("streams", &DaemonConfig::streams, {.doc = "Sampled streams.", .required = true})
          .field("channels", &DaemonConfig::channels, {.doc = "Fused channels.", .required = true})
          .field("outputs", &DaemonConfig::outputs, {.doc = "Metrics and publishers."})
          .field("http", &DaemonConfig::http,
                 {.doc = "The HTTP server: /metrics, JSON API, WebSocket, web UI."})
          .field("logging", &DaemonConfig::logging, {.doc = "Logging."});
  return s;
}

const StreamConfig* DaemonConfig::find_stream(const std::string& name) const {
  auto it = std::find_if(streams.begin(), streams.end(),
                         [&](const StreamConfig& s) { return s.name == name; });
  return it == streams.end() ? nullptr : &*it;
}

const outputs::PublisherDescriptor* PluginRegistries::find_publisher(
    const std::string& type) const {
  auto it = std::find_if(publishers.begin(), publishers.end(),
                         [&](const outputs::PublisherDescriptor& d) { return d.type == type; });
  return it == publishers.end() ? nullptr : &*it;
}

namespace {
fusion::DriftMethod drift_method(const std::string& s) {
  if (s == "faithful") return fusion::DriftMethod::faithful;
  if (s == "complementary") return fusion::DriftMethod::complementary;
  if (s == "none") return fusion::DriftMethod::none;
  return fusion::DriftMethod::local_poly;
}
fusion::DenoiseMethod denoise_method(const std::string& s) {
  if (s == "faithful_window") return fusion::DenoiseMethod::faithful_window;
  if (s == "full_covariance") return fusion::DenoiseMethod::full_covariance;
  if (s == "none") return fusion::DenoiseMethod::none;
  return fusion::DenoiseMethod::steady_state;
}
}  // namespace

fusion::ChannelParams channel_params(const ChannelConfig& ch, double fs_high_hz) {
  fusion::ChannelParams p;
  p.fs2_hz = fs_high_hz;
  p.ratio = ch.ratio;
  const auto& d = ch.fusion.drift;
  p.drift.method = drift_method(d.method);
  p.drift.order_q = d.order_q;
  p.drift.faithful_q1 = d.faithful_q1;
  p.drift.process_noise_per_s = d.process_noise_per_s;
  p.drift.anchor_period_s = d.anchor_period_s;
  p.method = ch.fusion.method == "two_stage" ? fusion::FusionMethod::two_stage
                                             : fusion::FusionMethod::joint;
  p.lag_s = ch.fusion.lag_s;
  p.noise_window_s = ch.fusion.noise_window_s;
  p.noise =
      ch.fusion.noise == "auto" ? fusion::NoiseSource::automatic : fusion::NoiseSource::configured;
  if (d.observation == "point" || (d.observation == "auto" && d.method == "faithful")) {
    p.drift.observation = fusion::DriftObservation::point;
  } else {
    p.drift.observation = d.observation == "window" ? fusion::DriftObservation::window
                                                    : fusion::DriftObservation::automatic;
  }
  p.drift.observation_var = d.observation_var;
  p.drift.quartz_corner_hz = d.quartz_corner_hz;
  p.drift.quartz_order = d.quartz_order;
  p.drift.initial_var = d.initial_var;
  p.drift.crossover_hz = d.crossover_hz;
  p.drift.crossover_order = d.crossover_order;
  const auto& n = ch.fusion.denoise;
  p.denoise.method = denoise_method(n.method);
  p.denoise.order_p = n.order_p;
  p.denoise.signal_bandwidth_hz = n.signal_bandwidth_hz;
  p.denoise.signal_rms = n.signal_rms;
  p.denoise.measurement_var = n.measurement_var;
  p.denoise.faithful_process_var = n.faithful_process_var;
  return p;
}

double unit_to_si(const std::string& unit) {
  return unit == "g" ? 9.80665 : 1.0;
}

bool same_filter(const ChannelConfig& a, const StreamConfig& a_high, const StreamConfig& a_low,
                 const ChannelConfig& b, const StreamConfig& b_high, const StreamConfig& b_low) {
  auto same_stream = [](const StreamConfig& x, const StreamConfig& y) {
    return x.name == y.name && x.unit == y.unit && x.rate_hz == y.rate_hz &&
           x.calibration == y.calibration;
  };
  return a.name == b.name && a.ratio == b.ratio && a.fusion == b.fusion &&
         a.degraded_after_periods == b.degraded_after_periods &&
         a.max_low_delay_s == b.max_low_delay_s && same_stream(a_high, b_high) &&
         same_stream(a_low, b_low);
}

}  // namespace vibfuse::daemon
