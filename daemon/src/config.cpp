// The daemon's configuration model: the section schemas, load_config's cross-checks (streams fed
// by one source, channels naming existing streams, labels, tachos) and the fusion-parameter
// mapping. Over 400 lines; splitting the schemas from load_config's cross-checks is listed in
// issue 15's conventions and not done yet.
#include "vibfuse/daemon/config.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <regex>
#include <set>
#include <unordered_map>

#include "vibfuse/acquisition/host.hpp"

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

/// `map[key]`, or a null node when absent: yaml-cpp's const lookup of a missing key yields a
/// "zombie" node that throws on everything but IsDefined().
YAML::Node get(const YAML::Node& map, const char* key) {
  if (!map.IsDefined() || !map.IsMap()) return YAML::Node();
  const YAML::Node v = map[key];
  return v.IsDefined() ? v : YAML::Node();
}

bool name_is(const YAML::Node& item, const std::string& name) {
  const YAML::Node n = get(item, "name");
  return n.IsScalar() && n.Scalar() == name;
}

/// The items of a list by their `name:` (the YAML nodes, for error positions), indexed once:
/// looking each configured item up by scanning the list made `--check-config` quadratic in the
/// number of channels (15 s for 5 000). The first item of a name wins; duplicates are reported
/// by check_unique. Read-only after construction.
class NamedItems {
 public:
  explicit NamedItems(const YAML::Node& seq) : seq_(seq) {
    if (!seq.IsSequence()) return;
    index_.reserve(seq.size());
    for (std::size_t i = 0; i < seq.size(); ++i) {
      const YAML::Node n = get(seq[i], "name");
      if (n.IsScalar()) index_.emplace(n.Scalar(), i);
    }
  }
  /// The item named `name` and its position; the list itself (position 0) when none is.
  YAML::Node find(const std::string& name, std::size_t* index) const {
    const auto it = index_.find(name);
    if (it == index_.end()) {
      *index = 0;
      return seq_;
    }
    *index = it->second;
    return seq_[it->second];
  }

 private:
  YAML::Node seq_;
  std::unordered_map<std::string, std::size_t> index_;
};

YAML::Node at_key(const YAML::Node& map, const char* key) {
  const YAML::Node v = get(map, key);
  return v.IsDefined() && !v.IsNull() ? v : map;
}

template <class Item>
void check_unique(const std::vector<Item>& items, const YAML::Node& seq, const Context& c) {
  std::set<std::string> seen;
  for (std::size_t i = 0; i < items.size(); ++i) {
    if (items[i].name.empty()) continue;
    if (!seen.insert(items[i].name).second) {
      // Report at the second occurrence: find it by counting.
      std::size_t found = 0;
      if (seq.IsSequence()) {
        for (std::size_t j = 0; j < seq.size(); ++j) {
          const YAML::Node n = seq[j];
          if (name_is(n, items[i].name) && ++found == 2) {
            c.index(j).child("name").error(get(n, "name"),
                                           "duplicate name '" + items[i].name + "'");
            break;
          }
        }
      }
      if (found < 2) c.error(seq, "duplicate name '" + items[i].name + "'");
    }
  }
}

bool valid_label_name(const std::string& s) {
  static const std::regex re("^[a-zA-Z_][a-zA-Z0-9_]*$");
  return std::regex_match(s, re) && s.rfind("__", 0) != 0;
}

void parse_labels(ChannelConfig& ch, const Context& c) {
  ch.label_map.clear();
  if (!ch.labels.present()) return;
  const YAML::Node& n = ch.labels.node;
  const Context lc = c.child("labels");
  if (!n.IsMap()) {
    lc.error(n, "expected a map of label name to value, got " + config::detail::describe_kind(n));
    return;
  }
  for (const auto& kv : n) {
    const std::string key = kv.first.Scalar();
    const Context kc = lc.child(key);
    if (!valid_label_name(key)) {
      kc.error(kv.first, "not a valid Prometheus label name ([a-zA-Z_][a-zA-Z0-9_]*, no __)");
      continue;
    }
    // The daemon's and the monitoring publisher's own label names (docs/metrics.md).
    if (key == "channel" || key == "stream" || key == "reason" || key == "source" ||
        key == "publisher" || key == "indicator" || key == "alarm" || key == "level" ||
        key == "defect" || key == "band" || key == "sensor" || key == "state") {
      kc.error(kv.first, "'" + key + "' is set by the daemon and cannot be a static label");
      continue;
    }
    if (!kv.second.IsScalar()) {
      kc.error(kv.second, "expected a string, got " + config::detail::describe_kind(kv.second));
      continue;
    }
    ch.label_map[key] = kv.second.Scalar();
  }
}

}  // namespace

std::optional<DaemonConfig> load_config(const YAML::Node& root, config::Diagnostics& diag,
                                        const PluginRegistries& registries) {
  const Context c{diag, ""};
  if (!root.IsDefined()) return std::nullopt;  // load_file already reported why
  DaemonConfig cfg;
  DaemonConfig::schema().parse_into(root, cfg, c);
  if (!root.IsMap()) return std::nullopt;

  // Cross-checks run on whatever parsed, so one pass reports everything.
  const YAML::Node src_seq = get(root, "sources");
  const YAML::Node str_seq = get(root, "streams");
  const YAML::Node ch_seq = get(root, "channels");
  const YAML::Node pub_seq = get(get(root, "outputs"), "publishers");
  check_unique(cfg.sources, src_seq, c.child("sources"));
  check_unique(cfg.streams, str_seq, c.child("streams"));
  check_unique(cfg.channels, ch_seq, c.child("channels"));
  check_unique(cfg.outputs.publishers, pub_seq, c.child("outputs").child("publishers"));
  const NamedItems src_items(src_seq);
  const NamedItems str_items(str_seq);
  const NamedItems ch_items(ch_seq);
  const NamedItems pub_items(pub_seq);
  // Streams by name, for the same reason (DaemonConfig::find_stream scans the list).
  std::unordered_map<std::string, const StreamConfig*> stream_named;
  stream_named.reserve(cfg.streams.size());
  for (const auto& st : cfg.streams) stream_named.emplace(st.name, &st);
  const auto find_stream = [&stream_named](const std::string& name) -> const StreamConfig* {
    const auto it = stream_named.find(name);
    return it == stream_named.end() ? nullptr : it->second;
  };

  // Sources: known type, valid settings, and the streams each produces.
  std::map<std::string, std::string> fed_by;  // stream -> source
  bool all_sources_known = true;              // else "no source produces" would be a false alarm
  for (auto& src : cfg.sources) {
    std::size_t i = 0;
    const YAML::Node n = src_items.find(src.name, &i);
    const Context sc = c.child("sources").index(i);
    const auto* desc = registries.sources.find(src.type);
    if (desc == nullptr) {
      std::string known;
      for (const auto& t : registries.sources.types()) known += (known.empty() ? "" : ", ") + t;
      sc.child("type").error(at_key(n, "type"),
                             "unknown source type '" + src.type + "' (known: " + known + ")");
      all_sources_known = false;
      continue;
    }
    config::RawNode settings = src.settings;
    if (settings.path.empty()) settings.path = sc.child("settings").path;
    if (!settings.node.IsDefined()) settings.node = YAML::Node(YAML::NodeType::Map);
    auto names = acquisition::validate_source(*desc, settings, sc.child("settings"));
    if (!names) {
      all_sources_known = false;
      continue;
    }
    src.streams = *names;
    for (const auto& s : src.streams) {
      if (find_stream(s) == nullptr) {
        sc.child("settings")
            .error(at_key(n, "settings"),
                   "this source produces stream '" + s + "', which is not declared under streams:");
      }
      auto [it, fresh] = fed_by.emplace(s, src.name);
      if (!fresh) {
        sc.child("settings")
            .error(at_key(n, "settings"), "stream '" + s + "' is already fed by source '" +
                                              it->second +
                                              "'; each stream needs exactly one source");
      }
    }
  }
  if (cfg.sources.size() != (src_seq.IsSequence() ? src_seq.size() : 0)) all_sources_known = false;
  for (const auto& st : cfg.streams) {
    std::size_t i = 0;
    const YAML::Node n = str_items.find(st.name, &i);
    if (all_sources_known && fed_by.find(st.name) == fed_by.end()) {
      c.child("streams").index(i).child("name").error(
          at_key(n, "name"), "no source produces stream '" + st.name + "'");
    }
  }

  // Channels.
  if (ch_seq.IsSequence() && ch_seq.size() == 0) {
    c.child("channels").error(ch_seq, "at least one channel is needed");
  }
  std::map<std::string, std::string> used_by;  // stream -> channel
  for (auto& ch : cfg.channels) {
    std::size_t i = 0;
    const YAML::Node n = ch_items.find(ch.name, &i);
    const Context cc = c.child("channels").index(i);
    parse_labels(ch, cc);
    const StreamConfig* hi = find_stream(ch.high);
    const StreamConfig* lo = find_stream(ch.low);
    if (hi == nullptr) {
      cc.child("high").error(at_key(n, "high"), "no stream named '" + ch.high + "'");
    }
    if (lo == nullptr) {
      cc.child("low").error(at_key(n, "low"), "no stream named '" + ch.low + "'");
    }
    if (hi != nullptr && lo != nullptr && hi == lo) {
      cc.child("low").error(at_key(n, "low"), "high and low must be different streams");
      continue;
    }
    const std::array<std::pair<const char*, const StreamConfig*>, 2> ends{
        {{"high", hi}, {"low", lo}}};
    for (const auto& [key, s] : ends) {
      if (s == nullptr) continue;
      if (s->kind != "samples") {
        cc.child(key).error(at_key(n, key), "stream '" + s->name + "' is a pulse stream");
      }
      auto [it, fresh] = used_by.emplace(s->name, ch.name);
      if (!fresh) {
        cc.child(key).error(
            at_key(n, key),
            "stream '" + s->name + "' is already used by channel '" + it->second + "'");
      }
    }
    if (!ch.tacho.empty()) {
      const StreamConfig* t = find_stream(ch.tacho);
      if (t == nullptr || t->kind != "pulses") {
        cc.child("tacho").error(at_key(n, "tacho"),
                                "no stream of kind: pulses named '" + ch.tacho + "'");
      } else if (hi != nullptr && t->rate_hz != hi->rate_hz) {
        cc.child("tacho").error(at_key(n, "tacho"),
                                "pulse stream '" + t->name + "' counts at " +
                                    YAML::Node(t->rate_hz).Scalar() + " Hz, the high stream at " +
                                    YAML::Node(hi->rate_hz).Scalar() +
                                    " Hz; pulse positions must be on the high stream's clock");
      }
    }
    if (hi != nullptr && lo != nullptr && hi->rate_hz > 0 && lo->rate_hz > 0) {
      const double q = hi->rate_hz / lo->rate_hz;
      const double rq = std::round(q);
      if (rq < 1 || std::abs(q - rq) > 1e-9 * q) {
        cc.child("ratio").error(at_key(n, "ratio"),
                                "rate of '" + hi->name + "' / rate of '" + lo->name +
                                    "' = " + YAML::Node(q).Scalar() +
                                    " is not an integer; both sensors must share one clock");
      } else if (ch.ratio != 0 && static_cast<int>(rq) != ch.ratio) {
        cc.child("ratio").error(at_key(n, "ratio"),
                                "ratio " + std::to_string(ch.ratio) + " does not match " +
                                    YAML::Node(hi->rate_hz).Scalar() + " Hz / " +
                                    YAML::Node(lo->rate_hz).Scalar() +
                                    " Hz = " + std::to_string(static_cast<int>(rq)));
      } else if (rq < 2) {
        cc.child("ratio").error(at_key(n, "ratio"),
                                "the high stream must be faster than the low stream");
      }
      // The fusion core validates its parameters itself; ask it now so a bad combination is
      // a config error with a position rather than a failure at start.
      if (ch.ratio >= 1 && static_cast<int>(rq) == ch.ratio) {
        try {
          fusion::Channel probe(channel_params(ch, hi->rate_hz));
        } catch (const std::exception& e) {
          cc.child("fusion").error(at_key(n, "fusion"), e.what());
        }
      }
    }
  }

  // Process-value streams: a stream of their own, read by the fusion thread beside the channels
  // (several channels of one machine may share one); never one a channel fuses.
  for (const auto& ch : cfg.channels) {
    if (ch.process_stream.empty()) continue;
    std::size_t i = 0;
    const YAML::Node n = ch_items.find(ch.name, &i);
    const Context cc = c.child("channels").index(i);
    const StreamConfig* p = find_stream(ch.process_stream);
    if (p == nullptr) {
      cc.child("process_stream")
          .error(at_key(n, "process_stream"), "no stream named '" + ch.process_stream + "'");
    } else if (p->kind != "samples") {
      cc.child("process_stream")
          .error(at_key(n, "process_stream"), "stream '" + p->name + "' is a pulse stream");
    } else if (const auto it = used_by.find(p->name); it != used_by.end()) {
      cc.child("process_stream")
          .error(at_key(n, "process_stream"), "stream '" + p->name + "' is fused by channel '" +
                                                  it->second +
                                                  "'; a process value needs a stream of its own");
    }
  }

  // Publishers: known type, valid settings.
  for (const auto& pub : cfg.outputs.publishers) {
    std::size_t i = 0;
    const YAML::Node n = pub_items.find(pub.name, &i);
    const Context pc = c.child("outputs").child("publishers").index(i);
    const auto* desc = registries.find_publisher(pub.type);
    if (desc == nullptr) {
      std::string known;
      for (const auto& d : registries.publishers) known += (known.empty() ? "" : ", ") + d.type;
      pc.child("type").error(at_key(n, "type"),
                             "unknown publisher type '" + pub.type + "' (known: " + known + ")");
      continue;
    }
    config::RawNode settings = pub.settings;
    if (!settings.node.IsDefined()) settings.node = YAML::Node(YAML::NodeType::Map);
    try {
      const std::size_t before = diag.items().size();
      auto instance = desc->create(settings, pc.child("settings"));
      if (!instance && diag.items().size() == before) {
        pc.child("settings").error(at_key(n, "settings"), "invalid settings");
      }
    } catch (const std::exception& e) {
      pc.child("settings").error(at_key(n, "settings"), e.what());
    }
  }

  if (!diag.ok()) return std::nullopt;
  return cfg;
}

std::optional<DaemonConfig> load_config_file(const std::string& path, config::Diagnostics& diag,
                                             const PluginRegistries& registries) {
  const YAML::Node root = config::load_file(path, diag);
  if (!diag.ok()) return std::nullopt;
  try {
    return load_config(root, diag, registries);
  } catch (const std::exception& e) {
    // A validation path that trips over an unexpected document shape must not take the daemon
    // (or a SIGHUP reload) down: it becomes one more diagnostic.
    diag.error(0, 0, "", std::string("cannot validate: ") + e.what());
    return std::nullopt;
  }
}

std::string summary(const DaemonConfig& cfg) {
  auto plural = [](std::size_t n, const char* word) {
    return std::to_string(n) + " " + word + (n == 1 ? "" : "s");
  };
  std::string out = plural(cfg.sources.size(), "source") + ", " +
                    plural(cfg.streams.size(), "stream") + ", " +
                    plural(cfg.channels.size(), "channel") + ", " +
                    plural(cfg.outputs.publishers.size(), "publisher") + ", metrics ";
  const std::string scheme = cfg.http.tls.enabled() ? "https://" : "http://";
  out += cfg.http.enabled ? "on " + scheme + cfg.http.listen + "/metrics" : std::string("off");
  return out;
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
