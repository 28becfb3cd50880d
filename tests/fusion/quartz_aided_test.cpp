// The joint method's quartz-aided denoiser: its periodic steady-state gains against the full
// time-varying Kalman filter of the same model, and what the quartz buys.

#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Dense>

#include "vibfuse/fusion/quartz_aided.hpp"

namespace vibfuse::fusion::detail {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kFs2 = 2000.0;
constexpr int kRatio = 10;

ChannelParams params() {
  ChannelParams p;
  p.fs2_hz = kFs2;
  p.ratio = kRatio;
  p.denoise.signal_bandwidth_hz = 20.0;
  p.denoise.signal_rms = 1.0;
  p.denoise.measurement_var = 1e-2;
  return p;
}

struct Record {
  std::vector<double> truth, piezo, x1_val;
  std::vector<std::int64_t> x1_tag;
};

Record record(std::size_t n, double sigma1, double sigma2) {
  Record rec;
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n1(0.0, sigma1), n2(0.0, sigma2);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<double> f(32), ph(32);
  for (std::size_t i = 0; i < f.size(); ++i) {
    f[i] = 20.0 * (1.0 - u(rng));
    ph[i] = 2.0 * std::numbers::pi * u(rng);
  }
  for (std::size_t k = 0; k < n; ++k) {
    double v = 0.0;
    for (std::size_t i = 0; i < f.size(); ++i) {
      v += std::sin(2.0 * std::numbers::pi * f[i] * static_cast<double>(k) / kFs2 + ph[i]);
    }
    v /= 4.0;  // RMS 1
    rec.truth.push_back(v);
    rec.piezo.push_back(v + n2(rng));
    if (k % kRatio == 0) {
      rec.x1_val.push_back(v + n1(rng));
      rec.x1_tag.push_back(static_cast<std::int64_t>(k / kRatio));
    }
  }
  return rec;
}

/// The record's quartz samples in the power-of-two ring, indexed by k1, that QuartzView reads
/// (one large enough to hold everything).
struct QuartzRing {
  explicit QuartzRing(const Record& rec) {
    std::size_t ring = 1;
    while (ring < rec.x1_val.size()) ring <<= 1;
    val.assign(ring, 0.0);
    tag.assign(ring, -1);
    for (std::size_t i = 0; i < rec.x1_val.size(); ++i) {
      val[i] = rec.x1_val[i];
      tag[i] = rec.x1_tag[i];
    }
  }
  [[nodiscard]] QuartzView view() const { return {val.data(), tag.data(), val.size() - 1}; }
  std::vector<double> val;
  std::vector<std::int64_t> tag;
};

TEST(QuartzAided, PeriodicGainsEqualTheTimeVaryingFilterAfterConvergence) {
  const ChannelParams p = params();
  const double var1 = 1e-4, var2 = p.denoise.measurement_var;
  auto den = make_quartz_aided(p, var1);
  const std::size_t n = 40000;
  const Record rec = record(n, std::sqrt(var1), std::sqrt(var2));
  const QuartzRing samples(rec);
  const QuartzView view = samples.view();
  std::vector<double> out = rec.piezo;
  // In blocks of uneven size, so the phase is carried across calls.
  for (std::size_t i = 0; i < n;) {
    const std::size_t len = std::min<std::size_t>(n - i, 37 + i % 11);
    den->run(static_cast<std::int64_t>(i), std::span(out).subspan(i, len), view);
    i += len;
  }

  // The reference: the same model, covariance propagated every sample, from the same start
  // (state at rest at the first sample).
  const SignalModel m = joint_signal_model(p.denoise, kFs2);
  Eigen::VectorXd s = Eigen::VectorXd::Unit(m.f.rows(), 0) * rec.piezo.front();
  Eigen::MatrixXd pc = m.q;
  for (int i = 0; i < 64; ++i) pc = m.f * pc * m.f.transpose() + m.q;
  // The per-phase gain for a constant, from the time-varying filter itself run on ones.
  std::vector<double> inv_gain(kRatio, 1.0);
  {
    Eigen::VectorXd c = Eigen::VectorXd::Zero(m.f.rows());
    Eigen::MatrixXd pk = pc;
    for (std::size_t k = 1; k < n; ++k) {
      c = m.f * c;
      pk = m.f * pk * m.f.transpose() + m.q;
      auto upd = [&](double r) {
        const Eigen::VectorXd g = pk.col(0) / (pk(0, 0) + r);
        c += g * (1.0 - c(0));
        pk -= g * pk.row(0);
        pk = 0.5 * (pk + pk.transpose()).eval();
      };
      if (k % kRatio == 0) upd(var1);
      upd(var2);
      if (k + kRatio >= n) inv_gain[k % kRatio] = 1.0 / c(0);
    }
  }
  double max_diff_late = 0.0, se_out = 0.0, se_raw = 0.0;
  for (std::size_t k = 1; k < n; ++k) {
    s = m.f * s;
    pc = m.f * pc * m.f.transpose() + m.q;
    auto update = [&](double y, double r) {
      const Eigen::VectorXd g = pc.col(0) / (pc(0, 0) + r);
      s += g * (y - s(0));
      pc -= g * pc.row(0);
      pc = 0.5 * (pc + pc.transpose()).eval();
    };
    if (k % kRatio == 0) update(rec.x1_val[k / kRatio], var1);
    update(rec.piezo[k], var2);
    if (k >= n / 2) {
      // The denoiser divides by its gain for a constant (per phase) so in-band amplitudes stay
      // right; compare the time-varying filter's estimate scaled the same way.
      max_diff_late = std::max(max_diff_late, std::abs(out[k] - s(0) * inv_gain[k % kRatio]));
      se_out += (out[k] - rec.truth[k]) * (out[k] - rec.truth[k]);
      se_raw += (rec.piezo[k] - rec.truth[k]) * (rec.piezo[k] - rec.truth[k]);
    }
  }
  std::printf("max |periodic - time-varying| over the second half: %.3e; RMSE %.4f (piezo %.4f)\n",
              max_diff_late, std::sqrt(se_out / (n / 2)), std::sqrt(se_raw / (n / 2)));
  EXPECT_LT(max_diff_late, 1e-9);
  // And the estimate is far better than the raw piezo: the quartz carries the band.
  EXPECT_LT(se_out, 0.25 * 0.25 * se_raw);
}

TEST(QuartzAided, AMissingQuartzSampleFallsBackToThePiezoForThatInstant) {
  const ChannelParams p = params();
  auto with = make_quartz_aided(p, 1e-4);
  auto without = make_quartz_aided(p, 1e-4);
  const Record rec = record(4000, 0.01, 0.1);
  std::vector<double> val(512, 0.0);
  std::vector<std::int64_t> tag(512, -1);
  for (std::size_t i = 0; i < val.size(); ++i) {
    val[i] = rec.x1_val[i];
    tag[i] = rec.x1_tag[i];
  }
  std::vector<std::int64_t> none(512, -1);
  std::vector<double> a = rec.piezo, b = rec.piezo;
  with->run(0, std::span(a).first(4000), QuartzView{val.data(), tag.data(), 511});
  without->run(0, std::span(b).first(4000), QuartzView{val.data(), none.data(), 511});
  double se_a = 0.0, se_b = 0.0;
  for (std::size_t k = 2000; k < 4000; ++k) {
    ASSERT_TRUE(std::isfinite(b[k]));
    se_a += (a[k] - rec.truth[k]) * (a[k] - rec.truth[k]);
    se_b += (b[k] - rec.truth[k]) * (b[k] - rec.truth[k]);
  }
  EXPECT_LT(se_a, 0.5 * se_b);  // the quartz helps, and its absence breaks nothing
}

/// Runs the fixed-lag denoiser with `lag` samples against the reference below.
void check_fixed_lag(std::int64_t lag) {
  // The reference: the time-varying Kalman filter of the state augmented with the vibration of
  // the last L samples, [x(k); v(k-1) .. v(k-L)], covariance propagated every sample; its last
  // entry after the update at k is the estimate of v(k - L) from all data up to k.
  const ChannelParams p = params();
  const double var1 = 1e-4, var2 = p.denoise.measurement_var;
  auto den = make_quartz_aided(p, var1, lag, 64);
  ASSERT_EQ(den->lag(), lag);
  auto causal = make_quartz_aided(p, var1);
  const std::size_t n = 20000;
  const Record rec = record(n, std::sqrt(var1), std::sqrt(var2));
  const QuartzRing samples(rec);
  const QuartzView view = samples.view();
  std::vector<double> lagged(n, kNaN), filtered = rec.piezo;
  for (std::size_t i = 0; i < n;) {  // blocks of uneven size, read back as soon as final
    const std::size_t len = std::min<std::size_t>(n - i, 5 + i % 13);
    den->push(static_cast<std::int64_t>(i), std::span(rec.piezo).subspan(i, len), view);
    const auto done = static_cast<std::int64_t>(i + len) - lag;
    const std::int64_t from = std::max<std::int64_t>(0, static_cast<std::int64_t>(i) - lag);
    if (done > from) {
      den->take(from, std::span(lagged).subspan(static_cast<std::size_t>(from),
                                                static_cast<std::size_t>(done - from)));
    }
    i += len;
  }
  causal->run(0, filtered, view);

  const SignalModel m = joint_signal_model(p.denoise, kFs2);
  const auto ns = m.f.rows(), na = ns + lag;
  Eigen::MatrixXd fa = Eigen::MatrixXd::Zero(na, na), qa = Eigen::MatrixXd::Zero(na, na);
  fa.topLeftCorner(ns, ns) = m.f;
  fa(ns, 0) = 1.0;
  for (std::int64_t i = 1; i < lag; ++i) fa(ns + i, ns + i - 1) = 1.0;
  qa.topLeftCorner(ns, ns) = m.q;
  // Per-phase gain for a constant of the reference, as the denoiser normalises by its own.
  auto run_reference = [&](auto&& piezo, auto&& quartz, std::vector<double>& est) {
    Eigen::VectorXd z = Eigen::VectorXd::Unit(na, 0) * piezo(0);
    Eigen::MatrixXd pa = Eigen::MatrixXd::Zero(na, na);
    Eigen::MatrixXd pc = m.q;
    for (int i = 0; i < 64; ++i) pc = m.f * pc * m.f.transpose() + m.q;
    pa.topLeftCorner(ns, ns) = pc;
    for (std::int64_t i = 0; i < lag; ++i) pa(ns + i, ns + i) = 1e6;  // unknown past
    est.assign(n, kNaN);
    for (std::size_t k = 1; k < n; ++k) {
      z = fa * z;
      pa = fa * pa * fa.transpose() + qa;
      auto update = [&](double y, double r) {
        const Eigen::VectorXd g = pa.col(0) / (pa(0, 0) + r);
        z += g * (y - z(0));
        pa -= g * pa.row(0);
        pa = 0.5 * (pa + pa.transpose()).eval();
      };
      if (k % kRatio == 0) update(quartz(k / kRatio), var1);
      update(piezo(k), var2);
      if (k >= static_cast<std::size_t>(lag)) est[k - lag] = z(na - 1);
    }
  };
  std::vector<double> ref, ones;
  run_reference([&](std::size_t k) { return rec.piezo[k]; },
                [&](std::size_t k1) { return rec.x1_val[k1]; }, ref);
  run_reference([](std::size_t) { return 1.0; }, [](std::size_t) { return 1.0; }, ones);
  double max_diff = 0.0, se_lag = 0.0, se_causal = 0.0;
  for (std::size_t k = n / 2; k + lag < n; ++k) {
    const double inv_gain = 1.0 / ones[n - lag - 1 - ((n - lag - 1 - k) % kRatio)];
    max_diff = std::max(max_diff, std::abs(lagged[k] - ref[k] * inv_gain));
    se_lag += (lagged[k] - rec.truth[k]) * (lagged[k] - rec.truth[k]);
    se_causal += (filtered[k] - rec.truth[k]) * (filtered[k] - rec.truth[k]);
  }
  std::printf("lag %lld: max |fixed-lag - augmented reference| %.3e; RMSE lag %.5f, causal %.5f\n",
              static_cast<long long>(lag), max_diff, std::sqrt(se_lag / (n / 2)),
              std::sqrt(se_causal / (n / 2)));
  EXPECT_LT(max_diff, 1e-9) << lag;
  // A lag of a few ms at 2 kHz is a fraction of the 20 Hz band's period, yet it helps.
  EXPECT_LT(se_lag, 0.9 * se_causal) << lag;
}

TEST(QuartzAided, FixedLagEqualsTheAugmentedStateKalmanFilterAfterConvergence) {
  check_fixed_lag(7);   // shorter than the quartz period (r = 10): the direct form
  check_fixed_lag(23);  // longer, and not a multiple of r (every phase pairing): the block form
}

}  // namespace
}  // namespace vibfuse::fusion::detail
