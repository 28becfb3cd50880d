// The monitoring publisher with operating states, learned baselines and capture triggers, on its
// own thread: the state series, the per-state baseline, the capture requests (with their sidecar
// facts) it puts on the bus, and an operator's relearn command taken from the bus.
#include <gtest/gtest.h>
#include <unistd.h>

#include "test_support.hpp"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <thread>

#include "vibfuse/alarms/baseline_store.hpp"
#include "vibfuse/alarms/publisher.hpp"

namespace vibfuse::alarms {
namespace {

using namespace std::chrono_literals;
using test::metric;
namespace fs = std::filesystem;

TEST(MonitoringPublisherStates, StatesBaselinesCaptureRequestsAndRelearn) {
  const fs::path dir =
      fs::temp_directory_path() / ("vibfuse-pubstates-" + std::to_string(getpid()));
  fs::remove_all(dir);
  const std::string file = (dir / "baselines.json").string();
  config::Diagnostics d;
  const std::string yaml =
      "indicators: {shaft_speed_hz: 25, speed_search: {tolerance: 0.25}}\n"
      "alarms:\n"
      "  states: {min_dwell_s: 1, settle_s: 0, list: [{name: slow, max_speed_hz: 22},\n"
      "                                               {name: fast, min_speed_hz: 22}]}\n"
      "  rules: [{indicator: velocity_rms_mm_s, learned: {zone_bc: 2.8, zone_cd: 4.5}}]\n"
      "  running: {threshold: 0.1}\n"
      "  baselines: {learn_s: 4, file: \"" +
      file +
      "\", save_period_s: 0.2}\n"
      "captures: {interval_s: 30, on_state_change: true}\n";
  const auto node = config::load_string(yaml, d);
  auto pub = monitoring_publisher_descriptor().create(config::RawNode{node, "settings"},
                                                      config::Context{d, "settings"});
  ASSERT_NE(pub, nullptr) << d.to_string();

  const double fs = 5120;
  prometheus::Registry registry;
  outputs::EventBus bus;
  outputs::EventBus::Reader reader(bus);
  outputs::PublisherContext ctx;
  ctx.channels = {outputs::ChannelInfo{0, "mill", fs, {}}};
  ctx.registry = &registry;
  ctx.events = &bus;
  // 10 s with the shaft line at 20 Hz (slow), then 10 s at 25 Hz (fast); 0.2 m/s^2: 1.13 and
  // 0.90 mm/s velocity RMS.
  outputs::FusedBlock blk;
  std::int64_t idx = 0;
  double phase = 0;
  const auto total = static_cast<std::int64_t>(20 * fs);
  std::atomic<bool> fed{false};
  ctx.next = [&]() -> const outputs::FusedBlock* {
    if (idx >= total) {
      fed = true;
      return nullptr;
    }
    blk.count = acquisition::kBlockCapacity;
    blk.first_index = idx;
    for (std::uint32_t i = 0; i < blk.count; ++i) {
      phase += (idx + i < total / 2 ? 20.0 : 25.0) / fs;
      blk.samples[i] = 0.2 * std::sin(2 * std::numbers::pi * phase);
    }
    idx += blk.count;
    return &blk;
  };
  std::stop_source stop;
  ctx.stop = stop.get_token();
  std::thread host([&] { pub->run(ctx); });
  const auto until = std::chrono::steady_clock::now() + 20s;
  while (!fed && std::chrono::steady_clock::now() < until) std::this_thread::sleep_for(5ms);
  std::this_thread::sleep_for(100ms);

  EXPECT_EQ(metric(registry, "vibfuse_machine_state", {{"state", "fast"}}), 1.0);
  EXPECT_EQ(metric(registry, "vibfuse_machine_state", {{"state", "slow"}}), 0.0);
  // Exported in m/s (docs/metrics.md, "Indicator families"); the rules work in mm/s.
  const double v_slow = 0.2 / (2 * std::numbers::pi * 20.0) / std::sqrt(2.0);
  const std::string base_family = "vibfuse_velocity_rms_baseline_meters_per_second";
  const double base_slow = metric(registry, base_family, {{"state", "slow"}});
  EXPECT_NEAR(base_slow, v_slow, 0.02 * v_slow);
  // The levels in effect are the fast state's: its baseline + 0.25 x 2.8 mm/s.
  const double base_fast = metric(registry, base_family, {{"state", "fast"}});
  EXPECT_NEAR(
      metric(registry, "vibfuse_velocity_rms_threshold_meters_per_second", {{"level", "alert"}}),
      base_fast + 0.7e-3, 1e-12);

  // The capture requests: one at the start of each state (the interval is 30 s: none).
  std::vector<outputs::Event> requests;
  std::vector<std::string> facts;
  outputs::Event e;
  while (reader.next(e)) {
    if (e.kind == outputs::EventKind::kCaptureRequest) requests.push_back(e);
    if (e.kind == outputs::EventKind::kCaptureInfo) facts.emplace_back(e.name_view());
  }
  ASSERT_EQ(requests.size(), 2U);
  EXPECT_EQ(requests[0].name_view(), "state_change");
  EXPECT_EQ(requests[1].name_view(), "state_change");
  // The second one: after the speed change at 10 s plus the 1 s dwell, within a window hop.
  EXPECT_NEAR(static_cast<double>(requests[1].sample_index) / fs, 11.0, 0.75);
  EXPECT_NE(std::find(facts.begin(), facts.end(), "state=fast"), facts.end());
  EXPECT_NE(std::find(facts.begin(), facts.end(), "speed_hz"), facts.end());
  EXPECT_NE(std::find(facts.begin(), facts.end(), "velocity_rms_mm_s"), facts.end());

  // An operator's relearn (POST /api/v1/baselines/relearn puts this on the bus).
  outputs::Event relearn;
  relearn.kind = outputs::EventKind::kRelearn;
  relearn.channel = outputs::kAllChannels;
  bus.publish(relearn);
  const auto until2 = std::chrono::steady_clock::now() + 5s;
  while (std::chrono::steady_clock::now() < until2 &&
         metric(registry, "vibfuse_baseline_learning_progress_ratio", {{"state", "slow"}}) != 0.0) {
    std::this_thread::sleep_for(5ms);
  }
  EXPECT_EQ(metric(registry, "vibfuse_baseline_learning_progress_ratio", {{"state", "slow"}}), 0.0);
  EXPECT_TRUE(std::isnan(metric(registry, base_family, {{"state", "slow"}})));
  stop.request_stop();
  host.join();
  const auto stored = load_baselines(file);
  ASSERT_EQ(stored.status, BaselineLoad::kLoaded) << stored.error;
  for (const auto& r : stored.data.channels.at("mill")) EXPECT_FALSE(r.done) << r.state;
  fs::remove_all(dir);
}

}  // namespace
}  // namespace vibfuse::alarms
