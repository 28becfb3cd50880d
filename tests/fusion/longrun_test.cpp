// Thirty simulated days of stage 1 (accelerated: a low fs1, the high-rate stream not run). The
// production local polynomial must stay well conditioned and keep tracking; the paper's
// absolute-time polynomial is shown failing in the same run.

#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/Dense>

#include "vibfuse/fusion/channel.hpp"
#include "vibfuse/fusion/stages.hpp"

namespace vibfuse::fusion {
namespace {

/// Health of one covariance: symmetric, positive definite, and its condition number.
struct CovHealth {
  bool symmetric = true, pd = true;
  double cond = 0.0;
};

CovHealth inspect(const Eigen::MatrixXd& p) {
  CovHealth h;
  h.symmetric = (p - p.transpose()).cwiseAbs().maxCoeff() <= 1e-12 * p.cwiseAbs().maxCoeff();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (p + p.transpose()));
  const double lo = es.eigenvalues().minCoeff(), hi = es.eigenvalues().maxCoeff();
  h.pd =
      lo > 0.0 && Eigen::LLT<Eigen::MatrixXd>(0.5 * (p + p.transpose())).info() == Eigen::Success;
  h.cond = h.pd ? hi / lo : std::numeric_limits<double>::infinity();
  return h;
}

/// Per-day mean absolute drift error and worst covariance health of one design.
struct Track {
  std::vector<double> day_err;
  double worst_cond = 0.0;
  bool always_pd = true, always_symmetric = true;
  double first_bad_hour = -1.0;  ///< first hourly check that found the covariance not PD, h
};

TEST(LongRun, ThirtyDaysProductionStaysHealthyFaithfulDoesNot) {
  const double fs1 = 1.0;  // one update per second: 2.6 million updates per design
  const int ratio = 1;
  const std::int64_t per_day = 86400;
  const int days = 30;
  // A realistic slow drift: offset, daily thermal cycle, slow creep.
  auto drift = [](double t) {
    return 0.02 + 0.05 * std::sin(2.0 * std::numbers::pi * t / 86400.0) + 2e-8 * t;
  };

  DriftParams prod;
  prod.method = DriftMethod::local_poly;
  prod.order_q = 4;
  prod.anchor_period_s = 600.0;
  prod.process_noise_per_s = 1e-26;
  DriftParams faith;
  faith.method = DriftMethod::faithful;
  faith.order_q = 4;
  faith.faithful_q1 = 1e-13;  // the paper's value
  auto s_prod = make_stage1(prod, fs1, ratio);
  auto s_faith = make_stage1(faith, fs1, ratio);

  std::mt19937_64 rng(1234);
  std::normal_distribution<double> noise(0.0, std::sqrt(1.01e-2));
  Track tp, tf;
  tp.day_err.assign(days, 0.0);
  tf.day_err.assign(days, 0.0);
  std::size_t faithful_rejected = 0;
  for (std::int64_t k = 0; k < per_day * days; ++k) {
    const double t = static_cast<double>(k) / fs1;
    const double dx = drift(t) + noise(rng);
    ASSERT_TRUE(s_prod->update(k, dx)) << k;
    if (!s_faith->update(k, dx)) ++faithful_rejected;
    const auto day = static_cast<std::size_t>(k / per_day);
    tp.day_err[day] += std::abs(s_prod->drift_at(k) - drift(t)) / static_cast<double>(per_day);
    tf.day_err[day] += std::abs(s_faith->drift_at(k) - drift(t)) / static_cast<double>(per_day);
    if (k % 3600 == 3599) {
      for (auto* pr : {&tp, &tf}) {
        const auto h = inspect((pr == &tp ? s_prod : s_faith)->covariance());
        pr->worst_cond = std::max(pr->worst_cond, h.cond);
        if (!h.pd && pr->always_pd) pr->first_bad_hour = static_cast<double>(k + 1) / 3600.0;
        pr->always_pd = pr->always_pd && h.pd;
        pr->always_symmetric = pr->always_symmetric && h.symmetric;
      }
    }
  }
  for (int d : {0, 1, 9, 19, 29}) {
    std::printf("day %2d: mean |drift error| production %.3e, faithful %.3e\n", d + 1,
                tp.day_err[static_cast<std::size_t>(d)], tf.day_err[static_cast<std::size_t>(d)]);
  }
  std::printf("production: worst cond %.3e, PD %d, symmetric %d\n", tp.worst_cond, tp.always_pd,
              tp.always_symmetric);
  std::printf("faithful: worst cond %.3e, PD %d, symmetric %d, rejected %zu\n", tf.worst_cond,
              tf.always_pd, tf.always_symmetric, faithful_rejected);

  // Production: healthy covariance all month, drift error not growing.
  EXPECT_TRUE(tp.always_pd);
  EXPECT_TRUE(tp.always_symmetric);
  EXPECT_LT(tp.worst_cond, 1e12);
  double late = 0.0, early = tp.day_err[1];
  for (int d = 20; d < days; ++d) late = std::max(late, tp.day_err[static_cast<std::size_t>(d)]);
  EXPECT_LT(late, 1.5 * early + 1e-3);
  EXPECT_LT(late, 0.02);  // well below the 0.05 daily swing

  // Faithful, same data: the covariance loses positive definiteness (or its condition number
  // explodes), and its drift error is several times the production one.
  std::printf("faithful lost positive definiteness after %.1f h\n", tf.first_bad_hour);
  EXPECT_TRUE(!tf.always_pd || tf.worst_cond > 1e20);
  double f_late = 0.0;
  for (int d = 20; d < days; ++d)
    f_late = std::max(f_late, tf.day_err[static_cast<std::size_t>(d)]);
  EXPECT_GT(f_late, 3.0 * late);
}

TEST(LongRun, ThirtyDaysJointStaysHealthy) {
  // The joint channel with its defaults (q = 4, process noise 1e-15) for 30 simulated days, at
  // low rates so that it runs in a second: fs2 = 8 Hz, r = 4, a quartz with a 2nd-order 0.5 Hz
  // roll-off (point observation, noise correction active), a 1 s lag. A daily thermal cycle,
  // an offset and a creep on the piezo; a 0.3 Hz tone; white noise on both sensors, the piezo's
  // (6 mm/s^2) chosen so that both sensors weigh in the observation as on `mine` (at r = 4 the
  // quartz model passes a 32x larger share of the piezo noise than at r = 128). Per day: the
  // drift error and the fused error must stay flat, the noise estimates right.
  constexpr double fs2 = 8.0;
  constexpr int r = 4;
  ChannelParams p;
  p.fs2_hz = fs2;
  p.ratio = r;
  p.lag_s = 1.0;  // 8 samples
  p.drift.quartz_corner_hz = 0.5;
  p.drift.anchor_period_s = 600.0;
  constexpr double s1 = 0.003, s2 = 0.006;
  p.drift.observation_var = s1 * s1 + s2 * s2;
  p.denoise.measurement_var = s2 * s2;
  p.noise_window_s = 86400.0;
  Channel c(p);
  const auto lag = static_cast<std::size_t>(c.lag_samples());
  SosCascade quartz(butterworth_lowpass(2, 0.5, fs2), 1);
  quartz.prime(0.0);
  std::mt19937_64 rng(77);
  std::normal_distribution<double> n1(0.0, s1), n2(0.0, s2);
  auto drift = [](double t) {
    return 0.02 + 0.05 * std::sin(2.0 * std::numbers::pi * t / 86400.0) + 2e-8 * t;
  };
  const std::int64_t per_day = 86400 * 8;
  const int days = 30;
  std::vector<double> day_drift(days, 0.0), day_err(days, 0.0);
  std::vector<double> truth_ring(64, 0.0), x2(r), out(r);
  for (std::int64_t k2 = 0; k2 < per_day * days; k2 += r) {
    double x1 = 0.0;
    for (int i = 0; i < r; ++i) {
      const std::int64_t k = k2 + i;
      const double t = static_cast<double>(k) / fs2;
      const double v = 0.2 * std::sin(2.0 * std::numbers::pi * 0.3 * t);
      truth_ring[static_cast<std::size_t>(k) % truth_ring.size()] = v;
      x2[static_cast<std::size_t>(i)] = v + drift(t) + n2(rng);
      const double q = quartz.step(v);
      if (i == 0) x1 = q + n1(rng);
    }
    c.update_low(k2 / r, x1, x2[0]);
    c.process(k2, x2, out);
    const auto day = static_cast<std::size_t>(k2 / per_day);
    const double t = static_cast<double>(k2) / fs2;
    day_drift[day] += std::abs(c.drift_at(k2) - drift(t)) / static_cast<double>(per_day / r);
    for (int i = 0; i < r; ++i) {
      const std::int64_t idx = k2 + i - static_cast<std::int64_t>(lag);  // out[i]'s index
      if (idx < 0) continue;
      const double e = out[static_cast<std::size_t>(i)] -
                       truth_ring[static_cast<std::size_t>(idx) % truth_ring.size()];
      day_err[day] += e * e / static_cast<double>(per_day);
    }
  }
  for (int d : {0, 1, 9, 19, 29}) {
    std::printf("joint day %2d: mean |drift error| %.3e, fused error RMS %.4f\n", d + 1,
                day_drift[static_cast<std::size_t>(d)],
                std::sqrt(day_err[static_cast<std::size_t>(d)]));
  }
  const auto s = c.stats();
  std::printf("noise estimates: piezo %.4g (true %.4g), quartz %.4g (true %.4g)\n",
              s.noise_density_piezo, std::sqrt(2.0 / fs2) * s2, s.noise_density_quartz,
              std::sqrt(2.0 / (fs2 / r)) * s1);
  double late_drift = 0.0, late_err = 0.0;
  for (int d = 20; d < days; ++d) {
    late_drift = std::max(late_drift, day_drift[static_cast<std::size_t>(d)]);
    late_err = std::max(late_err, day_err[static_cast<std::size_t>(d)]);
  }
  EXPECT_LT(late_drift, 1.5 * day_drift[1] + 1e-3);  // not growing
  EXPECT_LT(late_drift, 0.01);                       // well below the 0.05 daily swing
  EXPECT_LT(std::sqrt(late_err), s2);                // below the piezo's own noise
  EXPECT_LT(late_err, 1.2 * day_err[1]);             // not growing
  EXPECT_NEAR(s.noise_density_piezo / (std::sqrt(2.0 / fs2) * s2), 1.0, 0.1);
  EXPECT_NEAR(s.noise_density_quartz / (std::sqrt(2.0 / (fs2 / r)) * s1), 1.0, 0.1);
  EXPECT_EQ(s.rejected_samples, 0u);
}

}  // namespace
}  // namespace vibfuse::fusion
