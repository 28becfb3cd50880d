// Channel: parameter validation, NaN/inf handling and counters, and the end-to-end chain.

#include <cmath>
#include <functional>
#include <numbers>
#include <random>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "vibfuse/fusion/channel.hpp"

namespace vibfuse::fusion {
namespace {

using ::testing::HasSubstr;

void expect_rejected(const std::function<void(ChannelParams&)>& edit, const std::string& name) {
  ChannelParams p;
  edit(p);
  try {
    Channel c(p);
    ADD_FAILURE() << "accepted a bad " << name;
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr(name));
  }
}

TEST(ChannelConstruction, RejectsEachBadParameterByName) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  expect_rejected([](auto& p) { p.fs2_hz = 0; }, "fs2_hz");
  expect_rejected([&](auto& p) { p.fs2_hz = nan; }, "fs2_hz");
  expect_rejected([](auto& p) { p.ratio = 0; }, "ratio");
  expect_rejected([](auto& p) { p.drift.order_q = 0; }, "drift.order_q");
  expect_rejected([](auto& p) { p.drift.order_q = 6; }, "drift.order_q");
  expect_rejected([](auto& p) { p.drift.observation_var = -1; }, "drift.observation_var");
  expect_rejected([](auto& p) { p.drift.initial_var = 0; }, "drift.initial_var");
  expect_rejected([](auto& p) { p.drift.process_noise_per_s = 0; }, "drift.process_noise_per_s");
  expect_rejected([](auto& p) { p.drift.anchor_period_s = 0; }, "drift.anchor_period_s");
  expect_rejected([](auto& p) { p.drift.anchor_period_s = 1e-4; }, "drift.anchor_period_s");
  expect_rejected(
      [](auto& p) {
        p.drift.method = DriftMethod::faithful;
        p.drift.faithful_q1 = 0;
      },
      "drift.faithful_q1");
  expect_rejected(
      [](auto& p) {
        p.drift.method = DriftMethod::complementary;
        p.drift.crossover_hz = 100;  // fs1 = 200 Hz
      },
      "drift.crossover_hz");
  expect_rejected(
      [](auto& p) {
        p.drift.method = DriftMethod::complementary;
        p.drift.crossover_order = 3;
      },
      "drift.crossover_order");
  expect_rejected([](auto& p) { p.denoise.order_p = 0; }, "denoise.order_p");
  expect_rejected([](auto& p) { p.denoise.order_p = 9; }, "denoise.order_p");
  expect_rejected([](auto& p) { p.denoise.measurement_var = 0; }, "denoise.measurement_var");
  expect_rejected([](auto& p) { p.denoise.measurement_var = -1e-3; }, "denoise.measurement_var");
  expect_rejected([](auto& p) { p.noise_window_s = -1.0; }, "noise_window_s");
  expect_rejected(
      [](auto& p) {
        p.noise = NoiseSource::automatic;  // needs a window to estimate over
        p.noise_window_s = 0.0;
      },
      "noise_window_s");
  expect_rejected(
      [](auto& p) {
        p.denoise.signal_bandwidth_hz = 1000;
        p.denoise.signal_rms = -1;
      },
      "denoise.signal_rms");
  expect_rejected([](auto& p) { p.denoise.signal_bandwidth_hz = -1; },
                  "denoise.signal_bandwidth_hz");
  expect_rejected([](auto& p) { p.denoise.signal_bandwidth_hz = 20000; },
                  "denoise.signal_bandwidth_hz");
  expect_rejected(
      [](auto& p) {
        p.denoise.method = DenoiseMethod::faithful_window;
        p.denoise.faithful_process_var = 0;
      },
      "denoise.faithful_process_var");
  expect_rejected([](auto& p) { p.lag_s = -0.01; }, "lag_s");
  expect_rejected([](auto& p) { p.lag_s = 1.0 / 51200.0; }, "lag_s");  // half a sample
  expect_rejected([](auto& p) { p.lag_s = 2.0; }, "lag_s");            // longer than 1 s
  expect_rejected(
      [](auto& p) {
        p.method = FusionMethod::two_stage;
        p.lag_s = 0.01;
      },
      "lag_s");
  EXPECT_NO_THROW(Channel{ChannelParams{}});
}

TEST(ChannelInput, NonFiniteLowRateInputIsCountedAndIgnored) {
  ChannelParams p;
  p.method = FusionMethod::two_stage;
  p.drift.observation = DriftObservation::point;  // x2_at_rk1 is used only in point mode
  Channel c{p};
  for (int k = 0; k < 20; ++k) c.update_low(k, 0.0, 0.01 * k);
  const auto before = c.stats();
  const double d_before = c.drift_at(20 * 128);
  c.update_low(20, std::numeric_limits<double>::quiet_NaN(), 0.2);
  c.update_low(20, 0.0, std::numeric_limits<double>::infinity());
  c.update_low(19, 0.0, 0.19);  // not advancing
  const auto after = c.stats();
  EXPECT_EQ(after.rejected_samples, before.rejected_samples + 3);
  EXPECT_EQ(after.low_updates, before.low_updates);
  EXPECT_EQ(c.drift_at(20 * 128), d_before);
  c.update_low(20, 0.0, 0.2);
  EXPECT_EQ(c.stats().low_updates, before.low_updates + 1);
}

TEST(ChannelInput, NonFiniteHighRateSampleGivesNaNAndLeavesTheRestIntact) {
  ChannelParams p;
  p.drift.method = DriftMethod::none;  // so that index shifts do not change the correction
  Channel a(p), b(p);
  std::vector<double> x(1000);
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = std::sin(0.05 * static_cast<double>(i));
  std::vector<double> with = x;
  with.insert(with.begin() + 500, std::numeric_limits<double>::quiet_NaN());
  std::vector<double> out_a(with.size()), out_b(x.size());
  a.process(0, with, out_a);
  b.process(0, x, out_b);
  EXPECT_TRUE(std::isnan(out_a[500]));
  EXPECT_EQ(a.stats().rejected_samples, 1u);
  EXPECT_EQ(a.stats().high_samples, x.size());
  out_a.erase(out_a.begin() + 500);
  for (std::size_t i = 0; i < x.size(); ++i) ASSERT_EQ(out_a[i], out_b[i]) << i;
  std::vector<double> small(3);
  EXPECT_THROW(a.process(0, x, small), std::invalid_argument);
}

double chain_error_rms(DriftMethod dm, DenoiseMethod nm) {
  // Content above sensor 1's band: fs2 = 10 kHz, r = 50 (fs1 = 200 Hz), a 40 Hz and a 130 Hz
  // tone, sigma1 = 0.01, sigma2 = 0.1, a thermal-like drift (offset, slow swing, ramp), 20 s.
  // (Eq. 24's drift reaches 37 unit/s at 20 s; a low-pass crossover cannot follow that without
  // lag, which is why the complementary design is checked on a realistic drift.)
  ChannelParams p;
  p.fs2_hz = 10000.0;
  p.ratio = 50;
  p.drift.method = dm;
  p.drift.process_noise_per_s = 1e-8;
  p.drift.crossover_hz = 2.0;
  p.denoise.method = nm;
  p.denoise.signal_bandwidth_hz = 250.0;
  p.denoise.signal_rms = 0.7;
  p.denoise.measurement_var = 1e-2;
  Channel c(p);
  std::mt19937_64 rng(21);
  std::normal_distribution<double> n1(0.0, 0.01), n2(0.0, 0.1);
  auto drift = [](double t) {
    return 1.5 + 0.3 * std::sin(2.0 * std::numbers::pi * 0.05 * t) + 0.02 * t;
  };
  const int blocks = 4000;  // 20 s of 50-sample blocks
  std::vector<double> x2(50), out(50), truth(50);
  double se = 0.0;
  std::size_t n = 0;
  for (int k1 = 0; k1 < blocks; ++k1) {
    for (int i = 0; i < 50; ++i) {
      const double t = (k1 * 50 + i) / 10000.0;
      truth[static_cast<std::size_t>(i)] = 0.6 * std::sin(2.0 * std::numbers::pi * 40.0 * t) +
                                           0.4 * std::sin(2.0 * std::numbers::pi * 130.0 * t);
      x2[static_cast<std::size_t>(i)] = truth[static_cast<std::size_t>(i)] + drift(t) + n2(rng);
    }
    const double x1 = truth[0] + n1(rng);
    c.update_low(k1, x1, x2[0]);
    c.process(std::int64_t{k1} * 50, x2, out);
    if (k1 >= blocks / 2) {
      for (int i = 0; i < 50; ++i) {
        const double e = out[static_cast<std::size_t>(i)] - truth[static_cast<std::size_t>(i)];
        se += e * e;
        ++n;
      }
    }
  }
  return std::sqrt(se / static_cast<double>(n));
}

TEST(ChannelChain, RemovesDriftAndNoise) {
  const double raw = chain_error_rms(DriftMethod::none, DenoiseMethod::none);
  const double drift_only = chain_error_rms(DriftMethod::local_poly, DenoiseMethod::none);
  const double production = chain_error_rms(DriftMethod::local_poly, DenoiseMethod::steady_state);
  const double comp = chain_error_rms(DriftMethod::complementary, DenoiseMethod::steady_state);
  std::printf("error RMS: raw %.4f, drift removed %.4f, production %.4f, complementary %.4f\n", raw,
              drift_only, production, comp);
  EXPECT_GT(raw, 1.0);          // the drift alone averages ~ 1.7
  EXPECT_LT(drift_only, 0.12);  // sigma2 = 0.1 plus a little drift-estimate error
  EXPECT_LT(production, 0.8 * drift_only);
  EXPECT_LT(comp, 0.8 * drift_only);
}

}  // namespace
}  // namespace vibfuse::fusion
