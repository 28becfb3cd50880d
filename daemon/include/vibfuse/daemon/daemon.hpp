#pragma once
// The running daemon: builds the pipeline (stream queues, source hosts, fusion engine, publisher
// hosts, metrics, the HTTP server) from a validated DaemonConfig, reloads it keeping the filter
// state of unchanged channels, and does the periodic housekeeping (metrics, rate-limited logs,
// liveness) off the hot threads.

#include <chrono>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "vibfuse/acquisition/host.hpp"
#include "vibfuse/daemon/config.hpp"
#include "vibfuse/daemon/engine.hpp"
#include "vibfuse/metrics/counters.hpp"
#include "vibfuse/web/server.hpp"

namespace vibfuse::daemon {

class PublisherHost;
class MetricsBridge;

/// The daemon's pipeline. Thread-safety: every member is called from the one controlling thread
/// (main); the threads it owns talk only through SPSC rings and atomics.
class Daemon {
 public:
  explicit Daemon(const PluginRegistries& registries);
  ~Daemon();
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  /// Builds and starts everything. Throws std::runtime_error (e.g. HTTP port busy).
  void start(DaemonConfig cfg);
  /// Replaces the running configuration. Channels whose settings and streams are unchanged keep
  /// their filter state. Throws if the new pipeline cannot start (the caller logs it).
  void reload(DaemonConfig cfg);
  /// Counts a reload outcome in vibfuse_config_reloads_total.
  void reload_failed();
  void reload_succeeded();
  /// Stops sources, fuses what is queued, lets publishers drain their rings, stops them.
  void stop();

  /// Periodic work (call every ~100-500 ms): metrics, degraded-mode log lines.
  void housekeeping();
  /// True when the fusion thread made progress since the previous call (watchdog).
  bool fusion_alive();
  /// Test hook: makes the running fusion thread stall (Engine::stall_for_test); a reload builds
  /// a fresh, running engine.
  void stall_fusion_for_test() {
    if (engine_) engine_->stall_for_test();
  }
  /// True once every source thread is running (for READY=1).
  [[nodiscard]] bool acquisition_running() const;
  /// One-line summary for systemd STATUS=.
  [[nodiscard]] std::string status_line() const;

  /// The metrics registry every component adds its families to (served at /metrics).
  [[nodiscard]] prometheus::Registry& registry() { return *registry_; }
  /// The one HTTP server (/metrics, API, UI).
  [[nodiscard]] web::HttpServer& http() { return http_; }
  [[nodiscard]] const DaemonConfig& config() const { return cfg_; }
  [[nodiscard]] const Engine* engine() const { return engine_.get(); }
  /// Channel states kept by the last reload (names), for logs and tests.
  [[nodiscard]] const std::vector<std::string>& kept_channels() const { return kept_; }

 private:
  void build(std::vector<EngineChannel> previous);
  void teardown(std::vector<EngineChannel>* keep);

  const PluginRegistries& registries_;
  DaemonConfig cfg_;
  std::shared_ptr<prometheus::Registry> registry_;
  web::HttpServer http_;
  /// Publisher routes on the HTTP server, by publisher name; kept across publisher restarts.
  std::vector<std::shared_ptr<web::Mount>> mounts_;
  std::unique_ptr<MetricsBridge> bridge_;
  std::vector<std::unique_ptr<acquisition::StreamQueue>> queues_;  // index = stream id
  std::vector<std::unique_ptr<acquisition::SourceHost>> sources_;
  std::vector<std::unique_ptr<FusedRing>> rings_;
  std::vector<std::unique_ptr<PublisherHost>> publishers_;
  std::unique_ptr<Engine> engine_;
  std::vector<std::string> kept_;
  /// The running channels' settings, to decide on reload which filter states to keep.
  struct KeptConfig {
    ChannelConfig ch;
    StreamConfig high;
    StreamConfig low;
  };
  std::map<std::string, KeptConfig> prev_cfg_channels_;
  std::uint64_t last_heartbeat_ = 0;
  std::vector<int> last_degraded_;
  std::vector<std::chrono::steady_clock::time_point> last_degraded_log_;
  std::vector<std::uint64_t> suppressed_;
  bool running_ = false;
};

/// Version string of this build.
const char* version();

}  // namespace vibfuse::daemon
