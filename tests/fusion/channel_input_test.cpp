// The channel's input side (fusion::ChannelInput), alignment by index: pairs (k1, r*k1) exactly, on
// time, late (from the history ring) or early (pending), across gaps in either stream, across a
// sample-clock restart, and degraded mode. The test double records every call; the high-rate values
// encode their own index so a pair's correctness is checked from the data, independently of the
// aligner's bookkeeping.
#include <gtest/gtest.h>

#include <cmath>
#include <numeric>

#include "vibfuse/fusion/channel_input.hpp"

namespace vibfuse::fusion {
namespace {

struct Update {
  std::int64_t k1;
  double x1;
  double x2;
};

/// Records what the input side asks of the filter; process() copies input to output.
struct RecordingFuser {
  std::vector<Update> updates;
  std::vector<std::pair<std::int64_t, std::size_t>> processed;  // (first_k2, n)
  int resets = 0;
  void update_low(std::int64_t k1, double x1, double x2) { updates.push_back({k1, x1, x2}); }
  void process(std::int64_t first, std::span<const double> x2, std::span<double> out) {
    processed.emplace_back(first, x2.size());
    std::copy(x2.begin(), x2.end(), out.begin());
  }
  void reset_denoiser() { ++resets; }
};

constexpr int kR = 4;
// Value of high-rate sample k2 and low-rate sample k1: distinct, index-encoding.
double hv(std::int64_t k2) {
  return static_cast<double>(k2);
}
double lv(std::int64_t k1) {
  return 1e6 + static_cast<double>(k1);
}

struct Rig {
  RecordingFuser f;
  BasicChannelInput<RecordingFuser> a{f, kR, 64, 16, 3 * kR};
  std::vector<double> out = std::vector<double>(64);

  InputResult high(std::int64_t first, std::size_t n, bool restart = false, double offset = 0.0) {
    if (out.size() < n) out.resize(n);  // the output span must cover the block
    std::vector<double> x(n);
    for (std::size_t i = 0; i < n; ++i) x[i] = hv(first + static_cast<std::int64_t>(i)) + offset;
    return a.push_high(first, x, restart, std::span<double>(out.data(), n), f);
  }
  void low(std::int64_t first, std::size_t n, bool restart = false, double offset = 0.0) {
    std::vector<double> x(n);
    for (std::size_t i = 0; i < n; ++i) x[i] = lv(first + static_cast<std::int64_t>(i)) + offset;
    a.push_low(first, x, restart, f);
  }
};

/// Every recorded update must pair low sample k1 with high sample r*k1.
void expect_exact_pairs(const RecordingFuser& f) {
  for (const auto& u : f.updates) {
    EXPECT_DOUBLE_EQ(u.x1, lv(u.k1)) << "k1=" << u.k1;
    EXPECT_DOUBLE_EQ(u.x2, hv(u.k1 * kR)) << "k1=" << u.k1;
  }
}

TEST(ChannelInputPairing, EarlyLowSamplesPairAtTheirExactPositionInsideTheBlock) {
  Rig r;
  r.low(0, 4);  // k1 = 0..3 -> partners 0, 4, 8, 12
  const InputResult res = r.high(0, 16);
  EXPECT_EQ(res.count, 16U);
  EXPECT_FALSE(res.gap_before);
  EXPECT_FALSE(res.degraded);
  ASSERT_EQ(r.f.updates.size(), 4U);
  expect_exact_pairs(r.f);
  // Processing is split at each partner: [0,0) skipped, [0,4), [4,8), [8,12), [12,16).
  const std::vector<std::pair<std::int64_t, std::size_t>> want{{0, 4}, {4, 4}, {8, 4}, {12, 4}};
  EXPECT_EQ(r.f.processed, want);
  // Output is the input, in order (the double copies): nothing lost or moved.
  for (int i = 0; i < 16; ++i) EXPECT_DOUBLE_EQ(r.out[static_cast<std::size_t>(i)], hv(i));
  EXPECT_EQ(r.a.counters().paired, 4U);
  EXPECT_EQ(r.a.counters().paired_late, 0U);
}

TEST(ChannelInputPairing, LateLowSamplesFindTheirPartnerInTheHistory) {
  Rig r;
  r.high(0, 16);
  r.high(16, 16);
  EXPECT_TRUE(r.f.updates.empty());
  r.low(0, 8);  // partners 0..28, all already seen
  ASSERT_EQ(r.f.updates.size(), 8U);
  expect_exact_pairs(r.f);
  EXPECT_EQ(r.a.counters().paired_late, 8U);
  EXPECT_EQ(r.a.counters().unpaired, 0U);
}

TEST(ChannelInputPairing, TooLateForTheHistoryIsCountedNotMispaired) {
  Rig r;                                           // history 64 samples
  for (int b = 0; b < 8; ++b) r.high(b * 16, 16);  // k2 0..127
  r.low(0, 32);  // partners 0..124: those older than 64 samples are gone
  expect_exact_pairs(r.f);
  const auto& c = r.a.counters();
  EXPECT_EQ(c.paired + c.unpaired, 32U);
  EXPECT_EQ(c.paired, 16U);  // partners 64..124 are the last 64 samples
  EXPECT_EQ(r.f.updates.front().k1, 16);
}

TEST(ChannelInputPairing, HighRateGapIsCountedResetsTheDenoiserAndNeverShiftsPairs) {
  Rig r;
  r.low(0, 2);
  r.high(0, 8);
  r.low(2, 6);     // k1 2..7, partners 8..28
  r.high(16, 16);  // k2 8..15 missing: partners 8 and 12 are lost
  EXPECT_EQ(r.a.counters().high_gaps, 1U);
  EXPECT_EQ(r.a.counters().high_gap_samples, 8U);
  EXPECT_EQ(r.f.resets, 1);
  EXPECT_EQ(r.a.counters().unpaired, 2U);
  expect_exact_pairs(r.f);
  std::vector<std::int64_t> k1s;
  for (const auto& u : r.f.updates) k1s.push_back(u.k1);
  EXPECT_EQ(k1s, (std::vector<std::int64_t>{0, 1, 4, 5, 6, 7}));
  // The next contiguous block is not flagged again.
  r.low(8, 1);
  const InputResult res = r.high(32, 8);
  EXPECT_FALSE(res.gap_before);
}

TEST(ChannelInputPairing, HighRateGapFlagsTheBlock) {
  Rig r;
  r.low(0, 1);
  r.high(0, 8);
  r.low(1, 4);
  const InputResult res = r.high(12, 8);
  EXPECT_TRUE(res.gap_before);
  EXPECT_EQ(res.first_k2, 12);
}

TEST(ChannelInputPairing, LowRateGapIsCountedAndLaterPairsStayExact) {
  Rig r;
  r.low(0, 2);
  r.low(5, 3);  // k1 2..4 missing
  r.high(0, 32);
  EXPECT_EQ(r.a.counters().low_gaps, 1U);
  EXPECT_EQ(r.a.counters().low_gap_samples, 3U);
  expect_exact_pairs(r.f);
  std::vector<std::int64_t> k1s;
  for (const auto& u : r.f.updates) k1s.push_back(u.k1);
  EXPECT_EQ(k1s, (std::vector<std::int64_t>{0, 1, 5, 6, 7}));
}

TEST(ChannelInputPairing, DegradedWhenLowStopsAndRecoversWhenItReturns) {
  Rig r;  // degraded after 3 low periods = 12 high samples past the last pair
  r.low(0, 2);
  EXPECT_FALSE(r.high(0, 8).degraded);  // last pair at 4, newest 7
  // No more low samples; the newest sample moves away from the last pair (k2 = 4).
  EXPECT_FALSE(r.high(8, 8).degraded);  // 15 - 4 = 11 <= 12
  EXPECT_FALSE(r.a.degraded());
  EXPECT_TRUE(r.high(16, 8).degraded);  // 23 - 4 = 19 > 12
  EXPECT_TRUE(r.a.degraded());
  // Still corrected: the filter keeps processing every sample while degraded.
  std::size_t processed = 0;
  for (const auto& p : r.f.processed) processed += p.second;
  EXPECT_EQ(processed, 24U);
  EXPECT_EQ(r.a.counters().degraded_events, 1U);
  // Data returns (k1 2..5 arrive late; 6.. early).
  r.low(2, 6);
  EXPECT_FALSE(r.high(24, 8).degraded);
  EXPECT_FALSE(r.a.degraded());
  expect_exact_pairs(r.f);
  EXPECT_EQ(r.a.counters().degraded_events, 1U);
}

TEST(ChannelInputPairing, NoLowStreamAtAllBecomesDegraded) {
  Rig r;
  r.high(0, 8);
  EXPECT_FALSE(r.a.degraded());
  r.high(8, 8);
  EXPECT_TRUE(r.a.degraded());  // 15 - 0 > 12
}

TEST(ChannelInputPairing, SampleClockRestartOpensANewEpochWithExactPairs) {
  Rig r;
  r.low(0, 4);
  r.high(0, 16);
  ASSERT_EQ(r.f.updates.size(), 4U);
  // Both streams restart at index 0 (high block first this time). Values of the new epoch are
  // offset by 0.5 so a pair across epochs would show.
  const InputResult res = r.high(0, 16, true, 0.5);
  EXPECT_TRUE(res.gap_before);
  EXPECT_GT(res.first_k2, 15) << "channel indices keep increasing";
  EXPECT_EQ(res.first_k2 % kR, 0);
  r.low(0, 8, true, 0.5);
  r.high(16, 16, 0, 0.5);
  EXPECT_EQ(r.a.counters().epochs, 1U);
  ASSERT_EQ(r.f.updates.size(), 12U) << "4 old + 4 late (history) + 4 early";
  for (std::size_t i = 4; i < r.f.updates.size(); ++i) {
    const auto& u = r.f.updates[i];
    const std::int64_t base1 = res.first_k2 / kR;
    const std::int64_t stream_k1 = u.k1 - base1;
    EXPECT_DOUBLE_EQ(u.x1, lv(stream_k1) + 0.5);
    EXPECT_DOUBLE_EQ(u.x2, hv(stream_k1 * kR) + 0.5);
  }
  // Channel indices of updates never go backwards.
  for (std::size_t i = 1; i < r.f.updates.size(); ++i) {
    EXPECT_GT(r.f.updates[i].k1, r.f.updates[i - 1].k1);
  }
}

TEST(ChannelInputPairing, BackwardsWithoutRestartFlagDropsTheOverlap) {
  Rig r;
  r.high(0, 16);
  const InputResult res = r.high(8, 16);  // 8..15 again, then 16..23
  EXPECT_EQ(res.skip, 8U);
  EXPECT_EQ(res.count, 8U);
  EXPECT_EQ(res.first_k2, 16);
  EXPECT_EQ(r.a.counters().overlap_samples, 8U);
  EXPECT_EQ(r.a.counters().epochs, 0U);
  // The kept samples land at the front of the output: the caller moves nothing.
  EXPECT_DOUBLE_EQ(r.out[0], hv(16));
  EXPECT_DOUBLE_EQ(r.out[7], hv(23));
}

TEST(ChannelInputPairing, PendingOverflowDropsTheOldestAndCounts) {
  Rig r;  // pending capacity 16
  r.low(0, 20);
  EXPECT_EQ(r.a.counters().pending_overflow, 4U);
  r.high(0, 80);
  expect_exact_pairs(r.f);
  ASSERT_EQ(r.f.updates.size(), 16U);
  EXPECT_EQ(r.f.updates.front().k1, 4);
}

/// The real channel behind its input side: whether the quartz arrives before its partners
/// (early) or several blocks after them (late), the channel gets the same updates in the same
/// order, so its drift estimate ends identical. Point observation (the input side meets the
/// partners) and window observation (the channel pairs by index itself).
void expect_late_quartz_changes_nothing(DriftObservation obs) {
  ChannelParams p;
  p.method = FusionMethod::two_stage;
  p.fs2_hz = 3200.0;
  p.ratio = 16;
  p.drift.observation = obs;
  p.denoise.method = DenoiseMethod::none;
  const std::int64_t r = p.ratio;
  const std::int64_t block = 4 * r;
  const int blocks = 200;
  std::vector<double> x2(static_cast<std::size_t>(block * blocks));
  std::vector<double> x1(x2.size() / static_cast<std::size_t>(r));
  for (std::size_t k = 0; k < x2.size(); ++k) {
    const double t = static_cast<double>(k) / p.fs2_hz;
    const double v = std::sin(2.0 * 3.141592653589793 * 7.0 * t) + 0.01 * std::sin(0.37 * k);
    x2[k] = v + 0.2 + 0.05 * t;  // the piezo drifts
    if (k % static_cast<std::size_t>(r) == 0) x1[k / static_cast<std::size_t>(r)] = v;
  }
  auto run = [&](int delay_blocks) {
    Channel c(p);
    ChannelInput in(c, p.ratio, static_cast<std::size_t>(8 * block), 64, 100 * block);
    std::vector<double> out(static_cast<std::size_t>(block));
    const auto lows = [&](int b) {
      const auto n = static_cast<std::size_t>(block / r);
      in.push_low(b * (block / r), std::span(x1).subspan(static_cast<std::size_t>(b) * n, n), false,
                  c);
    };
    for (int b = 0; b < blocks + delay_blocks; ++b) {
      if (delay_blocks == 0 && b < blocks) lows(b);
      if (b < blocks) {
        const auto at = static_cast<std::size_t>(b * block);
        (void)in.push_high(b * block, std::span(x2).subspan(at, static_cast<std::size_t>(block)),
                           false, out, c);
      }
      if (delay_blocks > 0 && b >= delay_blocks) lows(b - delay_blocks);
    }
    return std::pair{c.drift_at(block * blocks - 1), c.stats().low_updates};
  };
  const auto early = run(0);
  const auto late = run(3);
  EXPECT_GT(early.second, static_cast<std::uint64_t>(blocks));
  EXPECT_EQ(late.second, early.second);
  EXPECT_DOUBLE_EQ(late.first, early.first);
  // And it is a drift estimate: 0.2 + 0.05 t at the last sample (t = 4 s).
  const double t_end = static_cast<double>(block * blocks - 1) / p.fs2_hz;
  EXPECT_NEAR(early.first, 0.2 + 0.05 * t_end, 0.01);
}

TEST(ChannelInputPairing, LateQuartzGivesTheSameDriftPointObservation) {
  expect_late_quartz_changes_nothing(DriftObservation::point);
}

TEST(ChannelInputPairing, LateQuartzGivesTheSameDriftWindowObservation) {
  expect_late_quartz_changes_nothing(DriftObservation::window);
}

}  // namespace
}  // namespace vibfuse::fusion
