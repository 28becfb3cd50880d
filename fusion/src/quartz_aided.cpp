// The quartz-aided band-limited denoiser of the joint method (quartz_aided.hpp).

#include "vibfuse/fusion/quartz_aided.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include <complex>
#include <numbers>

#include <unsupported/Eigen/MatrixFunctions>

#include "vibfuse/fusion/stages.hpp"

namespace vibfuse::fusion::detail {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

[[noreturn]] void bad(const std::string& what) {
  throw std::invalid_argument("fusion: " + what);
}

/// Riccati steps allowed for the periodic iteration to repeat (a narrow band converges slowly;
/// each step is a few dozen flops, so this bounds construction to well under a second).
constexpr long kMaxSteps = 8000000;

/// The denoiser over a signal model of N states (output: state 0), x(k+1) = F x(k) + w, w ~ Q.
template <int N>
class QuartzAided final : public QuartzAidedDenoiser {
  using Vec = Eigen::Matrix<double, N, 1>;
  using Mat = Eigen::Matrix<double, N, N>;

 public:
  QuartzAided(const Mat& f, const Mat& q, double r2, double r1, int ratio)
      : f_(f), ratio_(ratio), k_(static_cast<std::size_t>(ratio)) {
    // One period from phase 0: the quartz update (phase 0 only), the piezo update, the
    // prediction to the next sample. Iterated until the prior at phase 0 repeats: the periodic
    // steady state, which the time-varying filter reaches from any start.
    Mat pp = q;
    for (int i = 0; i < 64; ++i) pp = f * pp * f.transpose() + q;  // a prior of the right scale
    bool done = false;
    double post_sum = 0.0;
    for (long step = 0; step < kMaxSteps && !done; step += ratio) {
      const Mat start = pp;
      post_sum = 0.0;
      for (int j = 0; j < ratio; ++j) {
        if (j == 0) {
          k0_alone_ = pp.col(0) / (pp(0, 0) + r2);
          kq_ = pp.col(0) / (pp(0, 0) + r1);
          pp -= kq_ * pp.row(0);
        }
        const Vec k = pp.col(0) / (pp(0, 0) + r2);
        k_[static_cast<std::size_t>(j)] = k;
        pp -= k * pp.row(0);
        post_sum += pp(0, 0);
        const Mat next = f * pp * f.transpose() + q;
        pp = 0.5 * (next + next.transpose());
      }
      const double change = (pp - start).cwiseAbs().maxCoeff();
      done = pp.allFinite() && change <= 1e-13 * pp.cwiseAbs().maxCoeff();
    }
    if (!done) {
      bad("denoise: the periodic Riccati iteration of the quartz-aided denoiser did not "
          "converge (check signal_bandwidth_hz, signal_rms, measurement_var)");
    }
    prior0_ = pp;
    model_error_var_ = post_sum / ratio;
    // The model is mean-reverting (a stable low-pass driven by noise), so the estimate of an
    // in-band tone is shrunk a little towards 0 (-0.14 dB for a 200 Hz band at 1 kHz). An
    // amplitude must be right in the band it is configured for: divide by the filter's gain for
    // a constant measured by both sensors, per phase, found by running the periodic filter on it.
    Vec s = Vec::Zero();
    std::vector<double> g(static_cast<std::size_t>(ratio), 1.0);
    for (int period = 0; period < 100000; ++period) {
      double change = 0.0;
      for (int j = 0; j < ratio; ++j) {
        Vec sp = f_ * s;
        if (j == 0) sp += kq_ * (1.0 - sp(0));
        s = sp + k_[static_cast<std::size_t>(j)] * (1.0 - sp(0));
        change = std::max(change, std::abs(s(0) - g[static_cast<std::size_t>(j)]));
        g[static_cast<std::size_t>(j)] = s(0);
      }
      if (change < 1e-15) break;
    }
    for (int j = 0; j < ratio; ++j) inv_gain_.push_back(1.0 / g[static_cast<std::size_t>(j)]);
  }

  std::size_t run(std::int64_t first, std::span<double> data, const QuartzView& quartz) override {
    std::size_t rejected = 0;
    Vec s = s_;
    const auto r = static_cast<std::int64_t>(ratio_);
    std::int64_t phase = ((first % r) + r) % r;
    for (std::size_t i = 0; i < data.size(); ++i, phase = phase + 1 == r ? 0 : phase + 1) {
      double& y = data[i];
      if (!std::isfinite(y)) {
        y = kNaN;
        ++rejected;
        continue;
      }
      if (!primed_) {
        s.setZero();
        s(0) = y;  // at rest at the first sample: the first output is the first sample
        primed_ = true;
        continue;
      }
      Vec sp = f_ * s;
      const Vec* k = &k_[static_cast<std::size_t>(phase)];
      if (phase == 0) {
        const double x1 = quartz.at((first + static_cast<std::int64_t>(i)) / r);
        if (std::isfinite(x1)) {
          sp += kq_ * (x1 - sp(0));
        } else {
          k = &k0_alone_;  // the quartz sample is late or lost: the piezo alone at this instant
        }
      }
      s = sp + *k * (y - sp(0));
      y = s(0) * inv_gain_[static_cast<std::size_t>(phase)];
    }
    s_ = s;
    return rejected;
  }

  void reset() override { primed_ = false; }
  [[nodiscard]] Eigen::MatrixXd prior_at_phase0() const override { return prior0_; }
  [[nodiscard]] Eigen::VectorXd piezo_gain(int j) const override {
    return k_.at(static_cast<std::size_t>(j));
  }
  [[nodiscard]] Eigen::VectorXd quartz_gain() const override { return kq_; }
  [[nodiscard]] double model_error_var() const override { return model_error_var_; }

 private:
  Mat f_;
  int ratio_;
  std::vector<Vec> k_;            ///< piezo gain per phase (phase 0: after the quartz update)
  std::vector<double> inv_gain_;  ///< per phase: 1 / the filter's gain for a constant
  Vec kq_ = Vec::Zero(), k0_alone_ = Vec::Zero();
  Mat prior0_;
  double model_error_var_ = 0.0;
  Vec s_ = Vec::Zero();
  bool primed_ = false;
};

/// The signal model: white noise through an analog Butterworth low-pass of order N at the
/// band edge (a flat band with a smooth edge, which the LP line model of stage 2 is not),
/// in phase-variable states x_k = s^(k) / wc^k, discretised exactly at fs2 (Van Loan), its
/// intensity scaled so the stationary RMS is signal_rms.
template <int N>
void butterworth_model(double band_hz, double rms, double fs2, Eigen::Matrix<double, N, N>& f,
                       Eigen::Matrix<double, N, N>& q) {
  using Mat = Eigen::Matrix<double, N, N>;
  // Denominator of the normalised Butterworth: prod (s - p_k), p_k on the left unit circle.
  std::array<std::complex<double>, N + 1> poly{};
  poly[0] = 1.0;
  for (int k = 0; k < N; ++k) {
    const std::complex<double> pk =
        std::polar(1.0, std::numbers::pi * (2.0 * k + N + 1) / (2.0 * N));
    for (int i = k + 1; i >= 1; --i) poly[i] = poly[i] - pk * poly[i - 1];  // times (s - pk)
  }
  const double wc = 2.0 * std::numbers::pi * band_hz;
  const double dt = 1.0 / fs2;
  // x' = wc (shift x) for k < N-1; x_{N-1}' = wc (-sum a_k x_k + u); a_k = poly[N - k].
  Mat a = Mat::Zero();
  for (int k = 0; k + 1 < N; ++k) a(k, k + 1) = wc;
  for (int k = 0; k < N; ++k) a(N - 1, k) = -wc * poly[static_cast<std::size_t>(N - k)].real();
  Eigen::Matrix<double, 2 * N, 2 * N> m = Eigen::Matrix<double, 2 * N, 2 * N>::Zero();
  m.template topLeftCorner<N, N>() = -a * dt;
  m(N - 1, 2 * N - 1) = wc * wc * dt;  // b b' with b = wc e_{N-1}, unit intensity
  m.template bottomRightCorner<N, N>() = a.transpose() * dt;
  const Eigen::Matrix<double, 2 * N, 2 * N> e = m.exp();
  f = e.template bottomRightCorner<N, N>().transpose();
  q = f * e.template topRightCorner<N, N>();
  q = 0.5 * (q + q.transpose()).eval();
  // Stationary covariance by doubling: P = sum F^k Q F'^k.
  Mat p = q, phi = f;
  for (int i = 0; i < 64; ++i) {
    p += phi * p * phi.transpose();
    phi = phi * phi;
    if (phi.cwiseAbs().maxCoeff() < 1e-30) break;
  }
  q *= rms * rms / p(0, 0);
}

}  // namespace

double QuartzView::at(std::int64_t k1) const {
  const std::size_t slot = static_cast<std::size_t>(k1) & mask;
  return tag[slot] == k1 ? value[slot] : kNaN;
}

namespace {
// Order 8: on paper-sec4 orders 4 / 6 / 8 gave RMSE 0.0139 / 0.0119 / 0.0112 at 10 Hz (the closer
// the model is to the flat band, the better); 8 states keep a sample under 100 flops.
constexpr int kOrder = 8;
}  // namespace

SignalModel joint_signal_model(const DenoiseParams& d, double fs2_hz) {
  Eigen::Matrix<double, kOrder, kOrder> f, q;
  butterworth_model<kOrder>(d.signal_bandwidth_hz, d.signal_rms, fs2_hz, f, q);
  return {f, q};
}

std::unique_ptr<QuartzAidedDenoiser> make_quartz_aided(const ChannelParams& p, double var1) {
  const DenoiseParams& d = p.denoise;
  (void)make_stage2(d, p.fs2_hz);  // the same parameter checks as the piezo-only design
  if (!(var1 > 0.0)) {
    bad("the quartz-aided denoiser needs a quartz noise variance: drift.observation_var must "
        "exceed denoise.measurement_var (sigma1^2 = their difference)");
  }
  Eigen::Matrix<double, kOrder, kOrder> f, q;
  butterworth_model<kOrder>(d.signal_bandwidth_hz, d.signal_rms, p.fs2_hz, f, q);
  return std::make_unique<QuartzAided<kOrder>>(f, q, d.measurement_var, var1, p.ratio);
}

}  // namespace vibfuse::fusion::detail
