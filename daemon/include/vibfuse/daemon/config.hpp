#pragma once
// The daemon's configuration model: one YAML file with sources, streams, channels, outputs and
// logging. Parsing goes through vibfuse::config schemas (every error with file:line:column and key
// path, unknown keys rejected); plugin settings are validated by the plugin's own descriptor, and
// cross-checks (references, one source per stream, integer rate ratios, duplicate names) run on
// whatever parsed, so one run of `vibfused --check-config` lists every problem.

#include <cstddef>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "vibfuse/acquisition/source.hpp"
#include "vibfuse/acquisition/supervise.hpp"
#include "vibfuse/config/schema.hpp"
#include "vibfuse/fusion/channel.hpp"
#include "vibfuse/orders/tacho.hpp"
#include "vibfuse/outputs/publisher.hpp"
#include "vibfuse/web/settings.hpp"

namespace vibfuse::daemon {

/// Default HTTP address (/metrics, API, UI). Port 9787 lies in the exporter range 9100-9999; see
/// docs/metrics.md for how it was checked against the Prometheus default-port-allocation list.
inline constexpr const char* kDefaultMetricsListen = web::kDefaultListen;

/// Sensor calibration of one stream (raw -> stream unit). Plain data.
struct CalibrationConfig {
  double sensitivity = 1.0;  ///< raw units per stream unit (e.g. V/g); 1 when raw is in the unit
  double offset = 0.0;       ///< raw units subtracted before scaling
  double sign = 1.0;         ///< +1 or -1 (sensor mounted on the opposite axis)
  static const config::Schema<CalibrationConfig>& schema();
  bool operator==(const CalibrationConfig&) const = default;
};

/// One sampled stream: its unit, nominal rate and calibration. Plain data.
struct StreamConfig {
  std::string name;
  std::string unit = "m/s2";  ///< unit of the calibrated value: "g" or "m/s2"
  double rate_hz = 0.0;       ///< nominal sample rate, Hz
  CalibrationConfig calibration;
  std::size_t queue_blocks = acquisition::kDefaultQueueBlocks;  ///< ring depth, blocks
  /// "samples" (a sensor) or "pulses" (a tacho: each value is a pulse position, a sample index
  /// on the clock of the channels that use it, at rate_hz; docs/orders.md).
  std::string kind = "samples";
  std::optional<orders::TachoSettings> tacho;  ///< pulses: how to decode them
  static const config::Schema<StreamConfig>& schema();
};

/// One acquisition source: a plugin type and its settings. Plain data.
struct SourceConfig {
  std::string name;
  std::string type;
  config::RawNode settings;  ///< validated by the plugin descriptor named by `type`
  acquisition::Backoff backoff;
  std::vector<std::string> streams;  ///< filled by validation: what the plugin produces
  static const config::Schema<SourceConfig>& schema();
};

/// Stage-1 settings of a channel, mapping onto fusion::DriftParams. Plain data.
struct DriftConfig {
  std::string method = "local_poly";
  int order_q = 4;
  double faithful_q1 = 1e-13;
  double process_noise_per_s = 1e-15;
  double anchor_period_s = 10.0;
  /// "auto": `point` for faithful (eq. 3, as published); otherwise the fusion core's choice
  /// (joint: point of the modelled quartz response when quartz_corner_hz is set, else window).
  std::string observation = "auto";
  double observation_var = 1.01e-2;
  double quartz_corner_hz = 0.0;
  int quartz_order = 2;
  double initial_var = 1e2;
  double crossover_hz = 0.5;
  int crossover_order = 2;
  static const config::Schema<DriftConfig>& schema();
  bool operator==(const DriftConfig&) const = default;
};

/// Stage-2 settings of a channel, mapping onto fusion::DenoiseParams. Plain data.
struct DenoiseConfig {
  std::string method = "steady_state";
  int order_p = 2;
  double signal_bandwidth_hz = 0.0;  ///< 0: the whole band (no band limit)
  double signal_rms = 1.0;
  double measurement_var = 1e-2;
  double faithful_process_var = 1e-8;
  static const config::Schema<DenoiseConfig>& schema();
  bool operator==(const DenoiseConfig&) const = default;
};

/// The fusion settings block of a channel. Plain data.
struct FusionConfig {
  std::string method = "joint";  ///< joint (production) or two_stage (the paper's structure)
  double lag_s = 0.0;            ///< joint: fixed output lag, s (0 = causal)
  double noise_window_s = 60.0;  ///< joint: noise estimation window, s (0 = off)
  std::string noise = "config";  ///< joint: sensor noise levels from the config, or "auto"
  DriftConfig drift;
  DenoiseConfig denoise;
  static const config::Schema<FusionConfig>& schema();
  bool operator==(const FusionConfig&) const = default;
};

/// One fused channel: a high-rate and a low-rate stream of the same point. Plain data.
struct ChannelConfig {
  std::string name;
  std::string high;                              ///< high-rate (piezo) stream name
  std::string low;                               ///< low-rate (quartz) stream name
  int ratio = 0;                                 ///< rate_high / rate_low, an integer
  config::RawNode labels;                        ///< as written (a map of label -> value)
  std::map<std::string, std::string> label_map;  ///< filled by validation
  FusionConfig fusion;
  /// Degraded after this many low-rate periods without a low-rate sample.
  double degraded_after_periods = 10.0;
  /// How late a low-rate sample may arrive and still find its high-rate partner, s.
  double max_low_delay_s = 0.25;
  /// The `kind: pulses` stream of this channel's shaft (docs/orders.md); empty = none.
  std::string tacho;
  /// A stream of its own (fused by no channel) whose latest value is this channel's process
  /// value for operating states, e.g. a Modbus load register (docs/alarms.md); empty = none.
  std::string process_stream;
  static const config::Schema<ChannelConfig>& schema();
};

/// The daemon's own metrics (served at /metrics by the HTTP server, section `http`). Plain data.
struct MetricsConfig {
  double window_s = 1.0;  ///< window of the fused RMS and peak gauges, s
  static const config::Schema<MetricsConfig>& schema();
};

/// One publisher instance. Plain data.
struct PublisherConfig {
  std::string name;
  std::string type;
  config::RawNode settings;
  std::size_t queue_blocks = 256;  ///< this publisher's own ring of fused blocks
  acquisition::Backoff backoff;
  static const config::Schema<PublisherConfig>& schema();
};

/// Outputs: metrics endpoint and publishers. Plain data.
struct OutputsConfig {
  MetricsConfig metrics;
  std::vector<PublisherConfig> publishers;
  static const config::Schema<OutputsConfig>& schema();
};

/// Logging. Plain data.
struct LoggingConfig {
  std::string level = "info";    ///< trace, debug, info, warn, error, critical, off
  std::string journal = "auto";  ///< auto (when started by systemd), on, off
  static const config::Schema<LoggingConfig>& schema();
};

/// The whole daemon configuration. Plain data.
struct DaemonConfig {
  std::vector<SourceConfig> sources;
  std::vector<StreamConfig> streams;
  std::vector<ChannelConfig> channels;
  OutputsConfig outputs;
  web::HttpSettings http;  ///< the one HTTP server: /metrics, JSON API, WebSocket, web UI
  LoggingConfig logging;
  static const config::Schema<DaemonConfig>& schema();

  [[nodiscard]] const StreamConfig* find_stream(const std::string& name) const;
};

/// The plugin types the daemon knows. Filled once at startup (builtin_plugins.cpp), read-only
/// afterwards (thread-safe for readers).
struct PluginRegistries {
  acquisition::SourceRegistry sources;
  std::vector<outputs::PublisherDescriptor> publishers;
  [[nodiscard]] const outputs::PublisherDescriptor* find_publisher(const std::string& type) const;
};

/// Registers every plugin compiled into this build (see daemon/src/builtin_plugins.cpp).
void register_builtin_plugins(PluginRegistries& registries);

/// Validates a parsed YAML document. Returns the configuration, or nullopt with every error in
/// `diag`. Plugins are built (and destroyed) to validate their settings; they open no device.
std::optional<DaemonConfig> load_config(const YAML::Node& root, config::Diagnostics& diag,
                                        const PluginRegistries& registries);
/// Same, from a file (syntax errors become diagnostics).
std::optional<DaemonConfig> load_config_file(const std::string& path, config::Diagnostics& diag,
                                             const PluginRegistries& registries);

/// One-line summary ("3 sources, 4 streams, 2 channels, 1 publisher, metrics on ...").
std::string summary(const DaemonConfig& cfg);

/// The fusion parameters of a channel (validated by load_config).
fusion::ChannelParams channel_params(const ChannelConfig& ch, double fs_high_hz);

/// The stream's unit expressed in SI: 9.80665 for g, 1 for m/s2.
double unit_to_si(const std::string& unit);

/// True when two channel configurations (and the streams they read) would build identical
/// filters, so a reload may keep the running filter state.
bool same_filter(const ChannelConfig& a, const StreamConfig& a_high, const StreamConfig& a_low,
                 const ChannelConfig& b, const StreamConfig& b_high, const StreamConfig& b_low);

}  // namespace vibfuse::daemon
