#pragma once
// The joint estimator behind FusionMethod::joint (docs/fusion.md, "Joint fusion"). Private to
// fusion/: Channel owns one and forwards its calls to it.
//
// Model, per high-rate sample k2: piezo u = v + d + n2 (n2 white, variance s2); per low-rate
// sample k1: quartz x1 = (Hq v)(r k1) + n1 (n1 white, variance s1), Hq the quartz's own response.
// The observation o(k1) = (c * Hq u)(r k1) - Q(x1)(k1) cancels the vibration v and leaves
// d + (c * Hq n2)(r k1) - Q(n1), where c is a point sample (a modelled quartz roll-off) or the
// window mean over one low-rate period (a flat quartz) and Q the matching quartz filter. The
// local-polynomial drift model (stage1.cpp) takes o with R = Var((c * Hq n2) - Q(n1)); its
// innovation e, of predicted variance S, then also carries the piezo noise it was made of:
// E[n2(r k1 + j) | e] = s2 kappa(j) e / S with kappa(j) = sum_i c_i hq(i - j). With a lag of L
// samples those estimates are subtracted from the samples still in the lag line, so below the
// quartz corner the output noise is the combination of both sensors' noise instead of the
// piezo's. Innovations are white, so their contributions add (an innovation-form fixed-lag
// smoother of the noise; the drift's share of each innovation is its gain, negligible once the
// drift has converged, docs/fusion.md).

#include <cstdint>
#include <limits>
#include <memory>
#include <span>
#include <vector>

#include "low_rate_pairs.hpp"
#include "vibfuse/fusion/channel.hpp"
#include "vibfuse/fusion/quartz_aided.hpp"
#include "vibfuse/fusion/sos.hpp"
#include "vibfuse/fusion/stages.hpp"

namespace vibfuse::fusion::detail {

/// Records an accepted stage-1 update in `stats` (innovation RMS window, latest drift).
void record_update(ChannelStats& stats, const Stage1& s1, std::int64_t k1, double dx, int ratio);

/// The observation geometry and noise kernel of the joint estimator, computed once from the
/// parameters. Plain data, exposed for tests.
struct JointDesign {
  bool point = true;        ///< point sample of Hq u (a modelled quartz roll-off) or window
  std::int64_t half = 0;    ///< window: half-width h, high-rate samples
  double quartz_tap = 0.0;  ///< window: a of the quartz filter [a, 1 - 2a, a]
  std::int64_t t_rel = 0;   ///< the observation of k1 is complete at sample r k1 + t_rel
  /// Samples the quartz model needs after a (re)start before its output is trusted: its
  /// impulse response length (the start assumes a constant past, which a vibration is not).
  std::int64_t settle = 0;
  std::int64_t j_first = 0;  ///< first offset j (from r k1) the lag lets an innovation correct
  /// s2 kappa(j) for j = j_first .. j_first + size - 1, unit^2; empty when nothing is reachable
  std::vector<double> noise_gain;
  double var_piezo = 0.0;   ///< piezo share of R, unit^2
  double var_quartz = 0.0;  ///< quartz share of R, unit^2
  // The observation noise's covariance at lags 0 and 1 (low-rate samples) per unit of each
  // sensor's variance: lag 0 sum kappa^2 and sum q^2, lag 1 sum kappa(j) kappa(j + r) and
  // sum q_m q_(m+1). Two equations that give both variances from the innovations.
  double piezo_lag0 = 0.0, piezo_lag1 = 0.0, quartz_lag0 = 0.0, quartz_lag1 = 0.0;
  [[nodiscard]] double observation_var() const { return var_piezo + var_quartz; }
};

/// Validates the joint parameters of `p` and designs its observation; throws
/// std::invalid_argument naming the key.
[[nodiscard]] JointDesign design_joint(const ChannelParams& p, std::int64_t lag_samples);

/// The quartz-response model of `p` (drift.quartz_corner_hz, quartz_order) as a cascade at
/// fs2; empty for a flat quartz. Throws std::invalid_argument naming the key.
[[nodiscard]] SosCascade quartz_model(const ChannelParams& p);

/// The lag of `p` in whole high-rate samples; throws std::invalid_argument naming lag_s.
[[nodiscard]] std::int64_t lag_samples(const ChannelParams& p);

/// One channel's joint estimator: pairs quartz and piezo by index, estimates the drift and the
/// piezo's low-band noise from their difference, and emits corrected samples `lag` samples
/// after they arrived. Not thread-safe: one owner thread. No allocation after construction.
class Joint {
 public:
  explicit Joint(const ChannelParams& p);

  /// Quartz sample k1 (k1 must advance; a non-finite or repeated one is rejected and counted).
  void update_low(std::int64_t k1, double x1);
  /// Ingests x2 (indices first_k2 ..) and writes the drift- and noise-corrected samples of
  /// indices first_k2 - lag .. into out (same size; may alias x2).
  void process(std::int64_t first_k2, std::span<const double> x2, std::span<double> out);

  [[nodiscard]] std::int64_t lag() const { return lag_; }
  [[nodiscard]] const Stage1& drift() const { return *drift_; }
  [[nodiscard]] ChannelStats& stats() { return stats_; }
  [[nodiscard]] const ChannelStats& stats() const { return stats_; }
  [[nodiscard]] const JointDesign& design() const { return d_; }
  /// True when the joint estimator runs the band-limited denoiser itself (quartz-aided, for a
  /// flat quartz and a configured band): the channel's stage 2 then passes through.
  [[nodiscard]] bool denoises() const { return denoiser_ != nullptr; }
  /// True when that denoiser is the fixed-lag smoother (a lag > 0): it then keeps the lag line.
  [[nodiscard]] bool smooths() const { return denoiser_ != nullptr && lag_ > 0; }
  /// Restarts the band-limited denoiser (after a gap its history is stale).
  void reset_denoiser() {
    if (denoiser_) denoiser_->reset();
  }

 private:
  [[nodiscard]] std::unique_ptr<Stage1> make_drift() const;
  void restart(std::int64_t first_k2);
  void jump(std::int64_t first_k2);
  void mark_missing(std::int64_t from, std::int64_t to);
  void ingest(std::int64_t k0, const double* x, std::int64_t n);
  void observation_point(std::int64_t k, double y);
  void observe_ready();
  void apply(std::int64_t k1, double o);
  void estimate_noise(std::int64_t k1);
  void emit_until(std::int64_t end);
  void smooth(std::int64_t k0, std::int64_t n);
  void adopt_noise(double v2, double v1);

  ChannelParams params_;
  JointDesign d_;
  std::unique_ptr<Stage1> drift_;
  std::unique_ptr<QuartzAidedDenoiser> denoiser_;  ///< null unless denoises()
  ChannelStats stats_;
  std::int64_t r_ = 1;
  std::int64_t lag_ = 0;
  SosCascade hq_;  ///< the quartz-response model; empty for a flat quartz
  bool hq_primed_ = false;

  // High-rate rings, indexed by k2 & mask_: raw piezo, its Hq-filtered copy, noise corrections.
  std::size_t mask_ = 0;
  std::vector<double> raw_, filt_, acc_;
  bool have_high_ = false;
  std::int64_t next_k2_ = 0;     ///< index the next input sample must have to continue
  std::int64_t valid_from_ = 0;  ///< first index of the current gap-free run
  std::int64_t next_emit_ = 0;   ///< index of the next output sample
  std::int64_t phase_ = 0;       ///< samples until the next observation point (r k1 + t_obs)
  std::int64_t pushed_ = 0;      ///< smooths(): next index to feed the fixed-lag denoiser
  std::vector<double> scratch_;  ///< smooths(): one piece, drift-corrected
  // Output span of the running process() call (emission writes to it), else empty.
  std::span<double> out_;
  std::int64_t out_first_ = 0;

  // Noise estimation: sums over the running window of innovations.
  std::int64_t noise_window_ = 0;  ///< updates per window; 0 = off
  std::int64_t noise_n_ = 0, noise_n1_ = 0;
  double noise_s0_ = 0.0, noise_s1_ = 0.0, noise_hph_ = 0.0;
  double prev_innov_ = 0.0;
  double var2_ = 0.0, var1_ = 0.0;  ///< the piezo / quartz noise variances in use, unit^2
  std::int64_t prev_k1_ = std::numeric_limits<std::int64_t>::min();

  // The quartz samples and the piezo's observations by k1, and their pairing (gaps, late data).
  LowRatePairs low_;
};

}  // namespace vibfuse::fusion::detail
