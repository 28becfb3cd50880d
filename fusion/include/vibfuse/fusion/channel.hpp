#pragma once
// The public face of the fusion core: one Channel fuses one high-rate (piezo, drifting) stream with
// one low-rate (quartz, drift-free) stream of the same measurement point. Pure computation: no
// threads, no I/O, no logging, no allocation after construction.

#include <cstdint>
#include <limits>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "vibfuse/fusion/sos.hpp"

namespace vibfuse::fusion {

/// The structure of the estimator (docs/fusion.md, "Joint fusion").
/// Where the joint method's sensor noise levels come from (ChannelParams::noise).
enum class NoiseSource {
  configured,  ///< drift.observation_var and denoise.measurement_var
  automatic,   ///< the innovation-based estimates of each noise window, once they move > 10 %
};

enum class FusionMethod {
  /// Production: one estimator over both streams. The local-polynomial drift model and the
  /// piezo's low-band noise are estimated together from the quartz-piezo difference; with a lag
  /// (ChannelParams::lag_s) the low-band noise of the piezo is replaced by the optimal
  /// combination of both sensors' noise, as a fixed-lag smoother. Stage 2 runs after it.
  /// Needs drift.method local_poly; the other drift designs run two_stage.
  joint,
  /// The paper's structure: stage 1 corrects the drift only, stage 2 smooths the piezo.
  two_stage,
};

/// Which stage-1 (drift estimation) design runs.
enum class DriftMethod {
  faithful,       ///< the paper's absolute-time polynomial [c_q..c_1], random walk (eqs. 3-10)
  local_poly,     ///< production: local polynomial with offset, normalised local time, re-anchored
  complementary,  ///< low-pass of the quartz stream + high-pass of the piezo stream (SOS, double)
  none,           ///< no drift correction (the piezo alone; used for comparisons)
};

/// Which stage-2 (denoising) design runs.
enum class DenoiseMethod {
  faithful_window,  ///< the paper's LP-Kalman, window measurement A = I, full covariance (eqs.
                    ///< 11-18)
  steady_state,     ///< production: scalar measurement A = [1 0 .. 0], gain computed once
  full_covariance,  ///< scalar measurement, covariance propagated every sample (reference)
  none,             ///< pass-through
};

/// What stage 1 observes at each low-rate instant k1 (docs/fusion.md, "Stage-1 observation").
enum class DriftObservation {
  /// The paper's eq. 3: dx = x2(r k1) - x1(k1). The piezo is point-sampled at fs1, so all of its
  /// noise up to fs2/2 aliases into the low-rate band: r times (10 log10 r dB) denser there.
  point,
  /// Production: the piezo averaged over the window of r samples centred on r k1, minus the
  /// quartz through a 3-tap filter whose second moment matches that window's, so the vibration
  /// still cancels (to fourth order in f/fs1) while the piezo noise is averaged, not aliased.
  /// The update for k1 is applied once x2 up to r k1 + r/2 and x1(k1 + 1) have arrived.
  window,
  /// The default: joint observes the point sample of the modelled quartz response when
  /// drift.quartz_corner_hz is set (exact cancellation, little aliasing behind the roll-off)
  /// and the window otherwise; two_stage observes the window.
  automatic,
};

/// Stage-1 parameters. Units: acceleration in the stream's unit (SI m/s^2 in the daemon), time in
/// s.
struct DriftParams {
  DriftMethod method = DriftMethod::local_poly;
  int order_q = 4;  ///< polynomial order q, 1..5
  /// faithful: Q1 diagonal entry (per low-rate step, in coefficient units); the paper uses 1e-13.
  double faithful_q1 = 1e-13;
  /// local_poly: white-noise intensity on the q-th derivative of the drift, in (unit/s^q)^2 per s.
  /// It sets the drift filter's bandwidth: below it the output noise is the quartz's alone, so
  /// the default keeps it low (about 0.03 Hz on `mine`, docs/fusion.md); a polynomial of order q
  /// follows a smooth thermal drift without it.
  double process_noise_per_s = 1e-15;
  /// local_poly: local-time normalisation and re-anchoring period, s.
  double anchor_period_s = 10.0;
  DriftObservation observation = DriftObservation::automatic;
  /// Variance of the point difference, R1 = sigma1^2 + sigma2^2, unit^2 (eq. 23). In window mode
  /// the variance of the windowed difference is derived from it and sigma2^2 =
  /// denoise.measurement_var (an R1 below that is taken as all piezo noise).
  double observation_var = 1.01e-2;
  /// window: the quartz channel's own low-pass response, modelled on the piezo before its
  /// window so that the vibration cancels also where the quartz rolls off: Butterworth corner,
  /// Hz (0 = the quartz is flat to fs1/2), and even order 2..8.
  double quartz_corner_hz = 0.0;
  int quartz_order = 2;
  /// Initial covariance diagonal entry (unit^2 in normalised coefficients).
  double initial_var = 1e2;
  /// complementary: crossover frequency, Hz, and Butterworth order (even, 2..8).
  double crossover_hz = 0.5;
  int crossover_order = 2;
};

/// Stage-2 parameters.
struct DenoiseParams {
  DenoiseMethod method = DenoiseMethod::steady_state;
  int order_p = 2;  ///< linear-prediction order p, 1..8
  /// Production: the band of the vibration to keep, Hz; Q is derived from it (docs/fusion.md).
  /// 0 (the default) keeps the whole analysis band: stage 2 then passes the signal through
  /// untouched, so nothing is bent below fs2/2 that the user did not ask to have bent.
  double signal_bandwidth_hz = 0.0;
  /// Production: expected RMS of the signal in that band (unit), used with the bandwidth for Q.
  double signal_rms = 1.0;
  /// Measurement noise variance of the drift-free high-rate samples, unit^2.
  double measurement_var = 1e-2;
  /// faithful_window: prediction-error (process) variance Q, unit^2 (paper Sec. 4: (1e-4)^2).
  double faithful_process_var = 1e-8;
};

/// Everything one Channel needs. fs1 = fs2 / ratio.
struct ChannelParams {
  double fs2_hz = 25600.0;  ///< high-rate sample rate, Hz
  int ratio = 128;          ///< r = fs2 / fs1, integer >= 1
  FusionMethod method = FusionMethod::joint;
  /// joint: fixed lag of the output, s; 0 = causal. Must be a whole number of high-rate
  /// samples. A fused sample keeps the index of its measurement: the lag is publish delay.
  double lag_s = 0.0;
  /// joint: window over which both sensors' white-noise levels are estimated from the
  /// innovations (ChannelStats::noise_density_*), s; 0 = off. A rising floor is a failing
  /// sensor or cable.
  double noise_window_s = 60.0;
  /// joint: where the filter's sensor noise levels come from: the config (drift.observation_var,
  /// denoise.measurement_var; the default) or, with `automatic`, the estimates of each window:
  /// adopted when either sensor's estimated density moved by more than 10 % from the one in use
  /// (docs/fusion.md, "Noise levels estimated from the data"). Needs noise_window_s > 0.
  NoiseSource noise = NoiseSource::configured;
  DriftParams drift;
  DenoiseParams denoise;
};

/// Counters and the latest estimates, for metrics. Plain data, copied out.
struct ChannelStats {
  std::uint64_t high_samples = 0;      ///< high-rate samples fused
  std::uint64_t low_updates = 0;       ///< stage-1 updates applied
  std::uint64_t rejected_samples = 0;  ///< NaN/inf inputs rejected (state untouched)
  double drift = 0.0;                  ///< latest drift estimate, unit
  double drift_rate = 0.0;             ///< its time derivative, unit/s
  double innovation_rms = 0.0;         ///< RMS of stage-1 innovations (exponential window), unit
  double last_innovation = 0.0;        ///< latest stage-1 innovation, unit
  double last_observation = 0.0;       ///< latest dx fed to stage 1 (point or window), unit
  /// joint with a lag: samples still in the lag line when a gap in the piezo stream arrived
  /// and whose place fell before the next output block (at most the lag per gap)
  std::uint64_t lag_lost_samples = 0;
  /// joint: white-noise density of each sensor estimated over the last complete window of
  /// ChannelParams::noise_window_s, unit/sqrt(Hz) (one-sided); NaN until the first window.
  double noise_density_piezo = std::numeric_limits<double>::quiet_NaN();
  double noise_density_quartz = std::numeric_limits<double>::quiet_NaN();
  /// joint: the sensor noise variances the filter runs with (configured, or adopted with
  /// NoiseSource::automatic), unit^2, and how many times estimates were adopted.
  double piezo_var_in_use = 0.0;
  double quartz_var_in_use = 0.0;
  std::uint64_t noise_adoptions = 0;
};

class Stage1;
class Stage2;
namespace detail {
class Joint;
class LowRatePairs;
}  // namespace detail

/// Runs stage 1 and stage 2 for one high-rate/low-rate pair. Not thread-safe: one owner thread.
/// Construction validates every parameter and throws std::invalid_argument with a clear message.
class Channel {
 public:
  explicit Channel(const ChannelParams& params);
  ~Channel();
  Channel(Channel&&) noexcept;
  Channel& operator=(Channel&&) noexcept;
  Channel(const Channel&) = delete;
  Channel& operator=(const Channel&) = delete;

  /// One low-rate observation: sample k1 of the quartz stream (x1) and the piezo sample taken at
  /// the same instant, index r*k1 (x2). Non-finite inputs, and k1 not above the previous one, are
  /// rejected and counted. In window mode x2_at_rk1 is not used: the piezo window is taken from
  /// the samples passed to process(), and the stage-1 update waits for it (see DriftObservation).
  void update_low(std::int64_t k1, double x1, double x2_at_rk1);

  /// Corrects and denoises high-rate samples first_k2 .. first_k2 + x2.size() - 1 into `out`
  /// (same size; may alias x2). Uses the latest drift estimate (causal, eqs. 8-10).
  /// A non-finite input is rejected, counted, and its output is NaN; filter state is untouched.
  /// With a lag L = lag_samples() (joint), out[i] is the fused sample of index
  /// first_k2 - L + i: each sample leaves L samples after it arrived. Indices before the first
  /// sample, or inside a gap, come out as NaN (not counted as rejected).
  void process(std::int64_t first_k2, std::span<const double> x2, std::span<double> out);

  /// The output lag, high-rate samples (0 = causal).
  [[nodiscard]] std::int64_t lag_samples() const;

  /// True for the joint method and the two-stage window observation: they pair quartz and
  /// piezo samples by index themselves (their piezo side is a filtered or averaged stretch, not
  /// one sample), so a caller passes each stream's samples as they come (update_low's x2_at_rk1
  /// is not used) and need not split process() at the low-rate instants. Only the two-stage
  /// point observation needs its partner handed over (ChannelInput does that).
  [[nodiscard]] bool pairs_by_index() const { return joint_ != nullptr || windowed_; }

  /// Drift estimate at high-rate index k2, unit.
  [[nodiscard]] double drift_at(std::int64_t k2) const;

  /// Restarts stage 2 (after a gap in the high-rate stream the window history is stale).
  void reset_denoiser();

  [[nodiscard]] ChannelStats stats() const;
  [[nodiscard]] const ChannelParams& params() const { return params_; }

 private:
  void apply_update(std::int64_t k1, double dx);
  void accumulate(std::int64_t first_k2, std::span<const double> x2);
  void window_done(std::int64_t k1, double mean);
  void observe_ready();
  double sum_segment(const double* x, std::size_t n);

  ChannelParams params_;
  std::unique_ptr<detail::Joint> joint_;  ///< FusionMethod::joint: the channel's input side
  std::unique_ptr<Stage1> stage1_;
  std::unique_ptr<Stage2> stage2_;
  ChannelStats stats_;

  // Window observation (DriftObservation::window): the high-rate samples summed into window
  // means here, paired with the quartz by pairs_ (sized once at construction).
  bool windowed_ = false;
  std::int64_t half_ = 0;     ///< window half-width h, high-rate samples
  double quartz_tap_ = 0.0;   ///< a of the quartz filter [a, 1 - 2a, a]
  std::int64_t acc_k1_ = 0;   ///< window being summed
  std::int64_t acc_pos_ = 0;  ///< position of the next sample in it, 0..r-1
  /// Index the next process() block must start at to continue the open window.
  std::int64_t next_k2_ = std::numeric_limits<std::int64_t>::min();
  double acc_sum_ = 0.0;    ///< weighted sum so far, unit
  bool acc_valid_ = false;  ///< the window was summed from its first sample
  /// The quartz samples and the completed window means by k1, and their pairing (gaps).
  std::unique_ptr<detail::LowRatePairs> pairs_;
  // The quartz response model (DriftParams::quartz_corner_hz): a Butterworth cascade at fs2,
  // started at its steady state after every gap; empty when the quartz is taken as flat.
  SosCascade quartz_lp_;
  bool quartz_primed_ = false;
};

}  // namespace vibfuse::fusion
