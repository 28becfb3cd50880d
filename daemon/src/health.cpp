// The daemon's housekeeping and health: the metrics refresh, degraded-channel log lines, the
// fusion thread's liveness for the watchdog and the status line.
#include "vibfuse/daemon/daemon.hpp"

#include <spdlog/spdlog.h>

#include <chrono>

#include "metrics_bridge.hpp"
#include "publisher_host.hpp"

namespace vibfuse::daemon {

void Daemon::housekeeping() {
  if (!engine_ || !bridge_) return;
  bridge_->update(*engine_);
  const auto now = std::chrono::steady_clock::now();
  const auto& chs = engine_->channels();
  for (std::size_t i = 0; i < chs.size() && i < last_degraded_.size(); ++i) {
    const int deg = chs[i].status->degraded.load();
    if (deg == last_degraded_[i]) continue;
    last_degraded_[i] = deg;
    // At most one line per channel per 10 s, so a flapping stream cannot flood the journal.
    if (now - last_degraded_log_[i] < std::chrono::seconds(10)) {
      ++suppressed_[i];
      continue;
    }
    last_degraded_log_[i] = now;
    const std::string extra =
        suppressed_[i] ? fmt::format(" ({} earlier changes not logged)", suppressed_[i]) : "";
    suppressed_[i] = 0;
    if (deg) {
      spdlog::warn(
          "channel {}: low-rate stream '{}' missing; degraded, correcting with the last "
          "drift model{}",
          chs[i].info.name, cfg_.channels[i].low, extra);
    } else {
      spdlog::info("channel {}: low-rate stream '{}' back; recovered{}", chs[i].info.name,
                   cfg_.channels[i].low, extra);
    }
  }
}

bool Daemon::fusion_alive() {
  if (!engine_) return false;
  const std::uint64_t hb = engine_->status().heartbeat.load();
  const bool alive = hb != last_heartbeat_;
  last_heartbeat_ = hb;
  return alive;
}

bool Daemon::acquisition_running() const {
  for (const auto& s : sources_) {
    if (!s->running()) return false;
  }
  return running_;
}

std::string Daemon::status_line() const {
  if (!engine_) return "stopped";
  std::size_t degraded = 0;
  for (const auto& c : engine_->channels()) degraded += c.status->degraded.load() ? 1 : 0;
  std::size_t up = 0;
  for (const auto& s : sources_) up += s->running() ? 1 : 0;
  return fmt::format("{} channels ({} degraded), {}/{} sources running, {} blocks fused",
                     engine_->channels().size(), degraded, up, sources_.size(),
                     engine_->status().blocks.load());
}

}  // namespace vibfuse::daemon
