// The acquisition -> fused delay of the running pipeline (simulated source, real Daemon) is a
// causal quantity: a block cannot be fused before its last sample was acquired. This holds only
// if the source stamps and emits blocks as a real sensor would (a block is handed over once its
// newest sample exists) and the engine carries the stamps through; it failed (delays of about
// -10 ms) while the simulated source emitted each step at its start.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <mutex>
#include <thread>
#include <vector>

#include "vibfuse/daemon/config.hpp"
#include "vibfuse/daemon/daemon.hpp"

namespace vibfuse::daemon {
namespace {

/// What the probe saw, shared with the test thread. Thread-safety: guarded by `mu`.
struct ProbeLog {
  std::mutex mu;
  std::vector<double> delays_s;           ///< fused_time - acquisition of the block's last sample
  std::vector<std::int64_t> first_index;  ///< per block, to check stamps against indices
  std::vector<std::int64_t> first_ns;
  double fs_hz = 0.0;
};

ProbeLog& probe_log() {
  static ProbeLog log;
  return log;
}

/// A publisher that records every fused block's delay. Runs on its publisher host thread.
class DelayProbe final : public outputs::Publisher {
 public:
  void run(outputs::PublisherContext& ctx) override {
    while (!ctx.stop.stop_requested()) {
      const outputs::FusedBlock* b = ctx.next();
      if (b == nullptr) {
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
        continue;
      }
      if (b->channel != 0) continue;
      const double fs = ctx.channels[b->channel].fs_hz;
      const double last_ns = static_cast<double>(b->mono_time_ns) + (b->count - 1) * 1e9 / fs;
      ProbeLog& log = probe_log();
      std::lock_guard lock(log.mu);
      log.fs_hz = fs;
      log.delays_s.push_back((static_cast<double>(b->fused_time_ns) - last_ns) * 1e-9);
      log.first_index.push_back(b->first_index);
      log.first_ns.push_back(b->mono_time_ns);
    }
  }
};

PluginRegistries registries() {
  PluginRegistries reg;
  register_builtin_plugins(reg);
  outputs::PublisherDescriptor d;
  d.type = "delay-probe";
  d.summary = "test: records acquisition->fused delays";
  d.settings_markdown = [] { return std::string(); };
  d.create = [](const config::RawNode&, const config::Context&) {
    return std::make_unique<DelayProbe>();
  };
  reg.publishers.push_back(d);
  return reg;
}

std::string config_text(const std::string& speed) {
  // paper-sec4: 10 kHz piezo, 200 Hz quartz (ratio 50); 20 ms steps of 200 samples.
  return "sources:\n"
         "  - name: sim\n    type: simulated\n    settings:\n"
         "      speed: " +
         speed +
         "\n      block_period_s: 0.02\n      duration_s: 2\n"
         "      channels:\n"
         "        - {piezo_stream: p, quartz_stream: q, scenario: {name: paper-sec4, seed: 3}}\n"
         "streams:\n  - {name: p, rate_hz: 10000}\n  - {name: q, rate_hz: 200}\n"
         "channels:\n  - {name: c, high: p, low: q, ratio: 50}\n"
         "http: {enabled: false}\n"
         "outputs:\n"
         "  publishers:\n    - {name: probe, type: delay-probe, queue_blocks: 1024}\n"
         "logging: {level: warn}\n";
}

/// Runs the daemon until the probe holds `blocks` blocks (bounded, 20 s); the smallest value
/// the engine's own delay gauge showed meanwhile goes to `engine_min_delay_s`.
void run_until(const std::string& speed, std::size_t blocks, double& engine_min_delay_s) {
  {
    std::lock_guard lock(probe_log().mu);
    probe_log().delays_s.clear();
    probe_log().first_index.clear();
    probe_log().first_ns.clear();
  }
  const PluginRegistries reg = registries();
  config::Diagnostics diag("test");
  const YAML::Node root = config::load_string(config_text(speed), diag);
  auto cfg = load_config(root, diag, reg);
  ASSERT_TRUE(cfg) << diag.to_string();
  Daemon d(reg);
  d.start(*cfg);
  engine_min_delay_s = 1e9;
  const auto limit = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  for (;;) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    if (d.engine()->status().blocks.load() > 0) {
      engine_min_delay_s = std::min(engine_min_delay_s, d.engine()->status().last_delay_s.load());
    }
    std::lock_guard lock(probe_log().mu);
    if (probe_log().delays_s.size() >= blocks || std::chrono::steady_clock::now() > limit) break;
  }
  d.stop();
}

TEST(PipelineDelay, RealtimeBlocksAreNeverFusedBeforeTheirLastSampleExists) {
  double engine_min = 0.0;
  run_until("realtime", 40, engine_min);  // 40 blocks of 20 ms: 0.8 s
  ProbeLog& log = probe_log();
  std::lock_guard lock(log.mu);
  ASSERT_GE(log.delays_s.size(), 40U);
  const double min_delay = *std::min_element(log.delays_s.begin(), log.delays_s.end());
  EXPECT_GE(min_delay, 0.0) << "a block was fused before its last sample was acquired";
  EXPECT_GE(engine_min, 0.0) << "vibfuse_fusion_delay_seconds went negative";
  // Paced stamps are the scheduled sample times: first_ns advances exactly index / fs.
  for (std::size_t i = 1; i < log.first_index.size(); ++i) {
    const double dt_ns = static_cast<double>(log.first_ns[i] - log.first_ns[0]);
    const double want_ns =
        static_cast<double>(log.first_index[i] - log.first_index[0]) * 1e9 / log.fs_hz;
    ASSERT_NEAR(dt_ns, want_ns, 2.0) << "block " << i;
  }
}

TEST(PipelineDelay, MaxSpeedStampsAreNotInTheFutureEither) {
  double engine_min = 0.0;
  run_until("max", 80, engine_min);
  ProbeLog& log = probe_log();
  std::lock_guard lock(log.mu);
  ASSERT_GE(log.delays_s.size(), 80U);
  EXPECT_GE(*std::min_element(log.delays_s.begin(), log.delays_s.end()), 0.0);
  EXPECT_GE(engine_min, 0.0);
}

// At speed 20 samples are acquired 1/20 of a period apart: the stamps must say so, or the last
// sample of a long write lands in the future and the delay gauge goes negative (it did, -0.4 ms).
TEST(PipelineDelay, FasterThanRealTimeStampsFollowTheReplayClock) {
  double engine_min = 0.0;
  run_until("20", 80, engine_min);  // 2 s of signal: 100 blocks
  ProbeLog& log = probe_log();
  std::lock_guard lock(log.mu);
  ASSERT_GE(log.delays_s.size(), 80U);
  EXPECT_GE(engine_min, 0.0) << "vibfuse_fusion_delay_seconds went negative";
  for (std::size_t i = 1; i < log.first_index.size(); ++i) {
    const double dt_ns = static_cast<double>(log.first_ns[i] - log.first_ns[0]);
    const double want_ns =
        static_cast<double>(log.first_index[i] - log.first_index[0]) * 1e9 / (20.0 * log.fs_hz);
    ASSERT_NEAR(dt_ns, want_ns, 2.0) << "block " << i;
  }
}

}  // namespace
}  // namespace vibfuse::daemon
