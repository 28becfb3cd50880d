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
  /// Replaces the running configuration by its difference: unchanged sources, stream queues,
  /// channels (filter state) and publishers (threads, sockets, clients, files) go on untouched;
  /// changed ones are rebuilt. A changed publisher (or HTTP server) must come up before anything
  /// else is touched; if it does not, the running ones are restored and this throws
  /// std::runtime_error with the reason (the caller counts the reload as an error).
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
  /// What the last start or reload carried over ("2/2 sources, ... kept running"), for the log.
  [[nodiscard]] const std::string& reuse_summary() const { return reused_; }

 private:
  /// Moves the pipeline from cfg_ to `next` (from nothing at start). `reloading`: a changed
  /// publisher that fails to come up rolls the publishers back and throws.
  void apply(DaemonConfig next, bool reloading);
  void teardown();

  const PluginRegistries& registries_;
  DaemonConfig cfg_;
  std::shared_ptr<prometheus::Registry> registry_;
  web::HttpServer http_;
  /// Publisher routes on the HTTP server (the non-null pub_mounts_), kept across publisher
  /// restarts and reloads that keep the publisher.
  std::vector<std::shared_ptr<web::Mount>> mounts_;
  std::vector<std::shared_ptr<web::Mount>> pub_mounts_;  ///< per publisher (parallel), or null
  std::vector<outputs::ChannelInfo> infos_;              ///< the running channel table
  std::unique_ptr<MetricsBridge> bridge_;
  /// Rung by every stream queue's producer; the fusion thread sleeps on it. Declared before the
  /// queues so it outlives them.
  acquisition::Doorbell bell_;
  std::vector<std::unique_ptr<acquisition::StreamQueue>> queues_;  // index = stream id
  std::vector<std::unique_ptr<acquisition::SourceHost>> sources_;
  std::vector<std::unique_ptr<FusedRing>> rings_;           // parallel to publishers_
  std::vector<std::unique_ptr<PublisherHost>> publishers_;  // index = cfg_.outputs.publishers
  std::unique_ptr<Engine> engine_;
  /// The samples history the engine writes and the publishers read (null: none needed), and the
  /// per-channel capacity it was made for.
  std::shared_ptr<outputs::SampleHistory> history_;
  std::vector<std::size_t> history_cap_;
  std::vector<std::string> kept_;
  std::string reused_;
  std::uint64_t last_heartbeat_ = 0;
  std::vector<int> last_degraded_;
  std::vector<std::chrono::steady_clock::time_point> last_degraded_log_;
  std::vector<std::uint64_t> suppressed_;
  bool running_ = false;
};

/// Version string of this build.
const char* version();

}  // namespace vibfuse::daemon
