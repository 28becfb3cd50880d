#pragma once
// The joint method's band-limited denoiser (docs/fusion.md, "Joint fusion: a band-limited
// signal"): a model of the vibration as white noise through an 8th-order Chebyshev type-I
// low-pass (1 dB ripple) with its passband edge at the configured band, measured by the
// drift-corrected piezo every sample and by the quartz every r-th sample, with periodic
// steady-state gains (period r) computed at construction, and again by retune() when noise: auto
// adopts new levels, by iterating the Riccati recursion over one period until it repeats, and
// with a lag L > 0 a fixed-lag smoother of the same model (its steady-state gains per phase and
// lag, recomputed with them). Public for tests and benchmarks, like
// stages.hpp; the daemon uses Channel only.

#include <cstdint>
#include <memory>
#include <span>

#include <Eigen/Core>

#include "vibfuse/fusion/channel.hpp"

namespace vibfuse::fusion::detail {

/// Read access to the joint estimator's quartz ring: the sample of k1, or NaN when it has not
/// arrived (or was lost). Plain view; valid while its Joint lives.
struct QuartzView {
  const double* value = nullptr;
  const std::int64_t* tag = nullptr;
  std::size_t mask = 0;
  [[nodiscard]] double at(std::int64_t k1) const;
};

/// Filters the drift-corrected samples in place using the quartz where it was sampled. Not
/// thread-safe: one owner. No allocation after construction.
class QuartzAidedDenoiser {
 public:
  virtual ~QuartzAidedDenoiser() = default;
  /// Filters data (indices first ..) in place; a non-finite sample stays NaN and leaves the
  /// state untouched. Returns the number of non-finite samples.
  virtual std::size_t run(std::int64_t first, std::span<double> data, const QuartzView& q) = 0;
  /// Fixed-lag mode (lag() > 0): ingests drift-corrected samples of indices first .. (a
  /// non-finite one comes out NaN and leaves the state untouched) and adds each innovation's
  /// share to the estimates of the L samples before it, kept in the denoiser's ring.
  virtual void push(std::int64_t first, std::span<const double> in, const QuartzView& q) = 0;
  /// Fixed-lag mode: the current estimates of samples first .. (final once L newer samples were
  /// pushed; the caller reads a sample at most ring() - L samples after it was pushed).
  virtual void take(std::int64_t first, std::span<double> out) const = 0;
  [[nodiscard]] virtual std::int64_t lag() const = 0;
  /// Smoother gain of sample k - i for the piezo innovation of sample k at phase j, i = 1..L
  /// (diagnostics and tests).
  [[nodiscard]] virtual double smoother_gain(int j, std::int64_t i) const = 0;
  /// Recomputes the periodic steady-state gains (and the smoother's tables) for new noise
  /// variances, piezo r2 and quartz r1, unit^2 (`noise: auto`). Runs the periodic Riccati
  /// iteration from the prior in use: a window-boundary job (cost in docs/fusion.md), no
  /// allocation. Returns false, keeping the gains in use, on a bad value or no convergence.
  virtual bool retune(double r2, double r1) = 0;
  /// Forgets the history (after a gap); estimates already in the ring stay readable.
  virtual void reset() = 0;
  /// The periodic steady-state prior covariance at phase 0 (diagnostics; allocates).
  [[nodiscard]] virtual Eigen::MatrixXd prior_at_phase0() const = 0;
  /// Gains of phase j: piezo gain, and for j = 0 the quartz gain (diagnostics; allocates).
  [[nodiscard]] virtual Eigen::VectorXd piezo_gain(int j) const = 0;
  [[nodiscard]] virtual Eigen::VectorXd quartz_gain() const = 0;
  /// The mean over one period of the posterior error variance of the output, unit^2: the
  /// estimator's own error if the signal were exactly its model (a bound for that model at its
  /// lag, reported by `vibfuse-bench paper` as bound_causal_model and bound_lag_model).
  [[nodiscard]] virtual double model_error_var() const = 0;
};

/// The signal model it runs on: x(k+1) = F x(k) + w, w ~ N(0, Q), the vibration is x(0):
/// white noise through an 8th-order analog Chebyshev type-I low-pass (1 dB ripple) with its
/// passband edge at p.signal_bandwidth_hz, in
/// phase-variable states, discretised exactly at fs2_hz, scaled to RMS p.signal_rms.
struct SignalModel {
  Eigen::MatrixXd f, q;
};
[[nodiscard]] SignalModel joint_signal_model(const DenoiseParams& p, double fs2_hz);
/// The same family at another order (8, 12 or 16) and ripple (0 dB: Butterworth), for the
/// bench's reference rows (a flat band is the limit of Butterworth as the order grows).
[[nodiscard]] SignalModel band_signal_model(int order, double ripple_db, double band_hz, double rms,
                                            double fs2_hz);

/// Builds it for p.denoise (steady_state, a band > 0; signal_rms sets the model's RMS,
/// measurement_var the piezo's noise) and quartz noise variance var1, with a fixed lag of `lag`
/// samples (0: causal, run() only) and, for lag > 0, a ring of `ring` samples (a power of two
/// > lag); throws std::invalid_argument as make_stage2 does.
std::unique_ptr<QuartzAidedDenoiser> make_quartz_aided(const ChannelParams& p, double var1,
                                                       std::int64_t lag = 0, std::size_t ring = 0);

/// The same denoiser over a given model (8, 12 or 16 states), piezo noise variance r2, quartz r1.
std::unique_ptr<QuartzAidedDenoiser> make_quartz_aided_model(const SignalModel& m, double r2,
                                                             double r1, int ratio,
                                                             std::int64_t lag = 0,
                                                             std::size_t ring = 0);

}  // namespace vibfuse::fusion::detail
