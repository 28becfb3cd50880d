// The engine reading its short window from the daemon's shared history (EngineOptions::history)
// instead of its own ring: the same indicators, and a window whose samples are gone is counted
// and published as NaN.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>
#include <vector>

#include "vibfuse/indicators/engine.hpp"
#include "vibfuse/outputs/history.hpp"

namespace vibfuse::indicators {
namespace {

// A 1x line, a second tone and noise: every indicator of the short window has something to read.
std::vector<double> machine_signal(double fs, double seconds) {
  std::vector<double> x(static_cast<std::size_t>(std::lround(fs * seconds)));
  std::mt19937_64 rng(11);
  std::normal_distribution<double> noise(0.0, 0.2);
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double t = static_cast<double>(i) / fs;
    x[i] = 9.80665 + 2.0 * std::sin(2 * std::numbers::pi * 24.7 * t) +
           0.5 * std::sin(2 * std::numbers::pi * 3130.0 * t) + noise(rng);
  }
  return x;
}

IndicatorSettings with_envelope() {
  IndicatorSettings s;
  s.envelope.enabled = true;
  s.envelope.low_hz = 2000;
  s.envelope.high_hz = 4000;
  return s;
}

// The fusion thread's order: the block goes into the history, then the engine gets it, `lag`
// blocks later; `drain`: the engine also gets the last `lag` blocks after the history's last.
void feed_through_history(ChannelEngine& e, outputs::SampleHistory& h, const std::vector<double>& x,
                          std::int64_t first, std::size_t lag, bool drain) {
  const std::size_t blocks = (x.size() + 511) / 512;
  for (std::size_t k = 0; k < blocks + (drain ? lag : 0); ++k) {
    if (k < blocks) {
      const std::size_t m = std::min<std::size_t>(512, x.size() - k * 512);
      h.write(0, first + static_cast<std::int64_t>(k * 512), x.data() + k * 512, m);
    }
    if (k >= lag) {
      const std::size_t j = k - lag;
      const std::size_t m = std::min<std::size_t>(512, x.size() - j * 512);
      e.push(std::span<const double>(x.data() + j * 512, m),
             first + static_cast<std::int64_t>(j * 512));
    }
  }
}

TEST(SharedHistory, TheEngineReadsTheSameIndicatorsFromIt) {
  const double fs = 25600;
  const auto x = machine_signal(fs, 3.0);
  ChannelEngine own(with_envelope(), fs);
  for (std::size_t i = 0; i < x.size(); i += 512) {
    own.push(std::span<const double>(x.data() + i, std::min<std::size_t>(512, x.size() - i)));
  }
  const std::size_t n =
      next_fast_fft_size(static_cast<std::size_t>(fs * IndicatorSettings{}.window_s));
  outputs::SampleHistory h({n + 4 * 512});
  ChannelEngine shared(with_envelope(), fs, EngineOptions{nullptr, 0.0, &h, 0});
  feed_through_history(shared, h, x, 1'000'000, 3, true);
  EXPECT_EQ(shared.counters().short_windows, own.counters().short_windows);
  EXPECT_GT(own.counters().short_windows, 0U);
  EXPECT_EQ(shared.counters().history_lost_windows, 0U);
  EXPECT_EQ(h.lost_reads(), 0U);
  const auto a = own.values();
  const auto b = shared.values();
  ASSERT_EQ(a.size(), b.size());
  ASSERT_TRUE(std::isfinite(a[kAccRms]));
  // The own ring is float32 (after subtracting the first sample); the history is 16-bit block
  // floating point (outputs/history.hpp): each sample within eps = max|x| / 32767.5 (4e-4 m/s^2
  // here) of its float32 value. An amplitude indicator of the window (peak, RMS, band RMS) moves
  // by at most 2 eps (the window's mean moves too), a ratio (crest factor) by the sum of its
  // terms' relative changes: relative to the signal's AC RMS sigma, 2 eps / sigma (5.6e-4).
  double max_abs = 0, sum = 0, sum2 = 0;
  for (const double v : x) {
    max_abs = std::max(max_abs, std::abs(v));
    sum += v;
    sum2 += v * v;
  }
  const double mean = sum / static_cast<double>(x.size());
  const double sigma = std::sqrt(sum2 / static_cast<double>(x.size()) - mean * mean);
  const double rel = std::max(1e-5, 2 * (max_abs / 32767.5) / sigma);
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (std::isnan(a[i])) {
      EXPECT_TRUE(std::isnan(b[i])) << own.names()[i];  // e.g. displacement: no window yet
    } else {
      EXPECT_NEAR(b[i], a[i], rel * std::max(1.0, std::abs(a[i]))) << own.names()[i];
    }
  }
}

TEST(SharedHistory, AWindowWhoseSamplesAreGoneIsCountedAndNaN) {
  const double fs = 25600;
  const auto x = machine_signal(fs, 2.0);
  const std::size_t n =
      next_fast_fft_size(static_cast<std::size_t>(fs * IndicatorSettings{}.window_s));
  outputs::SampleHistory h({n});  // no room for the engine's lag of a block
  ChannelEngine e(IndicatorSettings{}, fs, EngineOptions{nullptr, 0.0, &h, 0});
  feed_through_history(e, h, x, 0, 1, false);
  EXPECT_GT(e.counters().short_windows, 0U);
  EXPECT_EQ(e.counters().history_lost_windows, e.counters().short_windows);
  EXPECT_TRUE(std::isnan(e.values()[kAccRms]));
  EXPECT_EQ(h.lost_reads(), e.counters().short_windows);
}

TEST(SharedHistory, AHistoryShorterThanTheWindowIsRefused) {
  outputs::SampleHistory h({1000});
  EXPECT_THROW(ChannelEngine(IndicatorSettings{}, 25600, EngineOptions{nullptr, 0.0, &h, 0}),
               std::invalid_argument);
}

}  // namespace
}  // namespace vibfuse::indicators
