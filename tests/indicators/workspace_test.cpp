// Engines sharing one Workspace (issue 14): each keeps its own indicators, exactly as with a
// workspace of its own; the shared spectrum belongs to the engine that computed it last; a hop
// phase delays an engine's windows by that share of a hop.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <numbers>
#include <random>
#include <vector>

#include "vibfuse/indicators/engine.hpp"

namespace vibfuse::indicators {
namespace {

constexpr double kFs = 5120;

IndicatorSettings settings() {
  IndicatorSettings s;
  s.envelope.enabled = true;
  s.envelope.low_hz = 800;
  s.envelope.high_hz = 2000;
  s.envelope.bearing = BearingSettings{};
  s.envelope.bearing->bpfo_hz = 87.0;
  s.envelope.bearing->bpfi_hz = 133.0;
  s.envelope.bearing->bsf_hz = 55.0;
  s.envelope.bearing->ftf_hz = 9.5;
  // A 6 s displacement window updated every 2 s, so it is computed within the test.
  s.displacement_low_hz = 1.0;
  s.displacement_window_s = 6.0;
  s.displacement_period_s = 2.0;
  s.bands = {BandSettings{"mid", 100.0, 400.0, {}, {}}};
  return s;
}

// A machine-like signal: two lines, a modulated resonance and noise, different per seed.
std::vector<double> signal(unsigned seed, double seconds) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, 0.05);
  const double f1 = 20.0 + seed, f2 = 157.0 + 3.0 * seed;
  std::vector<double> x(static_cast<std::size_t>(kFs * seconds));
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double t = static_cast<double>(i) / kFs;
    const double am = 1.0 + 0.5 * std::sin(2 * std::numbers::pi * 87.0 * t);
    x[i] = 9.81 + std::sin(2 * std::numbers::pi * f1 * t) +
           0.3 * std::sin(2 * std::numbers::pi * f2 * t) +
           0.2 * am * std::sin(2 * std::numbers::pi * 1200.0 * t) + noise(rng);
  }
  return x;
}

TEST(Workspace, SharedEnginesComputeWhatSeparateOnesDo) {
  const auto a = signal(1, 10.0), b = signal(2, 10.0);
  auto ws = std::make_shared<Workspace>();
  ChannelEngine sa(settings(), kFs, {ws, 0.0}), sb(settings(), kFs, {ws, 0.0});
  ChannelEngine oa(settings(), kFs), ob(settings(), kFs);
  std::size_t windows = 0, displacement = 0;
  for (std::size_t i = 0; i < a.size(); i += 512) {  // interleaved, like the publisher's blocks
    const std::size_t m = std::min<std::size_t>(512, a.size() - i);
    const auto ra = sa.push(std::span<const double>(a.data() + i, m));
    oa.push(std::span<const double>(a.data() + i, m));
    sb.push(std::span<const double>(b.data() + i, m));
    ob.push(std::span<const double>(b.data() + i, m));
    windows += ra.short_windows;
    displacement += ra.displacement_windows;
  }
  ASSERT_GT(windows, 10U);
  ASSERT_GE(displacement, 2U);
  ASSERT_EQ(sa.values().size(), oa.values().size());
  for (std::size_t k = 0; k < sa.values().size(); ++k) {
    ASSERT_TRUE(std::isfinite(oa.values()[k])) << sa.names()[k];
    EXPECT_EQ(sa.values()[k], oa.values()[k]) << sa.names()[k];
    EXPECT_EQ(sb.values()[k], ob.values()[k]) << sb.names()[k];
  }
  // The two channels differ, so equal values above are each channel's own.
  EXPECT_NE(sa.values()[kAccRms], sb.values()[kAccRms]);
  // The shared spectrum is b's (it computed last): a reads NaN until its next window.
  const std::size_t k150 = static_cast<std::size_t>(std::lround(150.0 / sa.spectrum_bin_hz()));
  EXPECT_TRUE(std::isnan(sa.spectrum_amplitude(k150)));
  EXPECT_TRUE(sa.envelope_spectrum().empty());
  EXPECT_EQ(sb.spectrum_amplitude(k150), ob.spectrum_amplitude(k150));
  ASSERT_FALSE(sb.envelope_spectrum().empty());
  EXPECT_EQ(sb.envelope_spectrum()[40], ob.envelope_spectrum()[40]);
}

TEST(Workspace, HopPhaseDelaysTheWindowsByItsShareOfAHop) {
  const auto x = signal(3, 4.0);
  ChannelEngine late(settings(), kFs, {nullptr, 0.5});
  const std::size_t n = late.window_samples(), hop = late.hop_samples();
  // The first window is due after n + hop/2 samples instead of n.
  std::size_t at = 0;
  std::size_t first = 0;
  for (; at < x.size() && first == 0; ++at) {
    if (late.push(std::span<const double>(&x[at], 1)).short_windows > 0) first = at + 1;
  }
  EXPECT_EQ(first, n + hop / 2);
  // It covers samples [hop/2, n + hop/2): what an engine without a phase computes from there.
  ChannelEngine early(settings(), kFs);
  early.push(std::span<const double>(&x[hop / 2], n));
  for (const std::size_t k : {kAccRms, kAccPeakToPeak, kKurtosis, kVelocityRms}) {
    EXPECT_NEAR(late.values()[k], early.values()[k], 1e-6 * std::abs(early.values()[k]))
        << late.names()[k];
  }
}

TEST(Workspace, SamplesBeyondFloatRangeInvalidateTheirWindowLikeNonFiniteOnes) {
  auto x = signal(4, 3.0);
  x[1000] = 1e31;  // finite, but no acceleration; the ring stores float32
  ChannelEngine e(IndicatorSettings{}, kFs);
  e.push(x);
  EXPECT_EQ(e.counters().nonfinite_samples, 0U);
  EXPECT_GT(e.counters().invalid_short_windows, 0U);
  EXPECT_LT(e.counters().invalid_short_windows, e.counters().short_windows);
  EXPECT_TRUE(std::isfinite(e.values()[kAccRms]));  // the later windows no longer hold it
}

}  // namespace
}  // namespace vibfuse::indicators
