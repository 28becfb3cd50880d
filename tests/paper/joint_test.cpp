// The joint estimator (FusionMethod::joint): its noise against both sensors' floors, the
// amplitude and time stamps of sines, gaps and a missing quartz (docs/fusion.md, "Joint fusion").

#include <cmath>
#include <complex>
#include <cstdio>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "vibfuse/fusion/stages.hpp"
#include "vibfuse/scenarios/eval.hpp"

namespace vibfuse::scenarios {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// `mine`'s sensors: fs2 = 25.6 kHz, r = 128, quartz with a 2nd-order 50 Hz roll-off.
fusion::ChannelParams mine_params(double lag_s) {
  fusion::ChannelParams p;
  p.fs2_hz = 25600.0;
  p.ratio = 128;
  p.lag_s = lag_s;
  p.drift.quartz_corner_hz = 50.0;
  p.drift.observation_var = 0.003 * 0.003 + 0.03 * 0.03;
  p.denoise.measurement_var = 0.03 * 0.03;
  return p;
}

struct Floors {
  double piezo, quartz, combined;  ///< band means, unit^2/Hz
  double error;                    ///< the method's error PSD, band mean, unit^2/Hz
};

/// Error PSD of `m` on `mine` without vibration (white noise and drift only) against the
/// floors, averaged over [lo, hi) Hz; the floors are computed from the scenario's own noise.
Floors floors(Method m, double lo, double hi) {
  ScenarioSpec spec;
  spec.name = "mine";
  spec.duration_s = 60.0;
  spec.signal_scale = 0.0;
  const Trace t = run_method(m, spec);
  const ScenarioInfo& in = t.info;
  std::vector<double> err(t.output.size());
  for (std::size_t i = 0; i < err.size(); ++i) err[i] = t.output[i] - t.truth[i];
  const std::size_t skip = static_cast<std::size_t>(10.0 * in.fs2_hz);  // drift convergence
  constexpr std::size_t nfft = 1U << 17;
  const auto psd = welch_psd(std::span(err).subspan(skip), in.fs2_hz, nfft);
  const auto sos = fusion::butterworth_lowpass(2, in.quartz_corner_hz, in.fs2_hz);
  Floors f{};
  int n = 0;
  for (std::size_t k = 1; k < psd.size(); ++k) {
    const double freq = static_cast<double>(k) * in.fs2_hz / nfft;
    if (freq < lo || freq >= hi) continue;
    const std::complex<double> z = std::polar(1.0, -2.0 * std::numbers::pi * freq / in.fs2_hz);
    const auto& b = sos[0];
    const double hq2 =
        std::norm((b.b0 + b.b1 * z + b.b2 * z * z) / (1.0 + b.a1 * z + b.a2 * z * z));
    const double sp = 2.0 * in.noise2_std * in.noise2_std / in.fs2_hz;
    const double sq = 2.0 * in.noise1_std * in.noise1_std / in.fs1_hz / hq2;
    f.piezo += sp;
    f.quartz += sq;
    f.combined += 1.0 / (1.0 / sp + 1.0 / sq);
    f.error += psd[k];
    ++n;
  }
  f.piezo /= n;
  f.quartz /= n;
  f.combined /= n;
  f.error /= n;
  return f;
}

double db(double x) {
  return 10.0 * std::log10(x);
}

TEST(JointFusion, LaggedNoiseBelowTheQuartzCornerIsBelowEachSensorAndNearTheCombination) {
  for (const auto& [lo, hi] : {std::pair{2.0, 10.0}, std::pair{10.0, 40.0}}) {
    const Floors lag = floors(Method::vibfuse_lag, lo, hi);
    std::printf("%g-%g Hz: lagged error %.2f dB re combination, %.2f dB re piezo, %.2f re quartz\n",
                lo, hi, db(lag.error / lag.combined), db(lag.error / lag.piezo),
                db(lag.error / lag.quartz));
    EXPECT_LT(lag.error, lag.piezo);
    EXPECT_LT(lag.error, lag.quartz);
    EXPECT_LT(db(lag.error / lag.combined), 1.0);
  }
  // Causal, the quartz cannot yet speak for the sample being emitted: the piezo's own floor.
  const Floors causal = floors(Method::vibfuse, 10.0, 40.0);
  EXPECT_NEAR(db(causal.error / causal.piezo), 0.0, 0.5);
}

TEST(JointFusion, SinesKeepTheirAmplitudeAndTimeStampsCausalAndLagged) {
  ResponseDrive drive;
  drive.drift_exp_c1 = 0.8;  // the `mine` thermal drift's shape, moving during the test
  drive.drift_exp_t_s = 60.0;
  for (double lag_s : {0.0, 0.02}) {
    const auto p = mine_params(lag_s);
    for (double f : {0.05, 1.0, 10.0, 100.0, 1000.0}) {
      const ResponsePoint rp = measure_response(p, f, drive);
      EXPECT_NEAR(rp.gain_db, 0.0, 0.1) << f << " Hz, lag " << lag_s;
      // The lag is publish delay only: the output keeps its measurement's index.
      EXPECT_NEAR(rp.delay_samples, 0.0, 0.05) << f << " Hz, lag " << lag_s;
    }
  }
}

TEST(JointFusion, EstimatesBothSensorsNoiseFromTheInnovations) {
  // `mine` with and without vibration, and with the configured noise 2x and 0.5x off: the
  // estimates come from the data (the innovations' covariance at lags 0 and 1), not the config.
  for (double scale : {1.0, 0.0}) {
    for (double wrong : {1.0, 2.0, 0.5}) {
      ScenarioSpec spec;
      spec.name = "mine";
      spec.duration_s = 130.0;
      spec.signal_scale = scale;
      const ScenarioInfo info = Scenario::make(spec)->info();
      auto p = method_params(Method::vibfuse, info);
      p.denoise.measurement_var *= wrong * wrong;
      p.drift.observation_var *= wrong * wrong;
      const Trace t = run_method(Method::vibfuse, spec, p);
      const double piezo = std::sqrt(2.0 / info.fs2_hz) * info.noise2_std;
      const double quartz = std::sqrt(2.0 / info.fs1_hz) * info.noise1_std;
      std::printf("signal x%g, config x%g: piezo %.4g (true %.4g), quartz %.4g (true %.4g)\n",
                  scale, wrong, t.stats.noise_density_piezo, piezo, t.stats.noise_density_quartz,
                  quartz);
      EXPECT_NEAR(t.stats.noise_density_piezo / piezo, 1.0, 0.1) << scale << " " << wrong;
      EXPECT_NEAR(t.stats.noise_density_quartz / quartz, 1.0, 0.1) << scale << " " << wrong;
    }
  }
}

TEST(JointFusion, BandLimitedDenoiserKeepsInBandAmplitudes) {
  // A flat quartz and a configured band: the quartz-aided denoiser runs. It is normalised by its
  // gain for a constant, so in-band tones keep their amplitude (without that: -0.14 dB here).
  fusion::ChannelParams p;
  p.fs2_hz = 1000.0;
  p.ratio = 10;
  p.denoise.signal_bandwidth_hz = 200.0;
  // Causal, and as the fixed-lag smoother (20 samples): the lagged output keeps the index of
  // its measurement (delay 0), and its gain is flat up to the band edge.
  for (double lag_s : {0.0, 0.02}) {
    p.lag_s = lag_s;
    for (double f : {1.0, 10.0, 40.0, 100.0}) {
      const ResponsePoint rp = measure_response(p, f, ResponseDrive{});
      EXPECT_NEAR(rp.gain_db, 0.0, 0.1) << f << " Hz, lag " << lag_s;
      EXPECT_LT(std::abs(rp.delay_samples), 0.1) << f << " Hz, lag " << lag_s;
    }
  }
  for (double f : {150.0, 190.0}) {
    const ResponsePoint rp = measure_response(p, f, ResponseDrive{});
    EXPECT_NEAR(rp.gain_db, 0.0, 0.1) << f << " Hz, lagged";
    EXPECT_LT(std::abs(rp.delay_samples), 0.05) << f << " Hz, lagged";
  }
}

TEST(JointFusion, LaggedOutputCarriesTheIndexOfItsMeasurement) {
  // Noise-free sine and a ramp drift: once the drift has converged, the lagged channel's
  // sample of index k is the sine at index k, as the causal channel's is. One sample of shift
  // would be an error of 0.7 * 2 pi 37 / 25600 = 6.4e-3.
  const auto pc = mine_params(0.0), pl = mine_params(0.02);
  fusion::Channel causal(pc), lagged(pl);
  const auto lag = static_cast<std::size_t>(lagged.lag_samples());
  ASSERT_EQ(lag, 512u);
  fusion::SosCascade quartz(fusion::butterworth_lowpass(2, 50.0, 25600.0), 1);
  quartz.prime(0.0);
  const std::size_t r = 128, blocks = 2000;
  std::vector<double> x2(r), oc(r), ol(r), truth(r * blocks), causal_all(r * blocks),
      lagged_all(r * blocks, kNaN);
  for (std::size_t b = 0; b < blocks; ++b) {
    double x1 = 0.0;
    for (std::size_t i = 0; i < r; ++i) {
      const double k = static_cast<double>(b * r + i);
      const double v = 0.7 * std::sin(2.0 * std::numbers::pi * 37.0 * k / 25600.0);
      truth[b * r + i] = v;
      x2[i] = v + 0.3 + 2e-7 * k;
      const double q = quartz.step(v);
      if (i == 0) x1 = q;
    }
    const auto k1 = static_cast<std::int64_t>(b);
    causal.update_low(k1, x1, x2[0]);
    lagged.update_low(k1, x1, x2[0]);
    causal.process(k1 * 128, x2, oc);
    lagged.process(k1 * 128, x2, ol);
    for (std::size_t i = 0; i < r; ++i) {
      causal_all[b * r + i] = oc[i];
      if (b * r + i >= lag) lagged_all[b * r + i - lag] = ol[i];
    }
  }
  // The lag line's first samples come out as NaN, every later one is finite.
  EXPECT_EQ(lagged.stats().high_samples, r * blocks - lag);
  for (std::size_t k = r * blocks / 2; k + lag < r * blocks; ++k) {
    ASSERT_NEAR(lagged_all[k], truth[k], 5e-4) << k;
    ASSERT_NEAR(causal_all[k], truth[k], 5e-4) << k;
  }
}

TEST(JointFusion, GapsComeOutAsNaNAndLoseAtMostTheLagCounted) {
  // The modelled quartz (the lag line of raw samples) and a flat quartz with a band (the lag
  // line kept by the fixed-lag denoiser).
  auto band = mine_params(0.01);
  band.drift.quartz_corner_hz = 0.0;
  band.denoise.signal_bandwidth_hz = 1000.0;
  for (const auto& p : {mine_params(0.01), band}) {  // 256 samples
    fusion::Channel c(p);
    const auto lag = c.lag_samples();
    std::vector<double> x2(128, 0.25), out(128);
    std::int64_t k2 = 0;
    std::vector<std::pair<std::int64_t, double>> seen;  // (index, value) of every output
    auto feed = [&](std::int64_t first) {
      c.update_low(first / 128, 0.0, 0.25);
      c.process(first, x2, out);
      for (std::size_t i = 0; i < out.size(); ++i) {
        seen.emplace_back(first - lag + static_cast<std::int64_t>(i), out[i]);
      }
    };
    for (; k2 < 128 * 40; k2 += 128) feed(k2);
    const std::int64_t gap1 = 128;  // shorter than the lag
    k2 += gap1;
    feed(k2);
    k2 += 128;
    const std::int64_t gap_start = k2;
    const std::int64_t gap2 = 128 * 10;  // longer than the lag
    k2 += gap2;
    for (int b = 0; b < 10; ++b, k2 += 128) feed(k2);
    EXPECT_EQ(c.stats().lag_lost_samples,
              static_cast<std::uint64_t>(std::min(gap1, lag) + std::min(gap2, lag)));
    // Indices are strictly increasing within each call's range; NaN exactly where nothing was
    // measured (the start, the gaps), finite everywhere else.
    for (const auto& [idx, v] : seen) {
      const bool measured = idx >= 0 && !(idx >= 128 * 40 && idx < 128 * 40 + gap1) &&
                            !(idx >= gap_start && idx < gap_start + gap2);
      if (measured) {
        EXPECT_TRUE(std::isfinite(v)) << idx;
      } else {
        EXPECT_TRUE(std::isnan(v)) << idx;
      }
    }
    EXPECT_EQ(c.stats().rejected_samples, 0u);
  }
}

TEST(JointFusion, WithoutQuartzThePiezoPassesDelayedAndFinite) {
  const auto p = mine_params(0.02);
  fusion::Channel c(p);
  const auto lag = static_cast<std::size_t>(c.lag_samples());
  std::vector<double> x2(512), out(512);
  for (std::size_t i = 0; i < x2.size(); ++i) x2[i] = std::sin(0.01 * static_cast<double>(i));
  c.process(0, x2, out);
  std::vector<double> out2(512);
  c.process(512, x2, out2);  // emits the first block's samples
  for (std::size_t i = 0; i < 512; ++i) {
    const std::size_t idx = 512 - lag + i;  // index of out2[i]
    ASSERT_EQ(out2[i], idx < 512 ? x2[idx] : x2[idx - 512]) << i;
  }
  EXPECT_EQ(c.stats().low_updates, 0u);
}

TEST(JointFusion, AutoNoiseAdoptsTheEstimatesAndFollowsAStepOfThePiezoNoise) {
  // `mine`'s sensors, configured 2x off; the piezo's noise doubles at 150 s. With noise: auto
  // the filter runs with the estimates of each 30 s window once they move by more than 10 %.
  auto p = mine_params(0.02);
  p.noise = fusion::NoiseSource::automatic;
  p.noise_window_s = 30.0;
  p.denoise.measurement_var *= 4.0;
  p.drift.observation_var *= 4.0;
  const std::size_t r = 128, per_s = 200, windows = 10;
  const double sigma1 = 0.003;
  std::mt19937_64 rng(11);
  std::normal_distribution<double> unit(0.0, 1.0);
  std::vector<double> x2(r), out(r);
  // Runs `c` for `seconds` with the piezo noise sigma2(t); returns the levels in use (sigma)
  // at the end of each window.
  auto run = [&](fusion::Channel& c, std::size_t seconds, auto&& sigma2) {
    std::vector<std::pair<double, double>> in_use;
    for (std::size_t b = 0; b < seconds * per_s; ++b) {
      const auto k1 = static_cast<std::int64_t>(b);
      const double s2 = sigma2(b / per_s);
      for (std::size_t i = 0; i < r; ++i) {
        x2[i] = 0.3 + 1e-7 * static_cast<double>(b * r + i) + s2 * unit(rng);
      }
      c.update_low(k1, sigma1 * unit(rng), x2[0]);
      c.process(k1 * 128, x2, out);
      if ((b + 1) % (30 * per_s) == 0) {
        in_use.emplace_back(std::sqrt(c.stats().piezo_var_in_use),
                            std::sqrt(c.stats().quartz_var_in_use));
        std::printf("t %3zu s: sigma2 in use %.5f, sigma1 in use %.5f, estimated %.4g %.4g\n",
                    (b + 1) / per_s, in_use.back().first, in_use.back().second,
                    c.stats().noise_density_piezo, c.stats().noise_density_quartz);
      }
    }
    return in_use;
  };
  fusion::Channel c(p);
  const auto in_use = run(c, 30 * windows, [](std::size_t t) { return t < 150 ? 0.03 : 0.06; });
  ASSERT_EQ(in_use.size(), windows);
  // The first window (it closes a little after 30 s, its estimate read at 60 s) holds the drift
  // filter's convergence; from the second on (read at 90 s), before the step, and once a window
  // after it has been seen (210..300 s): within 10 % of the truth.
  for (std::size_t w = 2; w < 5; ++w) {
    EXPECT_NEAR(in_use[w].first / 0.03, 1.0, 0.1) << w;
    EXPECT_NEAR(in_use[w].second / sigma1, 1.0, 0.1) << w;
  }
  for (std::size_t w = 6; w < windows; ++w) {
    EXPECT_NEAR(in_use[w].first / 0.06, 1.0, 0.1) << w;
    EXPECT_NEAR(in_use[w].second / sigma1, 1.0, 0.1) << w;
  }
  // Adopted at the first window and after the step, not at every window (the tolerance).
  EXPECT_GE(c.stats().noise_adoptions, 2u);
  EXPECT_LT(c.stats().noise_adoptions, windows);
  // With the configured levels (NoiseSource::configured) the filter keeps them, while it still
  // publishes the estimates.
  auto pc = p;
  pc.noise = fusion::NoiseSource::configured;
  fusion::Channel cc(pc);
  const auto kept = run(cc, 90, [](std::size_t) { return 0.03; });
  EXPECT_EQ(cc.stats().noise_adoptions, 0u);
  EXPECT_DOUBLE_EQ(kept.back().first * kept.back().first, pc.denoise.measurement_var);
  EXPECT_NEAR(cc.stats().noise_density_piezo / (0.03 * std::sqrt(2.0 / 25600.0)), 1.0, 0.1);
}

}  // namespace
}  // namespace vibfuse::scenarios

namespace vibfuse::scenarios {
namespace {

TEST(JointFusion, AutoNoiseRetunesTheBandLimitedDenoiserAfterAStepOfThePiezoNoise) {
  // A flat quartz and a 50 Hz band (the quartz-aided denoiser, paper-sec4's rates and noise)
  // with tones well inside the quartz band (near fs1 / 2 they would leak into the window
  // observation the estimates come from, docs/fusion.md); the piezo's noise doubles at 60 s. Three
  // channels see the same data: noise: auto (starting from the right levels), the configured levels
  // kept (stale after the step), and the levels after the step configured from the start (the
  // oracle for the second half). After the step the auto channel's denoiser must run with the new
  // gains: its error as low as the oracle's, and below the stale one's.
  fusion::ChannelParams p;
  p.fs2_hz = 10000.0;
  p.ratio = 50;
  p.denoise.signal_bandwidth_hz = 50.0;
  p.denoise.measurement_var = 0.01;
  p.drift.observation_var = 0.01 + 1e-4;
  p.noise_window_s =
      20.0;  // the two-equation estimate needs long windows with a window observation
  auto pa = p;
  pa.noise = fusion::NoiseSource::automatic;
  auto po = p;
  po.denoise.measurement_var = 0.04;
  po.drift.observation_var = 0.04 + 1e-4;
  fusion::Channel auto_c(pa), stale(p), oracle(po);
  const std::size_t r = 50, blocks = 140 * 200;  // 140 s
  std::mt19937_64 rng(5);
  std::normal_distribution<double> unit(0.0, 1.0);
  std::vector<double> x2(r), truth(r), oa(r), os(r), oo(r);
  double se_auto = 0.0, se_stale = 0.0, se_oracle = 0.0;
  for (std::size_t b = 0; b < blocks; ++b) {
    const double sigma2 = b < 60 * 200 ? 0.1 : 0.2;
    for (std::size_t i = 0; i < r; ++i) {
      const double t = static_cast<double>(b * r + i) / p.fs2_hz;
      truth[i] = std::sin(2.0 * std::numbers::pi * 3.0 * t) +
                 0.5 * std::sin(2.0 * std::numbers::pi * 7.0 * t + 1.0);
      x2[i] = truth[i] + 0.3 + sigma2 * unit(rng);
    }
    const double x1 = truth[0] + 0.01 * unit(rng);
    const auto k1 = static_cast<std::int64_t>(b);
    for (fusion::Channel* c : {&auto_c, &stale, &oracle}) c->update_low(k1, x1, x2[0]);
    auto_c.process(k1 * 50, x2, oa);
    stale.process(k1 * 50, x2, os);
    oracle.process(k1 * 50, x2, oo);
    if (b >= 110 * 200) {  // the last 30 s: a whole window after the step has been adopted
      for (std::size_t i = 0; i < r; ++i) {
        se_auto += (oa[i] - truth[i]) * (oa[i] - truth[i]);
        se_stale += (os[i] - truth[i]) * (os[i] - truth[i]);
        se_oracle += (oo[i] - truth[i]) * (oo[i] - truth[i]);
      }
    }
  }
  std::printf("RMSE after the step: auto %.5f, stale %.5f, oracle %.5f; adoptions %llu\n",
              std::sqrt(se_auto / (30 * 200 * r)), std::sqrt(se_stale / (30 * 200 * r)),
              std::sqrt(se_oracle / (30 * 200 * r)),
              static_cast<unsigned long long>(auto_c.stats().noise_adoptions));
  EXPECT_GE(auto_c.stats().noise_adoptions, 1u);
  EXPECT_NEAR(std::sqrt(auto_c.stats().piezo_var_in_use) / 0.2, 1.0, 0.1);
  EXPECT_NEAR(se_auto / se_oracle, 1.0, 0.02);
  EXPECT_LT(se_auto, 0.97 * se_stale);
}

}  // namespace
}  // namespace vibfuse::scenarios
