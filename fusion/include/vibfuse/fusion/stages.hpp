#pragma once
// The two stages behind Channel, exposed so that tests and benchmarks can inspect their state
// (covariance, gain) and run them alone. The daemon uses Channel only.

#include <array>
#include <cstdint>
#include <limits>
#include <memory>
#include <span>

#include <Eigen/Core>

#include "vibfuse/fusion/channel.hpp"
#include "vibfuse/fusion/sos.hpp"

namespace vibfuse::fusion {

/// Stage 1: estimates the piezo drift from the low-rate differences and subtracts it from the
/// high-rate samples. Not thread-safe: one owner thread. No allocation after construction.
class Stage1 {
 public:
  virtual ~Stage1() = default;
  /// One observation dx = x2(r*k1) - x1(k1), unit. Returns false, state untouched, if dx is not
  /// finite or k1 does not advance (k1 <= the previous update's k1).
  virtual bool update(std::int64_t k1, double dx) = 0;
  /// out[i] = x2[i] - drift(first_k2 + i), with the latest estimate (causal). out may alias x2.
  virtual void correct(std::int64_t first_k2, std::span<const double> x2,
                       std::span<double> out) const = 0;
  /// Drift estimate at high-rate index k2, unit.
  [[nodiscard]] virtual double drift_at(std::int64_t k2) const = 0;
  /// Time derivative of the drift estimate at high-rate index k2, unit/s.
  [[nodiscard]] virtual double drift_rate_at(std::int64_t k2) const = 0;
  /// Innovation of the latest accepted update (dx minus its prediction), unit.
  [[nodiscard]] virtual double last_innovation() const = 0;
  /// Predicted variance of that innovation, h P h' + R, unit^2 (NaN for designs without a
  /// covariance). The joint estimator weighs the innovation's noise share with it.
  [[nodiscard]] virtual double last_innovation_var() const {
    return std::numeric_limits<double>::quiet_NaN();
  }
  /// Replaces the observation noise variance R, unit^2, from the next update on (designs
  /// without one ignore it). Allocation-free.
  virtual void set_observation_var(double /*r*/) {}
  /// State covariance (diagnostics; allocates; empty for stages without one).
  [[nodiscard]] virtual Eigen::MatrixXd covariance() const { return {}; }
  /// State vector (diagnostics; allocates). faithful: [c_q .. c_1]; local_poly: [a_0 .. a_q]
  /// in normalised local time; complementary: [drift].
  [[nodiscard]] virtual Eigen::VectorXd state() const { return {}; }
};

/// Stage 2: denoises the drift-corrected high-rate stream. Not thread-safe: one owner thread.
/// No allocation after construction.
class Stage2 {
 public:
  virtual ~Stage2() = default;
  /// Filters `data` in place. A non-finite sample becomes NaN and leaves the state untouched.
  /// Returns the number of such rejected samples.
  virtual std::size_t run(std::span<double> data) = 0;
  /// Forgets the history (the next sample restarts the filter).
  virtual void reset() = 0;
  /// Current (or steady-state) error covariance, unit^2 (diagnostics; allocates).
  [[nodiscard]] virtual Eigen::MatrixXd covariance() const { return {}; }
  /// Current (or steady-state) Kalman gain, first column (diagnostics; allocates).
  [[nodiscard]] virtual Eigen::VectorXd gain() const { return {}; }
};

/// Validates `p` and builds the stage-1 design it names; fs1_hz = low rate, ratio = fs2/fs1.
/// Throws std::invalid_argument naming the offending parameter.
std::unique_ptr<Stage1> make_stage1(const DriftParams& p, double fs1_hz, int ratio);

/// Validates `p` and builds the stage-2 design it names for the high rate fs2_hz.
/// Throws std::invalid_argument naming the offending parameter.
std::unique_ptr<Stage2> make_stage2(const DenoiseParams& p, double fs2_hz);

/// Eq. 13: linear-prediction coefficients c_1..c_p (c_1 weights the newest sample), p in 1..8.
std::array<double, 8> lp_coefficients(int p);

/// Prediction-error variance of the order-p predictor of eq. 13 for a signal of flat power
/// spectral density on [0, bandwidth_hz] with the given RMS, sampled at fs_hz; unit^2.
/// This is the process variance Q of the steady-state stage 2 (docs/fusion.md).
double lp_prediction_error_var(int p, double bandwidth_hz, double rms, double fs_hz);

/// The stage-2 process variance Q actually used by the production designs, unit^2: the Q whose
/// steady-state filter minimises the expected output error for a flat-spectrum signal of the given
/// RMS on [0, bandwidth_hz] in white measurement noise of variance measurement_var, among the
/// filters whose gain stays within +-0.5 dB on that band (docs/fusion.md). Throws when none does.
double design_process_var(int p, double bandwidth_hz, double rms, double measurement_var,
                          double fs_hz);

/// Digital Butterworth low-pass of even `order` (2..8) with -3 dB at cutoff_hz, by the bilinear
/// transform with prewarping, as order/2 sections each of unit DC gain. Throws on bad arguments.
std::array<Biquad, 4> butterworth_lowpass(int order, double cutoff_hz, double fs_hz);

}  // namespace vibfuse::fusion
