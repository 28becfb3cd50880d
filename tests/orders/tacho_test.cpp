// Tacho edge cases: missing, double and jittered pulses, a stop, counter wrap and reverse steps.
// Each is counted, nothing downstream reads NaN, and the decoder's state says when to fall back.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

#include "vibfuse/orders/tacho.hpp"
#include "vibfuse/orders/tracker.hpp"

namespace vibfuse::orders {
namespace {

constexpr double kFs = 1000.0;

struct Fed {
  std::vector<Pulse> pulses;
};

Fed feed(TachoDecoder& d, const std::vector<double>& positions) {
  Fed f;
  std::vector<Pulse> out(d.max_emit());
  for (double p : positions) {
    const std::size_t n = d.push(p, out);
    f.pulses.insert(f.pulses.end(), out.begin(), out.begin() + static_cast<std::ptrdiff_t>(n));
  }
  return f;
}

std::vector<double> steady(int n, double interval, double start = 0.0) {
  std::vector<double> v;
  for (int i = 0; i < n; ++i) v.push_back(start + interval * i);
  return v;
}

void expect_consecutive(const std::vector<Pulse>& ps) {
  for (std::size_t i = 1; i < ps.size(); ++i) {
    ASSERT_EQ(ps[i].seq, ps[i - 1].seq + 1);
    ASSERT_GT(ps[i].position, ps[i - 1].position);
  }
}

TEST(Tacho, SteadyPulsesGiveTheSpeed) {
  TachoDecoder d({}, kFs);
  const auto f = feed(d, steady(20, 100.0));  // 10 Hz
  EXPECT_EQ(f.pulses.size(), 20U);
  expect_consecutive(f.pulses);
  EXPECT_EQ(d.state(), TachoState::ok);
  EXPECT_DOUBLE_EQ(d.speed_hz(), 10.0);
}

TEST(Tacho, MissingPulsesAreCountedAndPutBack) {
  TachoDecoder d({}, kFs);
  auto pos = steady(20, 100.0);
  pos.erase(pos.begin() + 8, pos.begin() + 10);  // two pulses lost
  const auto f = feed(d, pos);
  EXPECT_EQ(d.counters().interpolated, 2U);
  ASSERT_EQ(f.pulses.size(), 20U);
  expect_consecutive(f.pulses);
  EXPECT_DOUBLE_EQ(f.pulses[8].position, 800.0);
  EXPECT_DOUBLE_EQ(f.pulses[9].position, 900.0);
}

TEST(Tacho, DoublePulseIsDropped) {
  TachoDecoder d({}, kFs);
  auto pos = steady(20, 100.0);
  pos.insert(pos.begin() + 6, 510.0);  // a second edge 10 ms after pulse 5
  const auto f = feed(d, pos);
  EXPECT_EQ(d.counters().double_pulses, 1U);
  ASSERT_EQ(f.pulses.size(), 20U);
  expect_consecutive(f.pulses);
  EXPECT_DOUBLE_EQ(f.pulses[6].position, 600.0);
}

TEST(Tacho, JitterIsCountedAndKept) {
  TachoDecoder d({}, kFs);
  auto pos = steady(20, 100.0);
  pos[10] += 20.0;  // 20 % late
  const auto f = feed(d, pos);
  EXPECT_GE(d.counters().jitter, 1U);
  EXPECT_EQ(f.pulses.size(), 20U);
  EXPECT_TRUE(std::isfinite(d.speed_hz()));
}

TEST(Tacho, BackwardsAndNonFinitePositionsAreDropped) {
  TachoDecoder d({}, kFs);
  const auto f = feed(
      d, {0.0, 100.0, 100.0, 50.0, std::nan(""), std::numeric_limits<double>::infinity(), 200.0});
  EXPECT_EQ(d.counters().backwards, 2U);
  EXPECT_EQ(d.counters().non_finite, 2U);
  EXPECT_EQ(f.pulses.size(), 3U);
}

TEST(Tacho, StopReadsTowardsZeroThenLost) {
  TachoSettings s;
  s.timeout_s = 2.0;
  TachoDecoder d(s, kFs);
  // Coast down: intervals grow 10 % each (within missing_pulse_ratio), then silence.
  std::vector<double> pos{0.0};
  double iv = 100.0;
  for (int i = 0; i < 12; ++i) {
    pos.push_back(pos.back() + iv);
    iv *= 1.1;
  }
  feed(d, pos);
  EXPECT_EQ(d.counters().interpolated, 0U);
  const double last = pos.back();
  const double before = d.speed_hz();
  d.check(last + 1000.0);  // 1 s without a pulse: at most 1 rev/s
  EXPECT_EQ(d.state(), TachoState::ok);
  EXPECT_LE(d.speed_hz(), 1.0);
  EXPECT_LT(d.speed_hz(), before);
  d.check(last + 2500.0);
  EXPECT_EQ(d.state(), TachoState::lost);
  EXPECT_EQ(d.counters().lost, 1U);
  EXPECT_TRUE(std::isnan(d.speed_hz()));  // the consumer falls back (docs/orders.md)
  // Pulses again: acquiring, then ok.
  feed(d, steady(5, 100.0, last + 10000.0));
  EXPECT_EQ(d.state(), TachoState::ok);
  EXPECT_DOUBLE_EQ(d.speed_hz(), 10.0);
}

TEST(Tacho, SilentTachoTurnsLostFromTheFirstLook) {
  TachoDecoder d({}, kFs);
  EXPECT_EQ(d.check(0.0), TachoState::acquiring);
  EXPECT_EQ(d.check(2500.0), TachoState::lost);
}

TEST(Tacho, TooManyMissingRestartsWithASequenceBreak) {
  TachoSettings s;
  s.max_missing = 4;
  TachoDecoder d(s, kFs);
  auto pos = steady(10, 100.0);
  pos.push_back(pos.back() + 1000.0);  // 9 missing
  const auto f = feed(d, pos);
  EXPECT_EQ(d.counters().restarts, 1U);
  ASSERT_EQ(f.pulses.size(), 11U);
  EXPECT_GT(f.pulses[10].seq, f.pulses[9].seq + 1);
}

TEST(Tacho, MultiToothSpeedIsPerRevolution) {
  TachoSettings s;
  s.pulses_per_rev = 4;
  s.jitter_tolerance = 0.5;
  TachoDecoder d(s, kFs);
  // Uneven teeth: 80, 120, 90, 110 samples (one revolution = 400 samples = 2.5 Hz).
  std::vector<double> pos{0.0};
  const double teeth[4] = {80, 120, 90, 110};
  for (int i = 0; i < 16; ++i) pos.push_back(pos.back() + teeth[i % 4]);
  feed(d, pos);
  EXPECT_DOUBLE_EQ(d.speed_hz(), 2.5);
  EXPECT_EQ(d.counters().double_pulses, 0U);
}

TEST(Tacho, WrappingPositionCounterIsUnwrapped) {
  TachoSettings s;
  s.position_bits = 32;
  TachoDecoder d(s, kFs);
  // A 32-bit sample index sent as signed int32 (a CAN int32 field): 2^32 - 600 reads -600; at
  // 2^32 it wraps to 0. Every interval stays 100 samples.
  std::vector<double> raw;
  for (int i = 0; i < 12; ++i) raw.push_back(-600.0 + 100.0 * i);
  const auto f = feed(d, raw);
  ASSERT_EQ(f.pulses.size(), raw.size());
  expect_consecutive(f.pulses);
  EXPECT_DOUBLE_EQ(f.pulses[0].position, 4294967296.0 - 600.0);
  for (std::size_t i = 1; i < f.pulses.size(); ++i) {
    EXPECT_DOUBLE_EQ(f.pulses[i].position - f.pulses[i - 1].position, 100.0) << i;
  }
  EXPECT_EQ(d.counters().wraps, 1U);
  EXPECT_EQ(d.counters().backwards, 0U);
  EXPECT_DOUBLE_EQ(d.speed_hz(), 10.0);
}

// A source that numbers its pulses (a DAQ pulse counter) tells the decoder how many it skipped:
// they are put back evenly even before the decoder has an interval of its own.
TEST(Tacho, KnownPulseStepInterpolatesFromTheSecondPulse) {
  TachoDecoder d({}, 1000.0);
  std::vector<Pulse> out(d.max_emit());
  EXPECT_EQ(d.push(100.0, out, 0), 1U);
  ASSERT_EQ(d.push(400.0, out, 3), 3U);  // pulses 2 and 3 were not timed
  EXPECT_DOUBLE_EQ(out[0].position, 200.0);
  EXPECT_DOUBLE_EQ(out[1].position, 300.0);
  EXPECT_DOUBLE_EQ(out[2].position, 400.0);
  EXPECT_EQ(out[2].seq, 3U);
  EXPECT_EQ(d.push(500.0, out, 1), 1U);
  EXPECT_EQ(d.counters().interpolated, 2U);
  EXPECT_EQ(d.counters().jitter, 0U);
  // Without the step the same positions read as a first interval of 300 samples, and the
  // 100-sample one after it as a double pulse.
  TachoDecoder g({}, 1000.0);
  EXPECT_EQ(g.push(100.0, out), 1U);
  EXPECT_EQ(g.push(400.0, out), 1U);
  EXPECT_EQ(g.push(500.0, out), 0U);
  EXPECT_EQ(g.counters().double_pulses, 1U);
}

TEST(PulseCounter, WrapAndReverseSteps) {
  PulseCounter c(16);
  EXPECT_TRUE(std::isnan(c.report(65533, 0.0)));  // reference
  EXPECT_DOUBLE_EQ(c.report(65534, 100.0), 100.0);
  EXPECT_DOUBLE_EQ(c.report(65535, 200.0), 200.0);
  EXPECT_DOUBLE_EQ(c.report(0, 300.0), 300.0);  // wrapped
  EXPECT_DOUBLE_EQ(c.report(2, 500.0), 500.0);  // one unreported in between
  EXPECT_TRUE(std::isnan(c.report(2, 500.0)));  // repeat: no new pulse
  EXPECT_TRUE(std::isnan(c.report(1, 600.0)));  // counted backwards
  EXPECT_EQ(c.wraps(), 1U);
  EXPECT_EQ(c.skipped(), 1U);
  EXPECT_EQ(c.reverse(), 1U);
  EXPECT_THROW(PulseCounter(1), std::invalid_argument);
}

// The whole chain with every fault at once: the tracker's outputs stay finite and right.
TEST(Tacho, FaultyPulsesStillTrackTheOrder) {
  const double fs = 25600.0, f = 20.0;
  TachoSettings ts;
  TachoDecoder d(ts, fs);
  TrackerSettings st;
  OrderTracker tr(st, 1, fs);
  const double iv = fs / f;
  std::vector<Pulse> out(d.max_emit());
  std::vector<double> block(512);
  std::size_t revs = 0;
  std::int64_t pulse_n = 0;
  for (std::int64_t k0 = 0; k0 < static_cast<std::int64_t>(10 * fs); k0 += 512) {
    for (std::size_t i = 0; i < 512; ++i) {
      const double t = static_cast<double>(k0 + static_cast<std::int64_t>(i)) / fs;
      block[i] = 1.5 * std::cos(2 * std::numbers::pi * f * t - 1.0);
    }
    tr.push_samples(k0, block);
    std::vector<Pulse> ps;
    while (static_cast<double>(pulse_n) * iv < static_cast<double>(k0 + 512)) {
      double p = static_cast<double>(pulse_n) * iv;
      const std::int64_t n = pulse_n++;
      if (n % 37 == 5) continue;         // missing
      if (n % 41 == 7) p += 0.004 * iv;  // 0.4 % jitter
      const std::size_t m = d.push(p, out);
      ps.insert(ps.end(), out.begin(), out.begin() + static_cast<std::ptrdiff_t>(m));
      if (n % 43 == 9) {  // double edge
        const std::size_t m2 = d.push(p + 0.05 * iv, out);
        ps.insert(ps.end(), out.begin(), out.begin() + static_cast<std::ptrdiff_t>(m2));
      }
    }
    d.check(static_cast<double>(k0 + 512));
    tr.push_pulses(ps);
    for (const Revolution& r : tr.take()) {
      ASSERT_TRUE(std::isfinite(r.orders[0].amplitude));
      ASSERT_TRUE(std::isfinite(r.orders[0].phase_deg));
      EXPECT_NEAR(r.orders[0].amplitude, 1.5, 0.01);
      EXPECT_NEAR(r.orders[0].phase_deg, 1.0 * 180 / std::numbers::pi, 1.0);
      EXPECT_NEAR(r.speed_hz, f, 0.002 * f);  // 0.4 % jitter on one pulse of a 4-rev window
      ++revs;
    }
  }
  EXPECT_GT(d.counters().interpolated, 0U);
  EXPECT_GT(d.counters().double_pulses, 0U);
  EXPECT_EQ(tr.counters().restarts, 0U);
  EXPECT_GT(revs, 150U);
}

}  // namespace
}  // namespace vibfuse::orders
