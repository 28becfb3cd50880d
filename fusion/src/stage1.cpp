// Stage-1 designs: the paper's absolute-time polynomial, the production local polynomial, the
// complementary Butterworth pair, and "none". See docs/fusion.md for the models.

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include <Eigen/Dense>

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

/// The paper's stage 1 (eqs. 3-10): state C = [c_q .. c_1] of d(t) = sum c_i t^i in absolute
/// time t = k1/fs1, random walk with constant Q1. Kept exactly as published, for reproduction.
template <int Q>
class FaithfulDrift final : public Stage1 {
  using Vec = Eigen::Matrix<double, Q, 1>;
  using Mat = Eigen::Matrix<double, Q, Q>;

 public:
  FaithfulDrift(const DriftParams& p, double fs1, int ratio)
      : inv_fs1_(1.0 / fs1),
        inv_fs2_(1.0 / (fs1 * ratio)),
        q1_(p.faithful_q1),
        r_(p.observation_var) {
    c_.setZero();
    p_ = Mat::Identity() * p.initial_var;
  }

  void set_observation_var(double r) override { r_ = r; }
  bool update(std::int64_t k1, double dx) override {
    if (!std::isfinite(dx) || (have_last_ && k1 <= last_k1_)) return false;
    const auto steps = have_last_ ? static_cast<double>(k1 - last_k1_) : 0.0;
    const double t = static_cast<double>(k1) * inv_fs1_;
    Vec h;
    double tp = t;  // H = [t^q .. t]: h(Q-1) = t, h(0) = t^q
    for (int i = Q - 1; i >= 0; --i) {
      h(i) = tp;
      tp *= t;
    }
    Mat pp = p_;
    pp.diagonal().array() += q1_ * steps;  // random walk, eq. 5
    const Vec ph = pp * h;
    const double s = h.dot(ph) + r_;
    const Vec k = ph / s;
    const double innov = dx - h.dot(c_);
    const Vec c_new = c_ + k * innov;
    const Mat p_new = (Mat::Identity() - k * h.transpose()) * pp;  // eq. 7, standard form
    if (!c_new.allFinite() || !p_new.allFinite()) return false;    // keep the last good state
    c_ = c_new;
    p_ = p_new;
    innov_ = innov;
    last_k1_ = k1;
    have_last_ = true;
    return true;
  }

  void correct(std::int64_t first_k2, std::span<const double> x2,
               std::span<double> out) const override {
    const std::size_t n = x2.size();
    for (std::size_t i = 0; i < n; ++i) {
      const double t = static_cast<double>(first_k2 + static_cast<std::int64_t>(i)) * inv_fs2_;
      out[i] = x2[i] - eval(t);
    }
  }

  [[nodiscard]] double drift_at(std::int64_t k2) const override {
    return eval(static_cast<double>(k2) * inv_fs2_);
  }
  [[nodiscard]] double drift_rate_at(std::int64_t k2) const override {
    const double t = static_cast<double>(k2) * inv_fs2_;
    double d = 0.0;  // sum i c_i t^(i-1), Horner
    for (int i = 0; i < Q; ++i) d = d * t + (Q - i) * c_(i);
    return d;
  }
  [[nodiscard]] double last_innovation() const override { return innov_; }
  [[nodiscard]] Eigen::MatrixXd covariance() const override { return p_; }
  [[nodiscard]] Eigen::VectorXd state() const override { return c_; }

 private:
  [[nodiscard]] double eval(double t) const {
    double d = 0.0;  // ((c_q t + c_{q-1}) t + ...) t: H(t) C by Horner, no constant term
    for (int i = 0; i < Q; ++i) d = (d + c_(i)) * t;
    return d;
  }

  double inv_fs1_, inv_fs2_, q1_, r_;
  Vec c_;
  Mat p_;
  double innov_ = 0.0;
  std::int64_t last_k1_ = 0;
  bool have_last_ = false;
};

/// Production stage 1: d(t) = sum_i a_i tau^i, tau = (t - t_anchor) / T, with an offset a_0, a
/// q-th derivative driven by continuous white noise, and re-anchoring every T so that tau stays
/// in [0, 1) and the covariance stays well conditioned forever.
template <int Q>
class LocalPolyDrift final : public Stage1 {
  static constexpr int N = Q + 1;
  using Vec = Eigen::Matrix<double, N, 1>;
  using Mat = Eigen::Matrix<double, N, N>;

 public:
  LocalPolyDrift(const DriftParams& p, double fs1, int ratio)
      : ratio_(ratio), r_(p.observation_var) {
    anchor_len_ = std::llround(p.anchor_period_s * fs1);
    if (anchor_len_ < 1) {
      bad("drift.anchor_period_s must span at least one low-rate sample (got " +
          std::to_string(p.anchor_period_s) + " s at fs1 = " + std::to_string(fs1) + " Hz)");
    }
    // T is the anchor period rounded to whole samples, so a re-anchor is a shift by exactly 1.
    period_s_ = static_cast<double>(anchor_len_) / fs1;
    inv_len_ = 1.0 / static_cast<double>(anchor_len_);
    inv_span2_ = 1.0 / (static_cast<double>(anchor_len_) * ratio);
    qc_ = p.process_noise_per_s;
    q_step_ = noise_for(1.0 / fs1);
    shift1_ = shift(1.0);
    a_.setZero();
    p_ = Mat::Identity() * p.initial_var;
  }

  void set_observation_var(double r) override { r_ = r; }
  bool update(std::int64_t k1, double dx) override {
    if (!std::isfinite(dx) || (have_last_ && k1 <= last_k1_)) return false;
    Vec a = a_;
    Mat pm = p_;
    std::int64_t anchor = anchor_;
    if (!have_last_) {
      anchor = k1;  // the first observation anchors the local time; prior is zero +- initial_var
    } else {
      const std::int64_t n = (k1 - anchor) / anchor_len_;
      if (n >= 1) {
        // Exact Taylor shift of polynomial and covariance to the new anchor (integer shift n).
        const Mat s = n == 1 ? shift1_ : shift(static_cast<double>(n));
        a = s * a;
        pm = s * pm * s.transpose();
        anchor += n * anchor_len_;
      }
      const std::int64_t steps = k1 - last_k1_;
      const Mat qn =
          steps == 1 ? q_step_ : noise_for(static_cast<double>(steps) * period_s_ * inv_len_);
      // The noise enters at the current time (Taylor coefficients around tau), which are the
      // anchored coefficients shifted by tau: a = S(-tau) b.
      const double tau = static_cast<double>(k1 - anchor) * inv_len_;
      const Mat m = shift(-tau);
      pm += m * qn * m.transpose();
    }
    const double tau = static_cast<double>(k1 - anchor) * inv_len_;
    Vec h;
    double tp = 1.0;
    for (int i = 0; i < N; ++i) {
      h(i) = tp;
      tp *= tau;
    }
    const Vec ph = pm * h;
    const double s = h.dot(ph) + r_;
    const double innov = dx - h.dot(a);
    a += ph * (innov / s);
    // Outer-product form: symmetric by construction; then symmetrised against round-off drift.
    pm -= ph * (ph.transpose() / s);
    pm = 0.5 * (pm + pm.transpose()).eval();
    if (!a.allFinite() || !pm.allFinite()) return false;
    a_ = a;
    p_ = pm;
    anchor_ = anchor;
    innov_ = innov;
    innov_var_ = s;
    last_k1_ = k1;
    have_last_ = true;
    return true;
  }

  void correct(std::int64_t first_k2, std::span<const double> x2,
               std::span<double> out) const override {
    // Horner in tau for every sample: tau is formed from an exact integer offset, so no error
    // accumulates along the block (unlike forward differences); cost is q FMAs per sample.
    const double off = static_cast<double>(first_k2 - anchor_ * ratio_);
    const std::size_t n = x2.size();
    const double inv = inv_span2_;
    const Vec a = a_;
    const double* in = x2.data();
    double* o = out.data();
    for (std::size_t i = 0; i < n; ++i) {
      const double tau = (off + static_cast<double>(i)) * inv;
      double d = a(Q);
      for (int j = Q - 1; j >= 0; --j) d = d * tau + a(j);
      o[i] = in[i] - d;
    }
  }

  [[nodiscard]] double drift_at(std::int64_t k2) const override {
    const double tau = static_cast<double>(k2 - anchor_ * ratio_) * inv_span2_;
    double d = a_(Q);
    for (int j = Q - 1; j >= 0; --j) d = d * tau + a_(j);
    return d;
  }
  [[nodiscard]] double drift_rate_at(std::int64_t k2) const override {
    const double tau = static_cast<double>(k2 - anchor_ * ratio_) * inv_span2_;
    double d = Q * a_(Q);
    for (int j = Q - 1; j >= 1; --j) d = d * tau + j * a_(j);
    return d / period_s_;
  }
  [[nodiscard]] double last_innovation() const override { return innov_; }
  [[nodiscard]] double last_innovation_var() const override { return innov_var_; }
  [[nodiscard]] Eigen::MatrixXd covariance() const override { return p_; }
  [[nodiscard]] Eigen::VectorXd state() const override { return a_; }

 private:
  /// S(delta): coefficients around tau0 + delta from coefficients around tau0 (binomial).
  static Mat shift(double delta) {
    Mat s = Mat::Zero();
    for (int i = 0; i < N; ++i) {
      double binom = 1.0;  // C(i, j) for j = i, i-1, ..
      double pw = 1.0;     // delta^(i-j)
      for (int j = i; j >= 0; --j) {
        s(j, i) = binom * pw;
        binom = binom * j / (i - j + 1);
        pw *= delta;
      }
    }
    return s;
  }

  /// Discretised noise of d^(q+1) = w (intensity qc) over dt seconds, as the covariance of the
  /// normalised Taylor coefficients b_i = d^(i) T^i / i! around the end of the step:
  /// Cov(d^(i), d^(j)) = qc dt^(2q+1-i-j) / ((q-i)! (q-j)! (2q+1-i-j)).
  [[nodiscard]] Mat noise_for(double dt) const {
    Mat m;
    const double h = dt / period_s_;
    const double scale = qc_ * std::pow(period_s_, 2 * Q + 1);
    auto fact = [](int k) {
      double f = 1.0;
      for (int i = 2; i <= k; ++i) f *= i;
      return f;
    };
    for (int i = 0; i < N; ++i) {
      for (int j = 0; j < N; ++j) {
        const int e = 2 * Q + 1 - i - j;
        m(i, j) = scale * std::pow(h, e) /
                  (fact(i) * fact(j) * fact(Q - i) * fact(Q - j) * static_cast<double>(e));
      }
    }
    return m;
  }

  std::int64_t ratio_;
  double r_;
  std::int64_t anchor_len_ = 1;
  double period_s_ = 1.0, inv_len_ = 1.0, inv_span2_ = 1.0, qc_ = 0.0;
  Mat q_step_, shift1_;
  Vec a_;
  Mat p_;
  std::int64_t anchor_ = 0;
  double innov_ = 0.0, innov_var_ = 0.0;
  std::int64_t last_k1_ = 0;
  bool have_last_ = false;
};

/// Complementary stage 1: d = LP(x2 - x1) at fs1, held between updates, so the output is
/// LP(x1) + HP(x2) with HP = 1 - LP, LP a Butterworth cascade (sos.hpp).
class ComplementaryDrift final : public Stage1 {
 public:
  ComplementaryDrift(const DriftParams& p, double fs1)
      : fs1_(fs1),
        lp_(butterworth_lowpass(p.crossover_order, p.crossover_hz, fs1), p.crossover_order / 2) {}

  bool update(std::int64_t k1, double dx) override {
    if (!std::isfinite(dx) || (have_last_ && k1 <= last_k1_)) return false;
    if (!have_last_) {
      lp_.prime(dx);
      d_ = d_prev_ = dx;
    }
    const double innov = dx - d_;
    const double y = lp_.step(dx);
    d_prev_ = d_;
    d_ = y;
    innov_ = innov;
    last_k1_ = k1;
    have_last_ = true;
    return true;
  }

  void correct(std::int64_t, std::span<const double> x2, std::span<double> out) const override {
    const double d = d_;
    for (std::size_t i = 0; i < x2.size(); ++i) out[i] = x2[i] - d;
  }
  [[nodiscard]] double drift_at(std::int64_t) const override { return d_; }
  [[nodiscard]] double drift_rate_at(std::int64_t) const override { return (d_ - d_prev_) * fs1_; }
  [[nodiscard]] double last_innovation() const override { return innov_; }
  [[nodiscard]] Eigen::VectorXd state() const override { return Eigen::VectorXd::Constant(1, d_); }

 private:
  double fs1_;
  SosCascade lp_;
  double d_ = 0.0, d_prev_ = 0.0, innov_ = 0.0;
  std::int64_t last_k1_ = 0;
  bool have_last_ = false;
};

/// No drift correction: the piezo passes through (for comparisons).
class NoDrift final : public Stage1 {
 public:
  bool update(std::int64_t, double dx) override {
    if (!std::isfinite(dx)) return false;
    innov_ = dx;
    return true;
  }
  void correct(std::int64_t, std::span<const double> x2, std::span<double> out) const override {
    for (std::size_t i = 0; i < x2.size(); ++i) out[i] = x2[i];
  }
  [[nodiscard]] double drift_at(std::int64_t) const override { return 0.0; }
  [[nodiscard]] double drift_rate_at(std::int64_t) const override { return 0.0; }
  [[nodiscard]] double last_innovation() const override { return innov_; }

 private:
  double innov_ = 0.0;
};

template <template <int> class T, int... Qs>
std::unique_ptr<Stage1> pick(int q, std::integer_sequence<int, Qs...>, const DriftParams& p,
                             double fs1, int ratio) {
  std::unique_ptr<Stage1> out;
  ((q == Qs + 1 ? (out = std::make_unique<T<Qs + 1>>(p, fs1, ratio), 0) : 0), ...);
  return out;
}

}  // namespace

std::unique_ptr<Stage1> make_stage1(const DriftParams& p, double fs1_hz, int ratio) {
  require_positive(fs1_hz, "fs1 (fs2_hz / ratio)");
  if (ratio < 1) bad("ratio must be an integer >= 1 (got " + std::to_string(ratio) + ")");
  switch (p.method) {
    case DriftMethod::faithful:
    case DriftMethod::local_poly:
      if (p.order_q < 1 || p.order_q > 5) {
        bad("drift.order_q must be in 1..5 (got " + std::to_string(p.order_q) + ")");
      }
      require_positive(p.observation_var, "drift.observation_var");
      require_positive(p.initial_var, "drift.initial_var");
      if (p.method == DriftMethod::faithful) {
        require_positive(p.faithful_q1, "drift.faithful_q1");
        return pick<FaithfulDrift>(p.order_q, std::make_integer_sequence<int, 5>{}, p, fs1_hz,
                                   ratio);
      }
      require_positive(p.process_noise_per_s, "drift.process_noise_per_s");
      require_positive(p.anchor_period_s, "drift.anchor_period_s");
      return pick<LocalPolyDrift>(p.order_q, std::make_integer_sequence<int, 5>{}, p, fs1_hz,
                                  ratio);
    case DriftMethod::complementary:
      return std::make_unique<ComplementaryDrift>(p, fs1_hz);
    case DriftMethod::none:
      return std::make_unique<NoDrift>();
  }
  bad("drift.method is not a known method");
}

}  // namespace vibfuse::fusion
