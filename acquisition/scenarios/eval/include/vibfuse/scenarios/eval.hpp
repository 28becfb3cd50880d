#pragma once
// Evaluation of fusion methods on scenarios: runs a method over a generated record and computes
// the figures of docs/figures.md (RMSE, noise improvement, latency, low-band figures, drift
// coefficients) and sine-fit frequency responses. Used by `vibfuse-bench paper|response` and the
// tests. Offline tooling: allocates freely; nothing here is on the daemon's path.

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "vibfuse/fusion/channel.hpp"
#include "vibfuse/scenarios/scenario.hpp"

namespace vibfuse::scenarios {

/// The compared methods (docs/figures.md says exactly what each runs).
enum class Method {
  faithful,       ///< the paper's stages 1 and 2 at the paper's parameters
  vibfuse,        ///< production defaults (joint, causal), band and noise from the scenario
  vibfuse_lag,    ///< the same with fusion lag_s = 20 ms (the fixed-lag smoother)
  two_stage,      ///< the previous production chain: local_poly stage 1 + stage 2
  complementary,  ///< complementary stage 1 (0.5 Hz, 2nd order) + the production stage 2
  highpass,       ///< the piezo alone through a 0.5 Hz 2nd-order high-pass
  sensor1,        ///< the quartz alone, linearly interpolated to the high rate (non-causal)
};

[[nodiscard]] std::string method_name(Method m);
[[nodiscard]] std::vector<Method> all_methods();

/// The Channel parameters `m` runs with on `info` (for sensor1: unused defaults).
[[nodiscard]] fusion::ChannelParams method_params(Method m, const ScenarioInfo& info);

/// One simulated run of one method, in the scenario's calibrated unit. Plain data.
struct Trace {
  ScenarioInfo info;
  std::vector<double> output;      ///< fused output per high-rate sample
  std::vector<double> truth;       ///< true signal
  std::vector<double> x2;          ///< calibrated sensor 2 (signal + drift + noise)
  std::vector<double> true_drift;  ///< true drift
  /// stage-1 drift estimate used for each sample (the estimate at the start of its block);
  /// empty for sensor1
  std::vector<double> drift_estimate;
  /// faithful on a polynomial-drift scenario: final estimate of c_1..c_q (unit/s^k), recovered
  /// exactly from drift_at() at q instants (the estimate is a polynomial without constant term).
  std::vector<double> drift_coeffs;
  /// The channel's counters and estimates at the end of the run (empty for sensor1).
  fusion::ChannelStats stats;
};

/// Generates spec (output forced to calibrated) for its duration and runs `m` over it.
/// `params` replaces method_params(m, info) when given. Throws std::invalid_argument on bad input.
[[nodiscard]] Trace run_method(Method m, const ScenarioSpec& spec,
                               std::optional<fusion::ChannelParams> params = std::nullopt);

/// The figures of one run; NaN where a figure does not apply.
struct Figures {
  double rmse = 0.0;                       ///< unit
  double noise_improvement_db = 0.0;       ///< 20 log10(sigma2 / rmse)
  double latency_samples = 0.0;            ///< argmax lag of xcorr(output, truth)
  double lowband_improvement_db = 0.0;     ///< P<1Hz(x2 - truth) / P<1Hz(output - truth), dB
  double lowband_vs_noise_floor_db = 0.0;  ///< P<1Hz(output - truth) / P<1Hz(noise2), dB
  double drift_coeff_max_rel_error = 0.0;  ///< max_j |c^_j - c_j| / |c_j| (faithful only)
  /// 20 log10(RMS(drift estimate - true drift) / sigma2) over the second half of the run, dB;
  /// negative: the drift left in the output is below sensor 2's noise. NaN without an estimate.
  double drift_residual_db = 0.0;
};

/// Computes every figure of `t`; `lowband_hz` is the low-band edge (1 Hz in the paper).
/// A lagged method's trace holds exactly the samples it fused (run_method feeds `lag` more).
[[nodiscard]] Figures figures(const Trace& t, double lowband_hz = 1.0);

// Building blocks, exposed for tests.

/// sqrt(mean((a - b)^2)) over the common length.
[[nodiscard]] double rmse(std::span<const double> a, std::span<const double> b);

/// The lag L in [-max_lag, max_lag] maximising sum_k y[k] x[k - L] (y delayed by L samples
/// against x gives L > 0), computed with an FFT (Eigen's kissfft backend).
[[nodiscard]] int xcorr_argmax_lag(std::span<const double> y, std::span<const double> x,
                                   int max_lag);

/// The non-causal Wiener bound on the RMSE of any estimator of a signal of flat spectrum on
/// (0, band] with the scenario's RMS (1 for paper-sec4) from both sensors, drift known: per bin
/// the noise is the harmonic combination of the piezo's (2 s2^2 / fs2) and, below fs1/2, the
/// quartz's (2 s1^2 / fs1, through its roll-off); MSE = int S N / (S + N) df over the band.
[[nodiscard]] double wiener_bound_rmse(const ScenarioInfo& info, double signal_rms = 1.0);

/// One-sided power spectral density of x, unit^2/Hz, by Welch's method (Hann windows of `nfft`
/// samples, half overlap, mean removed); bin k is at k fs / nfft, k = 0 .. nfft/2.
[[nodiscard]] std::vector<double> welch_psd(std::span<const double> x, double fs_hz,
                                            std::size_t nfft);

/// Power of x below f_hi_hz (bins 0 <= f < f_hi), from a Hann-windowed periodogram; arbitrary
/// but consistent scale (only ratios are reported).
[[nodiscard]] double band_power(std::span<const double> x, double fs_hz, double f_hi_hz);

/// Least-squares fit y[k] ~ a sin(w k) + b cos(w k) + c + d k, w = 2 pi f / fs, k from 0.
struct SineFit {
  double amplitude = 0.0;  ///< sqrt(a^2 + b^2)
  double phase_rad = 0.0;  ///< atan2(b, a): y ~ amplitude * sin(w k + phase)
};
[[nodiscard]] SineFit fit_sine(std::span<const double> y, double freq_hz, double fs_hz,
                               std::int64_t first_index = 0);

/// Gain and delay of a chain for one sine frequency (response bench).
struct ResponsePoint {
  double freq_hz = 0.0;
  double gain_db = 0.0;
  double delay_samples = 0.0;  ///< from the phase lag, wrapped into (-fs/(2f), fs/(2f)]
};

/// Drives a Channel with x2 = sin(2 pi f t) + drift(t) and x1 = the quartz's view of
/// sin(2 pi f t) at the low instants (through the modelled roll-off when
/// params.drift.quartz_corner_hz is set; no noise), discards `settle_s`, and fits the sine to the
/// remaining output at its own indices (a lagged channel's output is matched to the samples it
/// belongs to; at least max(fit_s, 5 periods)).
/// drift(t) = drift_lin * t + drift_exp_c1 (1 - exp(-t / drift_exp_t_s)).
struct ResponseDrive {
  double settle_s = 10.0;
  double fit_s = 2.0;
  double drift_lin = 0.0;      ///< unit/s
  double drift_exp_c1 = 0.0;   ///< unit
  double drift_exp_t_s = 1.0;  ///< s
};
[[nodiscard]] ResponsePoint measure_response(const fusion::ChannelParams& params, double freq_hz,
                                             const ResponseDrive& drive);

}  // namespace vibfuse::scenarios
