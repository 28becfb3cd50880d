// The fusion engine end to end, driven pass by pass (and on its own thread with a doorbell):
// stream queues in, real fusion::Channel, fused blocks out through a publisher ring. The signal
// is analytic (a sine, a constant piezo offset),
// so the expected fused output is known exactly: the sine.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <numbers>
#include <thread>
#include <vector>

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

// With a doorbell, as in the daemon: a pass looks only at the channels whose queues rang (the
// bell's ready set), and with many producers ringing while the engine's own thread sleeps on the
// bell every block is still fused, none held back by a missed ring.
/// Channels c = 0..n-1 on queues whose doorbell slots are 2c (high) and 2c + 1 (low).
struct BellRig {
  acquisition::Doorbell bell;
  std::vector<std::unique_ptr<acquisition::StreamQueue>> queues;
  FusedRing ring{4096};
  std::unique_ptr<Engine> engine;
  explicit BellRig(std::size_t channels) {
    std::vector<EngineChannel> v;
    for (std::size_t c = 0; c < channels; ++c) {
      for (int q = 0; q < 2; ++q) {
        queues.push_back(std::make_unique<acquisition::StreamQueue>(16));
        queues.back()->set_doorbell(&bell, queues.size() - 1);
      }
      EngineChannel ch;
      ch.info.id = static_cast<std::uint32_t>(c);
      ch.info.name = "c" + std::to_string(c);
      ch.info.fs_hz = kFs2;
      // Degraded 3 blocks after the last pair: a high block fused just before its partner
      // (published right after it) is not a loss.
      ch.state = std::make_unique<ChannelState>(params(), 4096, 3 * static_cast<int>(kBlock));
      ch.high = queues[2 * c].get();
      ch.low = queues[2 * c + 1].get();
      v.push_back(std::move(ch));
    }
    engine = std::make_unique<Engine>(std::move(v), std::vector<FusedRing*>{&ring}, &bell);
  }
  acquisition::StreamQueue& high(std::size_t c) { return *queues[2 * c]; }
  acquisition::StreamQueue& low(std::size_t c) { return *queues[2 * c + 1]; }
  /// Publishes channel c's step `i` (a high block, then its low block); false if a queue was
  /// full (the caller retries later).
  static bool publish(acquisition::StreamQueue& hi, acquisition::StreamQueue& lo, std::int64_t i) {
    if (hi.fill() + 1 >= hi.capacity() || lo.fill() + 1 >= lo.capacity()) return false;
    // With the ring at most capacity - 2 full, the pool (capacity + 2) has free blocks.
    auto* b = hi.acquire();
    auto* l = lo.acquire();
    EXPECT_NE(b, nullptr);
    EXPECT_NE(l, nullptr);
    if (b == nullptr || l == nullptr) return true;  // counted as a failure above; no retry
    const std::int64_t k2 = i * static_cast<std::int64_t>(kBlock);
    b->first_index = k2;
    b->count = kBlock;
    b->mono_time_ns = mono_now_ns();
    for (std::size_t j = 0; j < kBlock; ++j) {
      b->samples[j] = signal(static_cast<double>(k2 + static_cast<std::int64_t>(j)) / kFs2) + 0.3;
    }
    l->first_index = k2 / kR;
    l->count = kBlock / kR;
    for (std::size_t j = 0; j < l->count; ++j) {
      l->samples[j] =
          signal(static_cast<double>(l->first_index + static_cast<std::int64_t>(j)) * kR / kFs2);
    }
    EXPECT_TRUE(hi.publish(b));
    EXPECT_TRUE(lo.publish(l));
    return true;
  }
};

TEST(EngineBell, APassLooksOnlyAtTheChannelsWhoseQueuesRang) {
  BellRig r(2);
  EXPECT_FALSE(r.engine->run_once()) << "the first pass looks everywhere and finds nothing";
  // A block handed over without a ring (its queue's bell detached): no pass looks for it.
  r.high(1).set_doorbell(nullptr, 2);
  r.low(1).set_doorbell(nullptr, 3);
  ASSERT_TRUE(BellRig::publish(r.high(1), r.low(1), 0));
  EXPECT_FALSE(r.engine->run_once());
  EXPECT_EQ(r.engine->channels()[1].status->high_in.load(), 0U);
  // Another channel's ring does not make a pass look at channel 1 either.
  ASSERT_TRUE(BellRig::publish(r.high(0), r.low(0), 0));
  EXPECT_TRUE(r.engine->run_once());
  EXPECT_EQ(r.engine->channels()[0].status->high_in.load(), kBlock);
  EXPECT_EQ(r.engine->channels()[1].status->high_in.load(), 0U);
  // Channel 1's slot rings: the next pass fuses its block.
  r.bell.ring(2);
  EXPECT_TRUE(r.engine->run_once());
  EXPECT_EQ(r.engine->channels()[1].status->high_in.load(), kBlock);
  EXPECT_EQ(r.engine->status().blocks.load(), 2U);
}

// Producers on their own threads (one per two channels, like a DAQ module per channel group)
// ring while the engine's thread sleeps on the bell and takes the ready set: every block is
// fused, and the output is the sine once the offset is learnt (nothing was paired late).
TEST(EngineBell, TheThreadFusesEveryBlockOfManyProducers) {
  constexpr std::size_t kChannels = 8;
  constexpr std::int64_t kSteps = 300;
  BellRig r(kChannels);
  r.engine->start();
  std::vector<std::thread> producers;
  for (std::size_t p = 0; p < kChannels / 2; ++p) {
    producers.emplace_back([&r, p] {
      for (std::int64_t i = 0; i < kSteps; ++i) {
        for (std::size_t c = 2 * p; c < 2 * p + 2; ++c) {
          while (!BellRig::publish(r.high(c), r.low(c), i)) std::this_thread::yield();
        }
        // Now and then let the engine fall asleep, so rings meet it awake and asleep.
        if (i % 7 == 0) std::this_thread::sleep_for(std::chrono::microseconds(200));
      }
    });
  }
  std::vector<std::size_t> fused(kChannels, 0);
  double worst = 0.0;
  const auto total = kChannels * static_cast<std::size_t>(kSteps) * kBlock;
  std::size_t n = 0;
  const auto limit = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (n < total && std::chrono::steady_clock::now() < limit) {
    while (const outputs::FusedBlock* f = r.ring.next()) {
      fused[f->channel] += f->count;
      n += f->count;
      if (f->first_index < 2 * static_cast<std::int64_t>(kFs2)) continue;  // converging
      for (std::uint32_t i = 0; i < f->count; ++i) {
        const double t = static_cast<double>(f->first_index + i) / kFs2;
        worst = std::max(worst, std::abs(f->samples[i] - signal(t)));
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  for (auto& t : producers) t.join();
  r.engine->stop();
  EXPECT_EQ(n, total);
  for (std::size_t c = 0; c < kChannels; ++c) {
    EXPECT_EQ(fused[c], static_cast<std::size_t>(kSteps) * kBlock) << c;
    EXPECT_EQ(r.engine->channels()[c].status->degraded_events.load(), 0U) << c;
  }
  EXPECT_LT(worst, 0.02);
}

}  // namespace
}  // namespace vibfuse::daemon
