// The fusion engine end to end without threads: stream queues in, real fusion::Channel, fused
// blocks out through a publisher ring. The signal is analytic (a sine, a constant piezo offset),
// so the expected fused output is known exactly: the sine.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <numbers>
#include <thread>

#include "vibfuse/daemon/engine.hpp"

namespace vibfuse::daemon {
namespace {

constexpr double kFs2 = 1000.0;
constexpr int kR = 10;
constexpr double kDrift = 0.3;  // m/s^2, constant piezo offset
constexpr std::size_t kBlock = 100;

double signal(double t) {
  return std::sin(2 * std::numbers::pi * 5.0 * t);
}

fusion::ChannelParams params() {
  fusion::ChannelParams p;
  p.fs2_hz = kFs2;
  p.ratio = kR;
  p.drift.method = fusion::DriftMethod::local_poly;
  p.drift.order_q = 1;
  p.drift.observation_var = 1e-4;
  p.denoise.method = fusion::DenoiseMethod::none;
  // Unused with denoise none, but validated: it may not exceed drift.observation_var.
  p.denoise.measurement_var = 1e-4;
  return p;
}

struct Rig {
  acquisition::StreamQueue hi{64};
  acquisition::StreamQueue lo{64};
  FusedRing ring{4096};
  std::unique_ptr<Engine> engine;
  std::int64_t k2 = 0;
  explicit Rig(std::int64_t degraded_after_high_samples = 5 * kR) {
    EngineChannel ch;
    ch.info.id = 0;
    ch.info.name = "c";
    ch.info.fs_hz = kFs2;
    ch.state = std::make_unique<ChannelState>(params(), 4096, degraded_after_high_samples);
    ch.high = &hi;
    ch.low = &lo;
    ch.window_samples = 1000;
    std::vector<EngineChannel> v;
    v.push_back(std::move(ch));
    engine = std::make_unique<Engine>(std::move(v), std::vector<FusedRing*>{&ring});
  }
  /// One 0.1 s step: a high block and (optionally) the low block of the same interval, fused
  /// at once unless `run` is false (a producer thread of its own then publishes them).
  void step(bool with_low, bool run = true) {
    // A source at maximum speed waits while a queue is over half full, as the simulated one.
    while (!run && (hi.fill() * 2 >= hi.capacity() || lo.fill() * 2 >= lo.capacity())) {
      std::this_thread::yield();
    }
    auto* b = hi.acquire();
    ASSERT_NE(b, nullptr);
    b->first_index = k2;
    b->count = kBlock;
    b->mono_time_ns = mono_now_ns();
    for (std::size_t i = 0; i < kBlock; ++i) {
      b->samples[i] =
          signal(static_cast<double>(k2 + static_cast<std::int64_t>(i)) / kFs2) + kDrift;
    }
    // A source publishes the high block first, the low one after (the simulated source's order).
    hi.publish(b);
    if (with_low) {
      auto* l = lo.acquire();
      ASSERT_NE(l, nullptr);
      l->first_index = k2 / kR;
      l->count = kBlock / kR;
      for (std::size_t j = 0; j < l->count; ++j) {
        l->samples[j] =
            signal(static_cast<double>(l->first_index + static_cast<std::int64_t>(j)) * kR / kFs2);
      }
      lo.publish(l);
    }
    k2 += kBlock;
    if (run) engine->run_once();
  }
  /// Drains the ring; returns the largest |fused - signal| and whether any block was degraded.
  std::pair<double, bool> drain(std::size_t* samples = nullptr) {
    double worst = 0.0;
    bool degraded = false;
    while (const outputs::FusedBlock* f = ring.next()) {
      for (std::uint32_t i = 0; i < f->count; ++i) {
        const double t = static_cast<double>(f->first_index + i) / kFs2;
        worst = std::max(worst, std::abs(f->samples[i] - signal(t)));
      }
      degraded = degraded || (f->flags & outputs::kFusedDegraded) != 0;
      if (samples) *samples += f->count;
    }
    return {worst, degraded};
  }
};

TEST(Engine, FusesDegradesKeepsTheLastDriftModelAndRecovers) {
  Rig r;
  for (int i = 0; i < 20; ++i) r.step(true);  // 2 s: converge
  r.drain();
  for (int i = 0; i < 10; ++i) r.step(true);  // 1 s converged
  std::size_t n = 0;
  auto [err, degraded] = r.drain(&n);
  EXPECT_EQ(n, 10 * kBlock);
  EXPECT_LT(err, 0.02) << "fused output should be the sine once the offset is learnt";
  EXPECT_FALSE(degraded);
  const ChannelStatus& st = *r.engine->channels()[0].status;
  EXPECT_NEAR(st.drift.load(), kDrift, 0.02);
  EXPECT_NEAR(st.fused_rms.load(), 1.0 / std::sqrt(2.0), 0.02);  // RMS of a unit sine
  EXPECT_NEAR(st.fused_peak.load(), 1.0, 0.03);

  // The quartz stream stops: the channel goes degraded and keeps correcting.
  for (int i = 0; i < 10; ++i) r.step(false);
  std::tie(err, degraded) = r.drain();
  EXPECT_TRUE(degraded);
  EXPECT_EQ(st.degraded.load(), 1);
  EXPECT_LT(err, 0.03) << "the last drift model still removes the offset";

  // It returns: recovery.
  for (int i = 0; i < 5; ++i) r.step(true);
  r.drain();
  EXPECT_EQ(st.degraded.load(), 0);
  EXPECT_EQ(st.degraded_events.load(), 1U);
  EXPECT_EQ(st.fused.load(), static_cast<std::uint64_t>(r.k2));
  EXPECT_EQ(st.high_in.load(), static_cast<std::uint64_t>(r.k2));
  EXPECT_EQ(r.engine->status().blocks.load(), static_cast<std::uint64_t>(r.k2) / kBlock);
}

// A source running ahead (a replay at maximum speed, or a backlog after a pause of the fusion
// thread) keeps publishing high blocks while a pass fuses them: their quartz partners, published
// just after each, must be paired as they come, not after every high block queued meanwhile,
// else the channel goes falsely degraded (seen as `low_rate_lost` alarms at --speed max).
TEST(Engine, ASourceRunningAheadDoesNotMakeTheChannelFalselyDegraded) {
  Rig r(3 * static_cast<std::int64_t>(kBlock));  // degraded 3 blocks after the last pair
  constexpr int kSteps = 4000;
  std::atomic<bool> done{false};
  std::thread producer([&] {
    for (int i = 0; i < kSteps; ++i) r.step(true, false);
    done.store(true);
  });
  std::size_t n = 0;
  bool degraded = false;
  const auto limit = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while ((!done.load() || n < static_cast<std::size_t>(kSteps) * kBlock) &&
         std::chrono::steady_clock::now() < limit) {
    if (!r.engine->run_once()) std::this_thread::yield();
    degraded = r.drain(&n).second || degraded;
  }
  producer.join();
  const ChannelStatus& st = *r.engine->channels()[0].status;
  EXPECT_EQ(n, static_cast<std::size_t>(kSteps) * kBlock);
  EXPECT_FALSE(degraded);
  EXPECT_EQ(st.degraded_events.load(), 0U);
}

TEST(Engine, AFullPublisherRingDropsAndCountsWithoutBlocking) {
  FusedRing ring(2);
  outputs::FusedBlock b;
  int accepted = 0;
  for (int i = 0; i < 5; ++i) accepted += ring.push(b) ? 1 : 0;
  EXPECT_EQ(accepted, 2);
  EXPECT_EQ(ring.pushed(), 2U);
  EXPECT_EQ(ring.dropped(), 3U);
  // The consumer sees the accepted blocks, then nothing.
  EXPECT_NE(ring.next(), nullptr);
  EXPECT_NE(ring.next(), nullptr);
  EXPECT_EQ(ring.next(), nullptr);
}

TEST(Engine, TheStallTestHookStopsHeartbeatAndFusionButNotStop) {
  Rig r;
  r.engine->start();
  const auto hb = [&] { return r.engine->status().heartbeat.load(); };
  const auto wait_until = [](auto pred) {
    const auto limit = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (!pred() && std::chrono::steady_clock::now() < limit) {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    return pred();
  };
  const std::uint64_t h0 = hb();
  ASSERT_TRUE(wait_until([&] { return hb() > h0 + 2; })) << "the thread runs";
  r.engine->stall_for_test();
  // Once the pass in flight ends the heartbeat freezes; a block queued after that stays unfused.
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const std::uint64_t frozen = hb();
  auto* b = r.hi.acquire();
  ASSERT_NE(b, nullptr);
  b->first_index = 0;
  b->count = kBlock;
  r.hi.publish(b);
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_EQ(hb(), frozen);
  EXPECT_EQ(r.engine->status().blocks.load(), 0U);
  // stop() still returns and fuses what was queued.
  r.engine->stop();
  EXPECT_EQ(r.engine->status().blocks.load(), 1U);
}

}  // namespace
}  // namespace vibfuse::daemon
