// StreamWriter: calibration (one multiply per sample, the same values as the division form),
// batching into full blocks, partial flush, gap detection, restart
// flag, per-block timestamps, and counted drops when the pool is exhausted.
#include <gtest/gtest.h>

#include <cmath>
#include <numeric>
#include <random>

#include "helpers.hpp"
#include "vibfuse/acquisition/source.hpp"

namespace vibfuse::acquisition {
namespace {

using test::drain;

std::vector<double> ramp(std::int64_t first, std::size_t n) {
  std::vector<double> v(n);
  std::iota(v.begin(), v.end(), static_cast<double>(first));
  return v;
}

TEST(StreamWriter, AppliesCalibration) {
  StreamQueue q(4);
  // A 50 mV/g sensor with 2.5 V bias mounted inverted: raw volts -> m/s^2.
  StreamBinding b{"p", 1000.0, Calibration{0.05, 2.5, -1.0, 9.80665}};
  StreamWriter w(3, b, q);
  const std::vector<double> raw{2.5, 2.55, 2.45, 3.0};
  w.write(0, raw, 0);
  w.flush();
  auto got = drain(q);
  ASSERT_EQ(got.size(), 1U);
  // Independent derivation: 2.55 V is +0.05 V over bias = +1 g, inverted = -9.80665 m/s^2.
  const std::vector<double> expect{0.0, -9.80665, 9.80665, -10.0 * 9.80665};
  ASSERT_EQ(got[0].samples.size(), expect.size());
  for (std::size_t i = 0; i < expect.size(); ++i) {
    EXPECT_NEAR(got[0].samples[i], expect[i], 1e-9) << i;
  }
}

// The writer multiplies by one gain instead of dividing every sample by the sensitivity: at
// sensitivity 1 (raw already in the unit, the simulated sources) every value is the division
// form's bit for bit, whatever the sign and unit; otherwise within two ulps of it.
TEST(StreamWriter, TheGainFormMatchesTheDivisionForm) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1e3, 1e3);
  const std::vector<Calibration> cals{{1.0, 0.0, 1.0, 1.0},
                                      {1.0, 0.25, -1.0, 9.80665},
                                      {0.05, 2.5, -1.0, 9.80665},
                                      {0.1, 0.0, 1.0, 9.80665}};
  for (std::size_t c = 0; c < cals.size(); ++c) {
    const Calibration& cal = cals[c];
    StreamQueue q(4);
    StreamWriter w(0, StreamBinding{"p", 1000.0, cal}, q);
    std::vector<double> raw(300);
    for (auto& x : raw) x = u(rng);
    w.write(0, raw, 0);
    w.flush();
    const auto got = drain(q);
    ASSERT_EQ(got.size(), 1U);
    for (std::size_t i = 0; i < raw.size(); ++i) {
      const double division = cal.sign * (raw[i] - cal.offset) / cal.sensitivity * cal.unit_to_si;
      if (cal.sensitivity == 1.0) {
        EXPECT_EQ(got[0].samples[i], division) << c << " " << i;
      } else {
        EXPECT_LE(std::abs(got[0].samples[i] - division),
                  2.0 * std::abs(std::nextafter(division, 0.0) - division))
            << c << " " << i;
      }
    }
  }
}

TEST(StreamWriter, BatchesFullBlocksAndFlushesPartial) {
  StreamQueue q(8);
  StreamWriter w(1, StreamBinding{"p", 1000.0, {}}, q);
  // 1300 samples written in uneven pieces: two full blocks are published on their own.
  std::int64_t k = 0;
  for (std::size_t n : {100U, 700U, 1U, 499U}) {
    const auto v = ramp(k, n);
    w.write(k, v, 0);
    k += static_cast<std::int64_t>(n);
  }
  auto got = drain(q);
  ASSERT_EQ(got.size(), 2U);
  EXPECT_EQ(got[0].first_index, 0);
  EXPECT_EQ(got[1].first_index, static_cast<std::int64_t>(kBlockCapacity));
  EXPECT_EQ(got[0].samples.size(), kBlockCapacity);
  w.flush();
  auto rest = drain(q);
  ASSERT_EQ(rest.size(), 1U);
  EXPECT_EQ(rest[0].first_index, 2 * static_cast<std::int64_t>(kBlockCapacity));
  EXPECT_EQ(rest[0].samples.size(), 1300U - 2 * kBlockCapacity);
  // Every sample equals its index (identity calibration), so blocks hold consecutive indices.
  for (const auto& blk : {got[0], got[1], rest[0]}) {
    for (std::size_t i = 0; i < blk.samples.size(); ++i) {
      ASSERT_EQ(blk.samples[i], static_cast<double>(blk.first_index + static_cast<long>(i)));
    }
  }
  EXPECT_EQ(w.next_index(), 1300);
  // Only the very first block is flagged as a (re)start; no gaps.
  EXPECT_EQ(got[0].flags, kBlockRestart);
  EXPECT_EQ(got[1].flags, 0U);
  EXPECT_EQ(rest[0].flags, 0U);
  w.flush();
  EXPECT_TRUE(drain(q).empty()) << "flushing with nothing pending publishes nothing";
}

TEST(StreamWriter, IndexJumpFlushesAndFlagsGap) {
  StreamQueue q(8);
  StreamWriter w(1, StreamBinding{"p", 1000.0, {}}, q);
  w.write(0, ramp(0, 10), 0);
  w.write(10, ramp(10, 5), 0);
  w.write(40, ramp(40, 5), 0);  // 25 samples missing
  w.write(45, ramp(45, 5), 0);
  w.flush();
  auto got = drain(q);
  ASSERT_EQ(got.size(), 2U);
  EXPECT_EQ(got[0].first_index, 0);
  EXPECT_EQ(got[0].samples.size(), 15U);
  EXPECT_EQ(got[1].first_index, 40);
  EXPECT_EQ(got[1].samples.size(), 10U);
  EXPECT_TRUE(got[1].flags & kBlockGapBefore);
  EXPECT_FALSE(got[0].flags & kBlockGapBefore);
  EXPECT_EQ(w.gaps(), 1U);
}

TEST(StreamWriter, CallerFlagsAndRestart) {
  StreamQueue q(8);
  StreamWriter w(1, StreamBinding{"p", 1000.0, {}}, q);
  w.write(0, ramp(0, 4), 0);
  w.write(4, ramp(4, 4), 0, kBlockClipped);
  w.flush();
  auto a = drain(q);
  ASSERT_EQ(a.size(), 1U);
  EXPECT_TRUE(a[0].flags & kBlockClipped);
  w.mark_restart();
  w.write(0, ramp(0, 4), 0);  // the restarted plugin counts from 0 again
  w.flush();
  auto b = drain(q);
  ASSERT_EQ(b.size(), 1U);
  EXPECT_TRUE(b[0].flags & kBlockRestart);
  EXPECT_TRUE(b[0].flags & kBlockGapBefore);
  EXPECT_FALSE(b[0].flags & kBlockClipped) << "clipped applies to the write that said so";
}

TEST(StreamWriter, BlockTimestampFollowsNominalRate) {
  StreamQueue q(8);
  StreamWriter w(1, StreamBinding{"p", 1000.0, {}}, q);  // 1 ms per sample
  const auto v = ramp(0, kBlockCapacity + 10);
  w.write(0, v, 5'000'000);
  w.flush();
  auto got = drain(q);
  ASSERT_EQ(got.size(), 2U);
  EXPECT_EQ(got[0].mono_time_ns, 5'000'000);
  EXPECT_EQ(got[1].mono_time_ns, 5'000'000 + static_cast<std::int64_t>(kBlockCapacity) * 1'000'000);
}

TEST(StreamWriter, PoolExhaustionDropsAndCounts) {
  StreamQueue q(1);  // ring of 1, pool of 3
  StreamWriter w(1, StreamBinding{"p", 1000.0, {}}, q);
  // The consumer pops but holds blocks, so the pool empties.
  std::vector<SampleBlock*> held;
  std::int64_t k = 0;
  std::uint64_t written = 0;
  for (int i = 0; i < 6; ++i) {
    const auto v = ramp(k, kBlockCapacity);
    w.write(k, v, 0);
    k += kBlockCapacity;
    written += kBlockCapacity;
    if (SampleBlock* b = q.pop()) held.push_back(b);
  }
  EXPECT_EQ(held.size(), 3U);
  EXPECT_GT(w.dropped_no_block(), 0U);
  const std::uint64_t delivered = held.size() * kBlockCapacity;
  EXPECT_EQ(delivered + w.dropped_samples_no_block() + q.counters().dropped_samples.load(),
            written);
  for (auto* b : held) q.recycle(b);
  // After the consumer catches up, the next block says samples were lost before it.
  w.write(k, ramp(k, 3), 0);
  w.flush();
  auto got = drain(q);
  ASSERT_EQ(got.size(), 1U);
  EXPECT_EQ(got[0].first_index, k);
  EXPECT_TRUE(got[0].flags & kBlockGapBefore);
}

}  // namespace
}  // namespace vibfuse::acquisition
