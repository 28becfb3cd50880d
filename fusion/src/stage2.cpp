// Stage-2 designs: the paper's window-measurement LP-Kalman filter, the production scalar
// measurement filter (steady-state gain or full covariance), and pass-through.

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include <Eigen/Dense>

#include "riccati.hpp"
#include "vibfuse/fusion/stages.hpp"

namespace vibfuse::fusion {
namespace {

[[noreturn]] void bad(const std::string& what) {
  throw std::invalid_argument("fusion: " + what);
}

void require_positive(double v, const char* name) {
  if (!(v > 0.0) || !std::isfinite(v)) {
    bad(std::string(name) + " must be positive and finite (got " + std::to_string(v) + ")");
  }
}

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// The LP model shared by all designs: S = [s_k .. s_{k-p}], F = companion of eq. 12.
template <int P>
struct LpModel {
  static constexpr int N = P + 1;
  using Vec = Eigen::Matrix<double, N, 1>;
  using Mat = Eigen::Matrix<double, N, N>;

  explicit LpModel(int p) {
    const auto c = lp_coefficients(p);
    for (int j = 0; j < P; ++j) coef[static_cast<std::size_t>(j)] = c[static_cast<std::size_t>(j)];
    f.setZero();
    for (int j = 0; j < P; ++j) f(0, j) = coef[static_cast<std::size_t>(j)];
    for (int i = 1; i < N; ++i) f(i, i - 1) = 1.0;
  }
  [[nodiscard]] Vec predict(const Vec& s) const {
    Vec out;
    double pred = 0.0;
    for (int j = 0; j < P; ++j) pred += coef[static_cast<std::size_t>(j)] * s(j);
    out(0) = pred;
    for (int i = 1; i < N; ++i) out(i) = s(i - 1);
    return out;
  }
  std::array<double, P> coef{};
  Mat f;
};

/// Production stage 2 with a steady-state gain: scalar measurement A = [1 0 .. 0], the gain
/// computed once by iterating the Riccati equation to convergence at construction.
template <int P>
class SteadyStateDenoiser final : public Stage2 {
  using M = LpModel<P>;
  static constexpr int N = M::N;

 public:
  SteadyStateDenoiser(int p, double q, double r) : model_(p) {
    typename M::Mat pp;
    const bool converged = detail::steady_prior(model_.f, q, r, 1e-15, 2000000, pp);
    if (!converged) {
      bad("denoise: the steady-state Riccati iteration did not converge (check "
          "signal_bandwidth_hz, signal_rms, measurement_var)");
    }
    prior_ = pp;
    k_ = pp.col(0) / (pp(0, 0) + r);
    for (int i = 0; i < N; ++i) kg_[static_cast<std::size_t>(i)] = k_(i);
  }

  std::size_t run(std::span<double> data) override {
    std::size_t rejected = 0;
    // Hand-unrolled on plain arrays: this loop carries the whole per-sample budget.
    std::array<double, N> s = s_;
    const auto& c = model_.coef;
    const auto& k = kg_;
    bool primed = primed_;
    for (double& y : data) {
      if (!std::isfinite(y)) {
        y = kNaN;
        ++rejected;
        continue;
      }
      if (!primed) {
        s.fill(y);  // a constant history: the first output is the first sample
        primed = true;
        continue;
      }
      double pred = 0.0;
      for (int j = 0; j < P; ++j)
        pred += c[static_cast<std::size_t>(j)] * s[static_cast<std::size_t>(j)];
      const double e = y - pred;
      for (int i = N - 1; i >= 1; --i) {
        s[static_cast<std::size_t>(i)] =
            s[static_cast<std::size_t>(i - 1)] + k[static_cast<std::size_t>(i)] * e;
      }
      s[0] = pred + k[0] * e;
      y = s[0];
    }
    s_ = s;
    primed_ = primed;
    return rejected;
  }
  void reset() override { primed_ = false; }
  [[nodiscard]] Eigen::MatrixXd covariance() const override { return prior_; }
  [[nodiscard]] Eigen::VectorXd gain() const override { return k_; }

 private:
  M model_;
  typename M::Mat prior_;
  typename M::Vec k_;
  std::array<double, N> kg_{};
  std::array<double, N> s_{};
  bool primed_ = false;
};

/// The same scalar-measurement model with the covariance propagated every sample: the reference
/// that the steady-state gain must equal after convergence.
template <int P>
class FullCovarianceDenoiser final : public Stage2 {
  using M = LpModel<P>;

 public:
  FullCovarianceDenoiser(int p, double q, double r) : model_(p), q_(q), r_(r) { reset(); }

  std::size_t run(std::span<double> data) override {
    std::size_t rejected = 0;
    for (double& y : data) {
      if (!std::isfinite(y)) {
        y = kNaN;
        ++rejected;
        continue;
      }
      if (!primed_) {
        s_.setConstant(y);
        primed_ = true;
        continue;
      }
      const typename M::Vec sp = model_.predict(s_);
      typename M::Mat pp = model_.f * p_ * model_.f.transpose();
      pp(0, 0) += q_;
      const typename M::Vec k = pp.col(0) / (pp(0, 0) + r_);
      s_ = sp + k * (y - sp(0));
      p_ = pp - k * pp.row(0);
      p_ = 0.5 * (p_ + p_.transpose()).eval();
      k_ = k;
      y = s_(0);
    }
    return rejected;
  }
  void reset() override {
    primed_ = false;
    p_ = M::Mat::Identity() * r_;  // the first sample is the state, with the measurement's error
    k_.setZero();
  }
  /// The prior (predicted) covariance of the next step, comparable with the steady state's.
  [[nodiscard]] Eigen::MatrixXd covariance() const override {
    typename M::Mat pp = model_.f * p_ * model_.f.transpose();
    pp(0, 0) += q_;
    return pp;
  }
  [[nodiscard]] Eigen::VectorXd gain() const override { return k_; }

 private:
  M model_;
  double q_, r_;
  typename M::Vec s_ = M::Vec::Zero();
  typename M::Mat p_;
  typename M::Vec k_;
  bool primed_ = false;
};

/// The paper's stage 2 (eqs. 11-18): measurement A = I of the window of the last p+1 samples,
/// full covariance, (p+1)x(p+1) solve per sample. Kept exactly as published, for reproduction.
template <int P>
class FaithfulWindowDenoiser final : public Stage2 {
  using M = LpModel<P>;
  static constexpr int N = M::N;

 public:
  FaithfulWindowDenoiser(int p, double q, double r) : model_(p), q_(q), r_(r) { reset(); }

  std::size_t run(std::span<double> data) override {
    std::size_t rejected = 0;
    for (double& y : data) {
      if (!std::isfinite(y)) {
        y = kNaN;
        ++rejected;
        continue;
      }
      if (!primed_) {
        b_.setConstant(y);
        s_ = b_;
        primed_ = true;
        continue;
      }
      for (int i = N - 1; i >= 1; --i) b_(i) = b_(i - 1);
      b_(0) = y;
      const typename M::Vec sp = model_.predict(s_);
      typename M::Mat pp = model_.f * p_ * model_.f.transpose();
      pp(0, 0) += q_;
      typename M::Mat sm = pp;
      sm.diagonal().array() += r_;
      // K = Pp (Pp + R)^-1; both symmetric, so K^T = (Pp + R)^-1 Pp.
      const typename M::Mat kt = sm.llt().solve(pp);
      const typename M::Mat k = kt.transpose();
      s_ = sp + k * (b_ - sp);
      p_ = (M::Mat::Identity() - k) * pp;  // eq. 18
      y = s_(0);
    }
    return rejected;
  }
  void reset() override {
    primed_ = false;
    p_ = M::Mat::Identity() * r_;
  }
  [[nodiscard]] Eigen::MatrixXd covariance() const override { return p_; }

 private:
  M model_;
  double q_, r_;
  typename M::Vec s_ = M::Vec::Zero();
  typename M::Vec b_ = M::Vec::Zero();
  typename M::Mat p_;
  bool primed_ = false;
};

/// Pass-through; still turns non-finite samples into NaN and counts them.
class NoDenoise final : public Stage2 {
 public:
  std::size_t run(std::span<double> data) override {
    std::size_t rejected = 0;
    for (double& y : data) {
      if (!std::isfinite(y)) {
        y = kNaN;
        ++rejected;
      }
    }
    return rejected;
  }
  void reset() override {}
};

template <template <int> class T, int... Ps>
std::unique_ptr<Stage2> pick(int p, std::integer_sequence<int, Ps...>, double q, double r) {
  std::unique_ptr<Stage2> out;
  ((p == Ps + 1 ? (out = std::make_unique<T<Ps + 1>>(p, q, r), 0) : 0), ...);
  return out;
}

}  // namespace

std::unique_ptr<Stage2> make_stage2(const DenoiseParams& p, double fs2_hz) {
  require_positive(fs2_hz, "fs2_hz");
  if (p.method == DenoiseMethod::none) return std::make_unique<NoDenoise>();
  if (p.order_p < 1 || p.order_p > 8) {
    bad("denoise.order_p must be in 1..8 (got " + std::to_string(p.order_p) + ")");
  }
  require_positive(p.measurement_var, "denoise.measurement_var");
  constexpr auto seq = std::make_integer_sequence<int, 8>{};
  if (p.method == DenoiseMethod::faithful_window) {
    require_positive(p.faithful_process_var, "denoise.faithful_process_var");
    return pick<FaithfulWindowDenoiser>(p.order_p, seq, p.faithful_process_var, p.measurement_var);
  }
  // 0: the whole band is the signal's, so the design's answer is the identity.
  if (p.signal_bandwidth_hz == 0.0) return std::make_unique<NoDenoise>();
  // 0: the whole band is the signal's, so the design's answer is the identity.
  if (p.signal_bandwidth_hz == 0.0) return std::make_unique<NoDenoise>();
  require_positive(p.signal_bandwidth_hz, "denoise.signal_bandwidth_hz");
  require_positive(p.signal_rms, "denoise.signal_rms");
  if (p.signal_bandwidth_hz > 0.5 * fs2_hz) {
    bad("denoise.signal_bandwidth_hz must not exceed fs2/2 = " + std::to_string(0.5 * fs2_hz) +
        " (got " + std::to_string(p.signal_bandwidth_hz) + ")");
  }
  const double q =
      design_process_var(p.order_p, p.signal_bandwidth_hz, p.signal_rms, p.measurement_var, fs2_hz);
  if (!(q > 0.0)) {
    bad("denoise: signal_bandwidth_hz is too small for fs2 (process variance underflows)");
  }
  if (p.method == DenoiseMethod::steady_state) {
    return pick<SteadyStateDenoiser>(p.order_p, seq, q, p.measurement_var);
  }
  return pick<FullCovarianceDenoiser>(p.order_p, seq, q, p.measurement_var);
}

}  // namespace vibfuse::fusion
