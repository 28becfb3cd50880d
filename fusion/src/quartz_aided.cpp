// The quartz-aided band-limited denoiser of the joint method (quartz_aided.hpp). Over 400 lines
// because the causal filter, its fixed-lag smoother (the gain tables and their two run-time
// forms: a direct multiply-add per lag for lags shorter than a quartz period, the block form
// otherwise) and the signal model are one design computed together from the same periodic
// Riccati solution; splitting them would expose its intermediate matrices across files.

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
  QuartzAided(const Mat& f, const Mat& q, double r2, double r1, int ratio, std::int64_t lag,
              std::size_t ring)
      : f_(f),
        q_(q),
        ratio_(ratio),
        k_(static_cast<std::size_t>(ratio)),
        g_(static_cast<std::size_t>(ratio), 1.0),
        e_piezo_(static_cast<std::size_t>(ratio), 0.0),
        inv_gain_(static_cast<std::size_t>(ratio), 1.0),
        lag_(lag),
        ring_size_(ring) {
    Mat pp = q;
    for (int i = 0; i < 64; ++i) pp = f * pp * f.transpose() + q;  // a prior of the right scale
    if (!solve(r2, r1, pp)) {
      bad("denoise: the periodic Riccati iteration of the quartz-aided denoiser did not "
          "converge (check signal_bandwidth_hz, signal_rms, measurement_var)");
    }
  }

  bool retune(double r2, double r1) override {
    if (!(r2 > 0.0) || !(r1 > 0.0)) return false;
    // Warm start from the periodic prior in use: it is close when the noise moved by tens of
    // per cent, so the iteration takes fewer periods than at construction.
    return solve(r2, r1, prior0_);
  }

  void push(std::int64_t first, std::span<const double> in, const QuartzView& quartz) override {
    Vec s = s_;
    const auto r = static_cast<std::int64_t>(ratio_);
    const auto l = static_cast<std::size_t>(lag_);
    std::int64_t phase = ((first % r) + r) % r;
    for (std::size_t i = 0; i < in.size(); ++i, phase = phase + 1 == r ? 0 : phase + 1) {
      const std::int64_t k = first + static_cast<std::int64_t>(i);
      double& slot = ring_[static_cast<std::size_t>(k) & mask_];
      const double y = in[i];
      if (!std::isfinite(y)) {
        slot = kNaN;
        if (blocks_ && primed_) block_step(k, static_cast<std::size_t>(phase), 0.0, 0.0, false);
        continue;
      }
      if (!primed_) {
        s.setZero();
        s(0) = y;
        slot = y;
        primed_ = true;
        valid_from_ = k;
        if (blocks_) {
          const auto rr = static_cast<std::int64_t>(ratio_);
          block_ = k >= 0 ? k / rr : -((-k + rr - 1) / rr);
          acc_.setZero();
          block_step(k, static_cast<std::size_t>(phase), 0.0, 0.0, false);
        }
        continue;
      }
      Vec sp = f_ * s;
      const Vec* gain = &k_[static_cast<std::size_t>(phase)];
      const double* table = smooth_piezo_.data() + static_cast<std::size_t>(phase) * l;
      double eq = 0.0;
      bool alone = false;
      if (phase == 0) {
        const double x1 = quartz.at(k / r);
        if (std::isfinite(x1)) {
          eq = x1 - sp(0);
          sp += kq_ * eq;
          if (!blocks_) spread(k, smooth_quartz_.data(), eq);
        } else {
          gain = &k0_alone_;
          table = smooth_alone_.data();
          alone = true;
        }
      }
      const double e = y - sp(0);
      s = sp + *gain * e;
      slot = s(0);
      if (blocks_) {
        block_step(k, static_cast<std::size_t>(phase), e, eq, alone);
      } else {
        spread(k, table, e);
      }
    }
    s_ = s;
  }

  void take(std::int64_t first, std::span<double> out) const override {
    const auto r = static_cast<std::int64_t>(ratio_);
    std::int64_t phase = ((first % r) + r) % r;
    for (std::size_t i = 0; i < out.size(); ++i, phase = phase + 1 == r ? 0 : phase + 1) {
      const std::int64_t k = first + static_cast<std::int64_t>(i);
      out[i] = ring_[static_cast<std::size_t>(k) & mask_] *
               inv_gain_lag_[static_cast<std::size_t>(phase)];
    }
  }

  [[nodiscard]] std::int64_t lag() const override { return lag_; }
  [[nodiscard]] double smoother_gain(int j, std::int64_t i) const override {
    return smooth_piezo_.at(static_cast<std::size_t>(j) * static_cast<std::size_t>(lag_) +
                            static_cast<std::size_t>(lag_ - i));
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

 private:
  /// The periodic steady state for noise variances r2 (piezo) and r1 (quartz) from the prior
  /// `start` at phase 0: gains, the amplitude normalisation and (lag > 0) the smoother's tables.
  /// One period from phase 0: the quartz update (phase 0 only), the piezo update, the
  /// prediction to the next sample, iterated until the prior at phase 0 repeats: the periodic
  /// steady state, which the time-varying filter reaches from any start. Returns false (and
  /// keeps the gains in use) when it does not converge. Allocates nothing after construction.
  bool solve(double r2, double r1, const Mat& start_prior) {
    Mat pp = start_prior;
    bool done = false;
    double post_sum = 0.0;
    Vec kq = Vec::Zero(), k0_alone = Vec::Zero();
    std::vector<Vec>& k = k_new_;
    if (k.size() != k_.size()) k.assign(k_.size(), Vec::Zero());  // construction only
    for (long step = 0; step < kMaxSteps && !done; step += ratio_) {
      const Mat start = pp;
      post_sum = 0.0;
      for (int j = 0; j < ratio_; ++j) {
        if (j == 0) {
          k0_alone = pp.col(0) / (pp(0, 0) + r2);
          kq = pp.col(0) / (pp(0, 0) + r1);
          pp -= kq * pp.row(0);
        }
        const Vec kj = pp.col(0) / (pp(0, 0) + r2);
        k[static_cast<std::size_t>(j)] = kj;
        pp -= kj * pp.row(0);
        post_sum += pp(0, 0);
        const Mat next = f_ * pp * f_.transpose() + q_;
        pp = 0.5 * (next + next.transpose());
      }
      const double change = (pp - start).cwiseAbs().maxCoeff();
      done = pp.allFinite() && change <= 1e-13 * pp.cwiseAbs().maxCoeff();
    }
    if (!done) return false;
    k_.swap(k_new_);
    kq_ = kq;
    k0_alone_ = k0_alone;
    prior0_ = pp;
    model_error_var_ = post_sum / ratio_;
    // The model is mean-reverting (a stable low-pass driven by noise), so the estimate of an
    // in-band tone is shrunk a little towards 0 (-0.14 dB for a 200 Hz band at 1 kHz). An
    // amplitude must be right in the band it is configured for: divide by the filter's gain for
    // a constant measured by both sensors, per phase, found by running the periodic filter on it.
    Vec s = Vec::Zero();
    const auto ur = static_cast<std::size_t>(ratio_);
    std::fill(g_.begin(), g_.end(), 1.0);
    e_quartz_ = 0.0;
    for (int period = 0; period < 100000; ++period) {
      double change = 0.0;
      for (std::size_t j = 0; j < ur; ++j) {
        Vec sp = f_ * s;
        if (j == 0) {
          e_quartz_ = 1.0 - sp(0);
          sp += kq_ * e_quartz_;
        }
        e_piezo_[j] = 1.0 - sp(0);
        s = sp + k_[j] * e_piezo_[j];
        change = std::max(change, std::abs(s(0) - g_[j]));
        g_[j] = s(0);
      }
      if (change < 1e-15) break;
    }
    for (std::size_t j = 0; j < ur; ++j) inv_gain_[j] = 1.0 / g_[j];
    if (lag_ > 0) design_smoother(q_, r2, r1, ring_size_, g_, e_piezo_, e_quartz_);
    return true;
  }

  /// Adds innovation e of sample k, times its gain per lag (table, reversed: entry t is lag
  /// L - t), to the estimates of samples k - L .. k - 1 after the last reset.
  void spread(std::int64_t k, const double* table, double e) {
    const std::int64_t n = std::min(taps_, k - valid_from_);
    const double* g = table + (lag_ - n);
    std::int64_t from = k - n;
    while (from < k) {
      const std::size_t slot = static_cast<std::size_t>(from) & mask_;
      const auto run = static_cast<std::int64_t>(
          std::min(static_cast<std::size_t>(k - from), ring_.size() - slot));
      double* dst = ring_.data() + slot;
      for (std::int64_t t = 0; t < run; ++t) dst[t] += g[t] * e;
      g += run;
      from += run;
    }
  }

  /// The fixed-lag smoother's gains: an innovation at sample k adds, to the estimate of sample
  /// m = k - i, c(0) / S times it, c being the covariance of m's current estimation error with
  /// the current prior error of the state (the off-diagonal block of the augmented-state
  /// filter). c starts as the prior's row 0 at m and follows c <- c (I - K e0') per update and
  /// c <- c F' per step. Periodic, so one table per phase (and one for the quartz update, one
  /// for a phase-0 piezo update without its quartz sample).
  void design_smoother(const Mat& q, double r2, double r1, std::size_t ring,
                       const std::vector<double>& g, const std::vector<double>& e_piezo,
                       double e_quartz) {
    if (ring <= static_cast<std::size_t>(lag_) || (ring & (ring - 1)) != 0) {
      bad("the fixed-lag denoiser needs a power-of-two ring longer than the lag");
    }
    if (ring_.size() != ring) ring_.assign(ring, kNaN);  // construction; a retune keeps it
    mask_ = ring - 1;
    const auto ur = static_cast<std::size_t>(ratio_);
    const auto l = static_cast<std::size_t>(lag_);
    std::vector<Mat>& prior = prior_;
    if (prior.size() != ur) prior.assign(ur, Mat::Zero());
    Mat pp = prior0_;
    for (std::size_t j = 0; j < ur; ++j) {
      prior[j] = pp;
      if (j == 0) pp -= kq_ * pp.row(0);
      pp -= k_[j] * pp.row(0);
      const Mat next = f_ * pp * f_.transpose() + q;
      pp = 0.5 * (next + next.transpose());
    }
    smooth_piezo_.assign(ur * l, 0.0);
    smooth_quartz_.assign(l, 0.0);
    smooth_alone_.assign(l, 0.0);
    using Row = Eigen::Matrix<double, 1, N>;
    double var_sum = 0.0;
    // Block form (lag >= ratio): per phase, row 0 of the posterior (R) and D Phi^t, the
    // covariance row after the end of the sample's quartz period and t more periods.
    blocks_ = lag_ >= ratio_;
    const std::size_t nk = (l + ur - 1) / ur + 2;  // periods an output's window can span
    const std::size_t last = blocks_ ? std::max(l, ur - 1 + (nk - 1) * ur) : l;
    if (blocks_) {
      post_row_.assign(ur, Vec::Zero());
      end_rows_.assign(ur * nk, Vec::Zero());
      if (beta_.size() != nk + 1) beta_.assign(nk + 1, Vec::Zero());  // a retune keeps it
      if (innov_.size() != ring) innov_.assign(ring, 0.0);
      n_k_ = nk;
    }
    // Per phase, what the recursion below needs of the prior: the innovation variances and the
    // gains' directions. Only column 0 of a prior enters (the output is state 0), so these are
    // computed once per phase instead of a covariance copy and update per (phase, lag) step,
    // with the same arithmetic; with the product below about 3x faster in all (retune cost
    // in docs/fusion.md).
    std::vector<PhaseGain>& pg = phase_gain_;
    if (pg.size() != ur) pg.assign(ur, PhaseGain{});  // construction; a retune keeps it
    for (std::size_t j = 0; j < ur; ++j) {
      Vec col = prior[j].col(0);
      if (j == 0) {
        pg[j].sq = col(0) + r1;
        pg[j].kq = col / pg[j].sq;
        pg[j].s_alone = col(0) + r2;
        const double c00 = col(0);
        col -= pg[j].kq * c00;  // column 0 of pk -= kq pk.row(0): the post-quartz prior
      }
      pg[j].sp = col(0) + r2;
      pg[j].kp = col / pg[j].sp;
    }
    const Mat ft = f_.transpose();
    for (std::size_t pm = 0; pm < ur; ++pm) {
      Row c = prior[pm].row(0);
      var_sum += prior[pm](0, 0);  // each innovation takes c(0)^2 / S off it
      for (std::size_t i = 0; i <= last; ++i) {
        const bool in_lag = i <= l;
        const std::size_t pj = (pm + i) % ur;
        const PhaseGain& g_j = pg[pj];
        if (pj == 0) {
          if (i > 0 && in_lag) {
            smooth_alone_[l - i] = c(0) / g_j.s_alone;
            smooth_quartz_[l - i] = c(0) / g_j.sq;
          }
          const double c0 = c(0);
          if (in_lag) var_sum -= c0 * c0 / g_j.sq;
          c -= c0 * g_j.kq.transpose();
        }
        const double sp = g_j.sp;
        if (i > 0 && in_lag) smooth_piezo_[pj * l + (l - i)] = c(0) / sp;
        const double c0 = c(0);
        if (in_lag) var_sum -= c0 * c0 / sp;
        c -= c0 * g_j.kp.transpose();
        if (blocks_) {
          if (i == 0) post_row_[pm] = c.transpose();
          if ((i + pm + 1) % ur == 0) end_rows_[pm * nk + (i + pm + 1) / ur - 1] = c.transpose();
        }
        // Coefficient-wise: Eigen would otherwise run this 1 x N by N x N product through its
        // general GEMV kernel, 40 % of a retune (perf); equal to rounding.
        const Row next = c.lazyProduct(ft);
        c = next;
      }
    }
    model_error_var_lag_ = var_sum / static_cast<double>(ur);
    if (blocks_) design_blocks(prior, r1, r2);
    // The gains decay with the closed loop's time constant: lags whose gains are all below
    // 1e-12 of the largest change the output by less than that (in units of an innovation), so
    // they are not applied; the lag (publish delay) stays what was configured.
    double largest = 0.0;
    for (double v : smooth_piezo_) largest = std::max(largest, std::abs(v));
    for (double v : smooth_quartz_) largest = std::max(largest, std::abs(v));
    taps_ = 0;
    for (std::size_t t = 0; t < l; ++t) {  // entry t is lag l - t: the first big one sets it
      bool big = std::abs(smooth_quartz_[t]) > 1e-12 * largest ||
                 std::abs(smooth_alone_[t]) > 1e-12 * largest;
      for (std::size_t j = 0; j < ur && !big; ++j) {
        big = std::abs(smooth_piezo_[j * l + t]) > 1e-12 * largest;
      }
      if (big) {
        taps_ = static_cast<std::int64_t>(l - t);
        break;
      }
    }
    // The smoothed estimate of a constant seen by both sensors, per phase: the filter's own
    // plus each later innovation's share (the innovations of a constant are periodic too).
    inv_gain_lag_.clear();
    for (std::size_t pm = 0; pm < ur; ++pm) {
      double gs = g[pm];
      for (std::size_t i = 1; i <= l; ++i) {
        const std::size_t pj = (pm + i) % ur;
        gs += smooth_piezo_[pj * l + (l - i)] * e_piezo[pj];
        if (pj == 0) gs += smooth_quartz_[l - i] * e_quartz;
      }
      inv_gain_lag_.push_back(1.0 / gs);
    }
  }

  /// The block form's propagation: per phase the transition of the error-covariance row over one
  /// sample, T = F' (I - e0 Kq')(I - e0 K'), as a left factor on the adjoint vector; the
  /// innovation directions a (piezo; at phase 0 after the quartz, or alone) and bq (quartz);
  /// and their prefix products from the period's start, P a (for the forward accumulator).
  void design_blocks(const std::vector<Mat>& prior, double r1, double r2) {
    const auto ur = static_cast<std::size_t>(ratio_);
    const Mat ft = f_.transpose();
    const Vec e0 = Vec::Unit(0);
    trans_.assign(ur, Mat::Identity());
    dir_.assign(ur, Vec::Zero());
    prefix_dir_.assign(ur, Vec::Zero());
    Mat prefix = Mat::Identity();
    for (std::size_t j = 0; j < ur; ++j) {
      Mat m = Mat::Identity();
      double sp = prior[j](0, 0) + r2;
      if (j == 0) {
        m = Mat::Identity() - e0 * kq_.transpose();
        sp = prior[j](0, 0) - kq_(0) * prior[j](0, 0) + r2;
        dir_q_ = ft * e0 / (prior[j](0, 0) + r1);
        dir_alone_ = ft * e0 / (prior[j](0, 0) + r2);
      }
      dir_[j] = ft * m * e0 / sp;
      trans_[j] = ft * m * (Mat::Identity() - e0 * k_[j].transpose());
      prefix_dir_[j] = prefix * dir_[j];
      prefix = prefix * trans_[j];
    }
  }

  /// Block form, per sample k after the filter step (innovations ep, eq; `alone`: phase 0
  /// without its quartz sample): closes the previous quartz period when k starts a new one,
  /// accumulates, and completes the estimate of sample k - L.
  void block_step(std::int64_t k, std::size_t phase, double ep, double eq, bool alone) {
    const auto r = static_cast<std::int64_t>(ratio_);
    const std::int64_t blk = k >= 0 ? k / r : -((-k + r - 1) / r);
    if (blk != block_) {
      close_block();
      block_ = blk;
      acc_.setZero();
    }
    innov_[static_cast<std::size_t>(k) & mask_] = ep;
    if (phase == 0) {
      acc_ += ep * (alone ? dir_alone_ : prefix_dir_[0]) + eq * dir_q_;
    } else {
      acc_ += ep * prefix_dir_[phase];
    }
    const std::int64_t m = k - lag_;
    if (m < valid_from_) return;
    const std::int64_t bm = m >= 0 ? m / r : -((-m + r - 1) / r);
    const auto pm = static_cast<std::size_t>(m - bm * r);
    const auto kappa = static_cast<std::size_t>(blk - bm);
    const Vec* rows = end_rows_.data() + pm * n_k_;
    double corr = rows[kappa - 1].dot(acc_);
    for (std::size_t t = 0; t + 1 < kappa; ++t) {
      corr += rows[t].dot(
          beta_[static_cast<std::size_t>(bm + 1 + static_cast<std::int64_t>(t)) % beta_.size()]);
    }
    ring_[static_cast<std::size_t>(m) & mask_] += corr;
  }

  /// Ends quartz period block_: keeps its sum (acc_) and adds to each of its samples (after the
  /// last reset) the share of the innovations after it within the period (a backward recursion).
  void close_block() {
    const auto r = static_cast<std::int64_t>(ratio_);
    beta_[static_cast<std::size_t>(block_) % beta_.size()] = acc_;
    Vec lambda = Vec::Zero();
    const std::int64_t first = block_ * r;
    for (std::int64_t m = first + r - 2; m >= std::max(first, valid_from_); --m) {
      const auto pj = static_cast<std::size_t>(m + 1 - first);
      lambda = dir_[pj] * innov_[static_cast<std::size_t>(m + 1) & mask_] + trans_[pj] * lambda;
      ring_[static_cast<std::size_t>(m) & mask_] +=
          post_row_[static_cast<std::size_t>(m - first)].dot(lambda);
    }
  }

 public:
  [[nodiscard]] Eigen::MatrixXd prior_at_phase0() const override { return prior0_; }
  [[nodiscard]] Eigen::VectorXd piezo_gain(int j) const override {
    return k_.at(static_cast<std::size_t>(j));
  }
  [[nodiscard]] Eigen::VectorXd quartz_gain() const override { return kq_; }
  [[nodiscard]] double model_error_var() const override {
    return lag_ > 0 ? model_error_var_lag_ : model_error_var_;
  }

 private:
  Mat f_, q_;
  int ratio_;
  std::vector<Vec> k_;      ///< piezo gain per phase (phase 0: after the quartz update)
  std::vector<Vec> k_new_;  ///< solve()'s work: the gains being computed
  // solve()'s work and results: per phase the filter's gain for a constant and its piezo
  // innovation, the quartz innovation; 1 / that gain per phase.
  std::vector<double> g_, e_piezo_;
  double e_quartz_ = 0.0;
  std::vector<double> inv_gain_;
  std::vector<Mat> prior_;  ///< lag > 0: the periodic prior per phase (smoother design)
  /// lag > 0: per phase, the innovation variances (piezo sp; phase 0: quartz sq and piezo
  /// without it s_alone) and gains (piezo kp; phase 0: quartz kq) of the smoother's design.
  struct PhaseGain {
    double sp = 0.0, sq = 0.0, s_alone = 0.0;
    Vec kp = Vec::Zero(), kq = Vec::Zero();
  };
  std::vector<PhaseGain> phase_gain_;
  Vec kq_ = Vec::Zero(), k0_alone_ = Vec::Zero();
  Mat prior0_;
  double model_error_var_ = 0.0;
  Vec s_ = Vec::Zero();
  bool primed_ = false;
  // Fixed-lag mode (lag_ > 0): the estimates ring, indexed by k & mask_, and the gain tables
  // (piezo: ratio rows of lag_ entries; reversed, entry t for lag lag_ - t).
  std::int64_t lag_ = 0;
  std::size_t ring_size_ = 0;
  std::vector<double> ring_;
  std::size_t mask_ = 0;
  std::int64_t valid_from_ = 0;  ///< first sample since the last reset
  std::int64_t taps_ = 0;        ///< lags whose gains matter (<= lag_)
  double model_error_var_lag_ = 0.0;
  // The block form (lag >= ratio; docs/fusion.md "Fixed lag"): per-phase rows and propagation,
  // the running quartz period's accumulator, the sums of the last periods, the innovations.
  bool blocks_ = false;
  std::size_t n_k_ = 0;
  std::vector<Vec> post_row_, end_rows_, beta_, dir_, prefix_dir_;
  std::vector<Mat> trans_;
  Vec dir_q_ = Vec::Zero(), dir_alone_ = Vec::Zero(), acc_ = Vec::Zero();
  std::vector<double> innov_;
  std::int64_t block_ = 0;
  std::vector<double> smooth_piezo_, smooth_quartz_, smooth_alone_, inv_gain_lag_;
};

/// The signal model: white noise through an analog Chebyshev type-I low-pass of order N and
/// ripple `ripple_db` with its passband edge at the band edge (a band with a sharp edge, which
/// the LP line model of stage 2 is not; 0 dB ripple is the Butterworth), in phase-variable
/// states x_k = s^(k) / wc^k, discretised exactly at fs2 (Van Loan), its intensity scaled so
/// the stationary RMS is signal_rms.
template <int N>
void band_model(double band_hz, double rms, double fs2, double ripple_db,
                Eigen::Matrix<double, N, N>& f, Eigen::Matrix<double, N, N>& q) {
  using Mat = Eigen::Matrix<double, N, N>;
  // Denominator: prod (s - p_k). Butterworth poles on the left unit circle; Chebyshev poles
  // are theirs with the real part scaled by sinh(mu) and the imaginary part by cosh(mu),
  // mu = asinh(1 / eps) / N, eps^2 = 10^(ripple / 10) - 1.
  const double eps = std::sqrt(std::pow(10.0, ripple_db / 10.0) - 1.0);
  const double mu = ripple_db > 0.0 ? std::asinh(1.0 / eps) / N : 0.0;
  std::array<std::complex<double>, N + 1> poly{};
  poly[0] = 1.0;
  for (int k = 0; k < N; ++k) {
    std::complex<double> pk = std::polar(1.0, std::numbers::pi * (2.0 * k + N + 1) / (2.0 * N));
    if (ripple_db > 0.0) pk = {std::sinh(mu) * pk.real(), std::cosh(mu) * pk.imag()};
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
// Order 8: on paper-sec4 Butterworth orders 4 / 6 / 8 / 10 / 12 gave RMSE 0.0139 / 0.0119 / 0.0112
// / 0.0111 / 0.0109 at 10 Hz (the closer the model is to the flat band, the better); 8 states
// keep a sample under 100 flops. A Chebyshev edge is sharper at the same order: ripple 0 / 0.1 /
// 0.5 / 1 / 2 dB gave 0.0114 / 0.0109 / 0.0108 / 0.0108 / 0.0109 causal and 0.0414 / 0.0398 /
// 0.0392 / 0.0391 / 0.0391 in the 100 Hz band (lagged 0.0136 / 0.0116 / 0.0110 / 0.0107 /
// 0.0105), with the in-band gain of a 1 kHz band at 25.6 kHz no worse (docs/fusion.md).
constexpr int kOrder = 8;
constexpr double kRippleDb = 1.0;
}  // namespace

SignalModel joint_signal_model(const DenoiseParams& d, double fs2_hz) {
  Eigen::Matrix<double, kOrder, kOrder> f, q;
  band_model<kOrder>(d.signal_bandwidth_hz, d.signal_rms, fs2_hz, kRippleDb, f, q);
  return {f, q};
}

SignalModel band_signal_model(int order, double ripple_db, double band_hz, double rms,
                              double fs2_hz) {
  const auto make = [&]<int N>() {
    Eigen::Matrix<double, N, N> f, q;
    band_model<N>(band_hz, rms, fs2_hz, ripple_db, f, q);
    return SignalModel{f, q};
  };
  switch (order) {
    case 8:
      return make.template operator()<8>();
    case 12:
      return make.template operator()<12>();
    case 16:
      return make.template operator()<16>();
    default:
      bad("band_signal_model: order 8, 12 or 16");
  }
}

std::unique_ptr<QuartzAidedDenoiser> make_quartz_aided(const ChannelParams& p, double var1,
                                                       std::int64_t lag, std::size_t ring) {
  const DenoiseParams& d = p.denoise;
  (void)make_stage2(d, p.fs2_hz);  // the same parameter checks as the piezo-only design
  if (!(var1 > 0.0)) {
    bad("the quartz-aided denoiser needs a quartz noise variance: drift.observation_var must "
        "exceed denoise.measurement_var (sigma1^2 = their difference)");
  }
  Eigen::Matrix<double, kOrder, kOrder> f, q;
  band_model<kOrder>(d.signal_bandwidth_hz, d.signal_rms, p.fs2_hz, kRippleDb, f, q);
  return std::make_unique<QuartzAided<kOrder>>(f, q, d.measurement_var, var1, p.ratio, lag, ring);
}

std::unique_ptr<QuartzAidedDenoiser> make_quartz_aided_model(const SignalModel& m, double r2,
                                                             double r1, int ratio, std::int64_t lag,
                                                             std::size_t ring) {
  switch (m.f.rows()) {
    case 8:
      return std::make_unique<QuartzAided<8>>(m.f, m.q, r2, r1, ratio, lag, ring);
    case 12:
      return std::make_unique<QuartzAided<12>>(m.f, m.q, r2, r1, ratio, lag, ring);
    case 16:
      return std::make_unique<QuartzAided<16>>(m.f, m.q, r2, r1, ratio, lag, ring);
    default:
      bad("the quartz-aided denoiser's model has 8, 12 or 16 states");
  }
}

}  // namespace vibfuse::fusion::detail
