#pragma once
// The daemon's host of one publisher instance: its thread, the supervise-with-backoff loop and
// the handshake that tells the daemon the publisher finished its setup (first poll). Private to
// daemon/src.

#include <pthread.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <string>
#include <thread>
#include <vector>

#include "vibfuse/acquisition/supervise.hpp"
#include "vibfuse/daemon/config.hpp"
#include "vibfuse/daemon/engine.hpp"
#include "vibfuse/metrics/series.hpp"
#include "vibfuse/web/mount.hpp"

namespace vibfuse::daemon {

/// Runs one publisher on its own thread through the shared supervise-with-backoff loop.
/// Thread-safety: start()/stop() from the controlling thread; counters from any thread.
class PublisherHost {
 public:
  PublisherHost(const PublisherConfig& cfg, const outputs::PublisherDescriptor& desc,
                std::vector<outputs::ChannelInfo> channels, FusedRing& ring,
                prometheus::Registry* registry, web::Mount* mount,
                const outputs::SampleHistory* history = nullptr)
      : cfg_(cfg),
        desc_(desc),
        channels_(std::move(channels)),
        ring_(ring),
        registry_(registry),
        mount_(mount),
        history_(history) {}
  ~PublisherHost() { stop(); }

  void start() {
    thread_ = std::jthread([this](std::stop_token st) {
      // "vf-pub-<name>", cut to the 15 characters a thread name may have (top -H, bench).
      pthread_setname_np(pthread_self(), ("vf-pub-" + cfg_.name).substr(0, 15).c_str());
      acquisition::run_supervised(
          cfg_.name,
          [this]() -> std::unique_ptr<outputs::Publisher> {
            config::Diagnostics diag("publisher " + cfg_.name);
            config::RawNode settings = cfg_.settings;
            if (!settings.node.IsDefined()) settings.node = YAML::Node(YAML::NodeType::Map);
            auto p = desc_.create(settings, config::Context{diag, settings.path});
            if (!p) spdlog::error("publisher {}: cannot build: {}", cfg_.name, diag.to_string());
            return p;
          },
          [this, &st](outputs::Publisher& p) {
            outputs::PublisherContext ctx;
            ctx.channels = channels_;
            ctx.next = [this]() {
              // The first poll means the publisher finished its setup (publisher.hpp).
              if (!polled_.load(std::memory_order_relaxed)) polled_.store(true);
              return ring_.next();
            };
            ctx.stop = st;
            ctx.errors = &errors_;
            ctx.registry = registry_;
            ctx.http = mount_;
            ctx.history = history_;
            p.run(ctx);
            // Requests arriving while the publisher is rebuilt are refused (503), not queued.
            if (mount_ != nullptr) mount_->set_open(false);
          },
          cfg_.backoff, st, supervisor_);
    });
  }
  /// Waits until the publisher has polled its ring once, i.e. finished its setup (a monitoring
  /// publisher of 64 channels takes a second or more to build its FFT plans and windows); false
  /// if it has not by `until`.
  bool wait_polling(std::chrono::steady_clock::time_point until) const {
    while (!polled_.load()) {
      if (std::chrono::steady_clock::now() >= until) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    return true;
  }
  /// How a publisher's start went, for a reload that swaps it in only once it came up.
  enum class Start { up, failed, timeout };
  /// Waits until the publisher has polled once (up), its setup failed (the supervisor counted a
  /// failure, e.g. its port is in use: failed), or `until` passed (timeout).
  Start wait_up(std::chrono::steady_clock::time_point until) const {
    for (;;) {
      if (polled_.load()) return Start::up;
      if (supervisor_.restarts.load() > 0 || supervisor_.build_failures.load() > 0) {
        return Start::failed;
      }
      if (std::chrono::steady_clock::now() >= until) return Start::timeout;
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  }
  [[nodiscard]] const PublisherConfig& config() const { return cfg_; }
  [[nodiscard]] const std::vector<outputs::ChannelInfo>& channels() const { return channels_; }
  /// Lets the publisher drain its ring (bounded), then stops it.
  void stop(std::chrono::milliseconds drain = std::chrono::milliseconds(300)) {
    if (!thread_.joinable()) return;
    const auto until = std::chrono::steady_clock::now() + drain;
    while (!ring_.empty() && supervisor_.running.load() != 0 &&
           std::chrono::steady_clock::now() < until) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    thread_.request_stop();
    thread_.join();
  }
  [[nodiscard]] const std::string& name() const { return cfg_.name; }
  [[nodiscard]] const std::string& type() const { return cfg_.type; }
  [[nodiscard]] const acquisition::SupervisorCounters& supervisor() const { return supervisor_; }
  [[nodiscard]] std::uint64_t errors() const { return errors_.load(); }
  [[nodiscard]] const FusedRing& ring() const { return ring_; }

 private:
  PublisherConfig cfg_;
  const outputs::PublisherDescriptor& desc_;
  std::vector<outputs::ChannelInfo> channels_;
  FusedRing& ring_;
  prometheus::Registry* registry_;
  web::Mount* mount_;
  const outputs::SampleHistory* history_;  // the daemon's, outliving this host; may be null
  std::atomic<std::uint64_t> errors_{0};
  std::atomic<bool> polled_{false};
  acquisition::SupervisorCounters supervisor_;
  std::jthread thread_;
};

/// Series a publisher host declares (docs/metrics.md, "Publishers"); the exporter binding adds
/// the labels `publisher` and `type`. `h` must outlive the table's binding. A publisher's own
/// families (recorder, monitoring, ...) are registered by the publisher itself
/// (PublisherContext::registry).
inline constexpr std::size_t kPublisherHostSeries = 5;
inline void declare_series(metrics::SeriesTable& t, const PublisherHost& h) {
  t.counter("vibfuse_publisher_blocks_total", "Fused blocks handed over.", {},
            [&h] { return static_cast<double>(h.ring().pushed()); });
  t.counter("vibfuse_publisher_dropped_blocks_total",
            "Fused blocks dropped because the publisher's ring was full (or, for a header-only "
            "ring, the shared history no longer held their samples).",
            {}, [&h] { return static_cast<double>(h.ring().dropped()); });
  t.counter("vibfuse_publisher_restarts_total", "Publisher restarts.", {}, h.supervisor().restarts);
  t.counter("vibfuse_publisher_errors_total", "Recoverable publisher errors.", {},
            [&h] { return static_cast<double>(h.errors()); });
  t.gauge("vibfuse_publisher_queue_fill_ratio", "Fill of the publisher's ring (0..1).", {},
          [&h] { return h.ring().fill_ratio(); });
}

}  // namespace vibfuse::daemon
