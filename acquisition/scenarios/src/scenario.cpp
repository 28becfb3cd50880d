// Scenario generators (docs/scenarios.md). Everything that can allocate happens in the
// constructors; next() only fills the caller's spans. Over 400 lines: the scenario table, the
// shared generator and the mine-runup rotor (a candidate to move out like mine_loads.hpp).

#include "vibfuse/scenarios/scenario.hpp"

#include "mine_loads.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <memory>
#include <numbers>
#include <random>
#include <stdexcept>

namespace vibfuse::scenarios {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;
constexpr double kG = 9.80665;  // m/s^2 per g

/// Seeded random source with its own uniform and normal transforms. std::normal_distribution's
/// output differs between standard libraries; hand-writing Box-Muller (a few lines) keeps a
/// seed's output identical everywhere, which the determinism contract needs. The engine is
/// seeded at the first draw, not at construction: seeding from a seed_seq is the dominant cost
/// of validating a configuration (every channel's generator is built once, most of its streams
/// never drawn from), and the sequence is the same either way. Not thread-safe.
class Rng {
 public:
  Rng(std::uint64_t seed, std::uint64_t stream) : seed_(seed), stream_(stream) {}
  /// Uniform in [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(engine()() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  /// Standard normal (Box-Muller; the second value of each pair is kept for the next call).
  double normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    const double u1 = 1.0 - uniform();  // (0, 1]: log() stays finite
    const double u2 = uniform();
    const double radius = std::sqrt(-2.0 * std::log(u1));
    spare_ = radius * std::sin(kTwoPi * u2);
    has_spare_ = true;
    return radius * std::cos(kTwoPi * u2);
  }

 private:
  std::mt19937_64& engine() {
    if (!seeded_) {
      std::seed_seq seq{static_cast<std::uint32_t>(seed_), static_cast<std::uint32_t>(seed_ >> 32),
                        static_cast<std::uint32_t>(stream_),
                        static_cast<std::uint32_t>(stream_ >> 32)};
      engine_.seed(seq);
      seeded_ = true;
    }
    return engine_;
  }

  std::uint64_t seed_;
  std::uint64_t stream_;
  bool seeded_ = false;
  std::mt19937_64 engine_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

/// A bank of fixed sines evaluated in blocks. Each tone's phase is an exact 64-bit fixed-point
/// accumulator (2^64 = one cycle), so hours of simulated time lose no phase precision; within a
/// block a complex rotator advances it (cheaper than one sin() per tone and sample) and is
/// re-anchored from the exact phase every kResync samples. Not thread-safe.
class ToneBank {
 public:
  void add_tone(double freq_hz, double amplitude, double phase_rad, double fs_hz) {
    Tone t;
    const double cycles_per_sample = freq_hz / fs_hz;
    t.inc = static_cast<std::uint64_t>(std::llround(cycles_per_sample * 0x1.0p63)) << 1;
    t.phase0 = static_cast<std::uint64_t>(std::fmod(phase_rad / kTwoPi + 1.0, 1.0) * 0x1.0p63) << 1;
    t.amplitude = amplitude;
    t.rotator = std::polar(1.0, kTwoPi * to_cycles(t.inc));
    tones_.push_back(t);
  }

  /// out[i] += sum of tones at sample index k0 + i.
  void add_to(std::span<double> out, std::int64_t k0) const {
    for (const Tone& t : tones_) {
      for (std::size_t start = 0; start < out.size(); start += kResync) {
        const std::size_t end = std::min(out.size(), start + kResync);
        const std::uint64_t phase =
            t.phase0 + t.inc * static_cast<std::uint64_t>(k0 + static_cast<std::int64_t>(start));
        std::complex<double> z = std::polar(t.amplitude, kTwoPi * to_cycles(phase));
        for (std::size_t i = start; i < end; ++i) {
          out[i] += z.imag();
          z *= t.rotator;
        }
      }
    }
  }

  [[nodiscard]] double mean_square() const {
    double s = 0.0;
    for (const Tone& t : tones_) s += 0.5 * t.amplitude * t.amplitude;
    return s;
  }
  void scale(double factor) {
    for (Tone& t : tones_) t.amplitude *= factor;
  }

 private:
  static constexpr std::size_t kResync = 1024;
  struct Tone {
    std::uint64_t inc = 0;
    std::uint64_t phase0 = 0;
    double amplitude = 0.0;
    std::complex<double> rotator;
  };
  static double to_cycles(std::uint64_t phase) { return static_cast<double>(phase) * 0x1.0p-64; }
  std::vector<Tone> tones_;
};

/// 2nd-order Butterworth low-pass (bilinear, pre-warped), transposed direct form II. Hand-written
/// because it is five coefficients and no installed library offers a streaming biquad.
class Biquad {
 public:
  Biquad() = default;
  Biquad(double corner_hz, double fs_hz) {
    const double k = std::tan(std::numbers::pi * corner_hz / fs_hz);
    const double norm = 1.0 / (1.0 + std::numbers::sqrt2 * k + k * k);
    b0_ = k * k * norm;
    b1_ = 2.0 * b0_;
    b2_ = b0_;
    a1_ = 2.0 * (k * k - 1.0) * norm;
    a2_ = (1.0 - std::numbers::sqrt2 * k + k * k) * norm;
  }
  double step(double x) {
    const double y = b0_ * x + s1_;
    s1_ = b1_ * x - a1_ * y + s2_;
    s2_ = b2_ * x - a2_ * y;
    return y;
  }

 private:
  double b0_ = 1.0, b1_ = 0.0, b2_ = 0.0, a1_ = 0.0, a2_ = 0.0, s1_ = 0.0, s2_ = 0.0;
};

/// The mine-runup rotor: a shaft whose speed runs a periodic cycle (hold low, run up, hold high,
/// coast down), an unbalance exciting one single-degree-of-freedom mode, and a keyphasor tacho.
/// The response is the quasi-steady one (amplitude and phase of the SDOF formula at the
/// instantaneous speed): at the default 60 s ramps the speed changes by 0.1 % of the mode's
/// half-power band in its decay time 1/(zeta wn). Angle and pulse times come from the closed-form
/// profile, so hours of signal lose no phase. Not thread-safe.
class Rotor {
 public:
  explicit Rotor(const ScenarioInfo& in, double loss_after_s)
      : lo_(in.rotor_low_hz),
        hi_(in.rotor_high_hz),
        ramp_(in.rotor_ramp_s),
        hold_(in.rotor_hold_s),
        fn_(in.rotor_fn_hz),
        zeta_(in.rotor_zeta),
        peak_(in.rotor_peak_m_s2),
        beta_deg_(in.rotor_unbalance_deg),
        fs_(in.fs2_hz),
        loss_after_s_(loss_after_s) {
    alpha_ = (hi_ - lo_) / ramp_;
    period_ = 2.0 * hold_ + 2.0 * ramp_;
    c1_ = lo_ * hold_ + 0.5 * (lo_ + hi_) * ramp_;
    c2_ = c1_ + hi_ * hold_;
    cp_ = c2_ + 0.5 * (lo_ + hi_) * ramp_;
    pending_.reserve(kPending);
  }

  [[nodiscard]] double speed(double t) const {
    const double tau = t - std::floor(t / period_) * period_;
    if (tau < hold_) return lo_;
    if (tau < hold_ + ramp_) return lo_ + alpha_ * (tau - hold_);
    if (tau < 2 * hold_ + ramp_) return hi_;
    return hi_ - alpha_ * (tau - 2 * hold_ - ramp_);
  }
  [[nodiscard]] double cycles(double t) const {
    const double k = std::floor(t / period_);
    const double tau = t - k * period_;
    double c = 0;
    if (tau < hold_) {
      c = lo_ * tau;
    } else if (tau < hold_ + ramp_) {
      const double u = tau - hold_;
      c = lo_ * hold_ + lo_ * u + 0.5 * alpha_ * u * u;
    } else if (tau < 2 * hold_ + ramp_) {
      c = c1_ + hi_ * (tau - hold_ - ramp_);
    } else {
      const double w = tau - 2 * hold_ - ramp_;
      c = c2_ + hi_ * w - 0.5 * alpha_ * w * w;
    }
    return k * cp_ + c;
  }
  /// Time of revolution n (the keyphasor fires at whole revolutions), s.
  [[nodiscard]] double pulse_time(double n) const {
    const double k = std::floor(n / cp_);
    const double rem = n - k * cp_;
    double tau = 0;
    if (rem < lo_ * hold_) {
      tau = rem / lo_;
    } else if (rem < c1_) {
      tau = hold_ + (-lo_ + std::sqrt(lo_ * lo_ + 2 * alpha_ * (rem - lo_ * hold_))) / alpha_;
    } else if (rem < c2_) {
      tau = hold_ + ramp_ + (rem - c1_) / hi_;
    } else {
      tau = 2 * hold_ + ramp_ +
            (hi_ - std::sqrt(std::max(0.0, hi_ * hi_ - 2 * alpha_ * (rem - c2_)))) / alpha_;
    }
    return k * period_ + tau;
  }
  /// Acceleration amplitude (m/s^2) and lag (degrees) of the 1x response at speed f.
  [[nodiscard]] std::pair<double, double> response(double f) const {
    const double r = f / fn_;
    const double d = std::hypot(1.0 - r * r, 2.0 * zeta_ * r);
    // Unbalance force ~ w^2; displacement = force / stiffness * r^2 / d; acceleration w^2 times
    // that: amplitude 2 zeta peak r^4 / d (peak at r = 1 is `peak_`), 180 degrees from x.
    const double amp = 2.0 * zeta_ * peak_ * r * r * r * r / d;
    double lag =
        beta_deg_ + std::atan2(2.0 * zeta_ * r, 1.0 - r * r) * 180.0 / std::numbers::pi + 180.0;
    lag = std::fmod(lag, 360.0);
    return {amp, lag};
  }
  [[nodiscard]] double sample(std::int64_t k) const {
    const double t = static_cast<double>(k) / fs_;
    const auto [amp, lag] = response(speed(t));
    return amp * std::cos(kTwoPi * cycles(t) - lag * std::numbers::pi / 180.0);
  }
  /// Queues the pulses before sample index `end`.
  void pulses_until(std::int64_t end) {
    while (pending_.size() < kPending) {
      const double t = pulse_time(static_cast<double>(next_));
      if (loss_after_s_ > 0 && t >= loss_after_s_) return;
      const double pos = t * fs_;
      if (pos >= static_cast<double>(end)) return;
      pending_.push_back(pos);
      ++next_;
    }
  }
  std::size_t take(std::span<double> out) {
    const std::size_t n = std::min(out.size(), pending_.size());
    std::copy(pending_.begin(), pending_.begin() + static_cast<std::ptrdiff_t>(n), out.begin());
    pending_.erase(pending_.begin(), pending_.begin() + static_cast<std::ptrdiff_t>(n));
    return n;
  }

 private:
  static constexpr std::size_t kPending = 8192;
  double lo_, hi_, ramp_, hold_, fn_, zeta_, peak_, beta_deg_, fs_, loss_after_s_;
  double alpha_ = 0, period_ = 0, c1_ = 0, c2_ = 0, cp_ = 0;
  std::vector<double> pending_;
  std::uint64_t next_ = 0;
};

// RNG stream ids: independent streams so that, e.g., changing a noise level leaves the signal
// of a seed unchanged.
enum Stream : std::uint64_t { kSignal = 1, kNoise1 = 2, kNoise2 = 3, kImpacts = 4 };

/// The one generator class; the scenarios differ by their parameters (set in make()).
class Generator final : public Scenario {
 public:
  Generator(ScenarioInfo info, const ScenarioSpec& spec)
      : info_(std::move(info)),
        noise1_(spec.seed, kNoise1),
        noise2_(spec.seed, kNoise2),
        impacts_(spec.seed, kImpacts) {}

  [[nodiscard]] const ScenarioInfo& info() const override { return info_; }
  [[nodiscard]] std::int64_t position() const override { return k2_; }

  ToneBank& tones() { return tones_; }
  void set_quartz_filter(double corner_hz) {
    if (corner_hz > 0) {
      quartz_lp_ = Biquad(corner_hz, info_.fs2_hz);
      has_quartz_lp_ = true;
    }
  }
  /// Bearing impacts: a decaying resonance (complex one-pole resonator, exact damped sine per
  /// impact) kicked at a defect rate with period jitter and amplitude spread.
  void set_impacts(double rate_hz, double resonance_hz, double decay_s, double peak, double jitter,
                   double spread) {
    impact_pole_ =
        std::polar(std::exp(-1.0 / (decay_s * info_.fs2_hz)), kTwoPi * resonance_hz / info_.fs2_hz);
    impact_period_ = info_.fs2_hz / rate_hz;
    impact_peak_ = peak;
    impact_jitter_ = jitter;
    impact_spread_ = spread;
    has_impacts_ = true;
    next_impact_ = impact_period_ * impacts_.uniform();
  }

  ChunkIndices next(std::span<double> x2, std::span<double> true_signal,
                    std::span<double> true_drift, std::span<double> x1_out) override {
    const std::size_t n = x2.size();
    if (!true_signal.empty() && true_signal.size() != n) {
      throw std::invalid_argument("scenario: true_signal must be empty or sized like x2");
    }
    if (!true_drift.empty() && true_drift.size() != n) {
      throw std::invalid_argument("scenario: true_drift must be empty or sized like x2");
    }
    if (x1_out.size() < low_capacity(n)) {
      throw std::invalid_argument("scenario: x1_out smaller than low_capacity(n)");
    }
    const std::int64_t r = info_.ratio;
    ChunkIndices idx;
    idx.first_k2 = k2_;
    idx.first_k1 = (k2_ + r - 1) / r;

    for (std::size_t start = 0; start < n; start += kScratch) {
      const std::size_t m = std::min(kScratch, n - start);
      const std::int64_t k0 = k2_ + static_cast<std::int64_t>(start);
      std::span<double> sig(scratch_.data(), m);
      std::fill(sig.begin(), sig.end(), 0.0);
      tones_.add_to(sig, k0);
      for (std::size_t i = 0; i < m; ++i) {
        const std::int64_t k = k0 + static_cast<std::int64_t>(i);
        if (has_impacts_) {
          if (static_cast<double>(k) >= next_impact_) {
            impact_state_ +=
                impact_peak_ * (1.0 + impact_spread_ * (2.0 * impacts_.uniform() - 1.0));
            next_impact_ +=
                impact_period_ * (1.0 + impact_jitter_ * (2.0 * impacts_.uniform() - 1.0));
          }
          sig[i] += impact_state_.imag();
          impact_state_ *= impact_pole_;
        }
        if (rotor_) sig[i] += rotor_->sample(k);
        sig[i] *= signal_scale_;
        const double d = drift(static_cast<double>(k) / info_.fs2_hz);
        const double x2_cal = sig[i] + d + info_.noise2_std * noise2_.normal();
        x2[start + i] = info_.raw_output ? info_.sign2 * info_.sensitivity2 * x2_cal : x2_cal;
        if (!true_signal.empty()) true_signal[start + i] = sig[i];
        if (!true_drift.empty()) true_drift[start + i] = d;
        const double quartz_view = has_quartz_lp_ ? quartz_lp_.step(sig[i]) : sig[i];
        if (k % r == 0) {
          const double x1_cal = quartz_view + info_.noise1_std * noise1_.normal();
          x1_out[idx.n_x1++] =
              info_.raw_output ? info_.sign1 * info_.sensitivity1 * x1_cal : x1_cal;
        }
      }
    }
    k2_ += static_cast<std::int64_t>(n);
    if (rotor_) rotor_->pulses_until(k2_);
    return idx;
  }

  void set_signal_scale(double s) { signal_scale_ = s; }
  void set_rotor(double loss_after_s) { rotor_ = std::make_unique<Rotor>(info_, loss_after_s); }
  std::size_t take_pulses(std::span<double> out) override { return rotor_ ? rotor_->take(out) : 0; }
  [[nodiscard]] std::pair<double, double> rotor_response(double f_hz) const override {
    return rotor_ ? rotor_->response(f_hz) : std::pair<double, double>{0.0, 0.0};
  }

 private:
  static constexpr std::size_t kScratch = 2048;

  [[nodiscard]] double drift(double t) const {
    double poly = 0.0;  // Horner over c_q .. c_1, then one more factor t (no constant term)
    for (auto it = info_.drift_poly.rbegin(); it != info_.drift_poly.rend(); ++it) {
      poly = poly * t + *it;
    }
    poly *= t;
    if (info_.drift_exp_t_s > 0) {
      poly += info_.drift_exp_c1 * (1.0 - std::exp(-t / info_.drift_exp_t_s)) + info_.drift_exp_c2;
    }
    return poly;
  }

  ScenarioInfo info_;
  ToneBank tones_;
  Rng noise1_;
  Rng noise2_;
  Rng impacts_;
  std::array<double, kScratch> scratch_{};
  std::int64_t k2_ = 0;
  Biquad quartz_lp_;
  bool has_quartz_lp_ = false;
  bool has_impacts_ = false;
  std::complex<double> impact_pole_;
  std::complex<double> impact_state_;
  double impact_period_ = 0.0;  // high-rate samples
  double next_impact_ = 0.0;    // high-rate sample index (fractional)
  double impact_peak_ = 0.0;
  double impact_jitter_ = 0.0;
  double impact_spread_ = 0.0;
  double signal_scale_ = 1.0;
  std::unique_ptr<Rotor> rotor_;
};

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument("scenario: " + what);
}

}  // namespace

const config::Schema<ScenarioSpec>& ScenarioSpec::schema() {
  static const config::Schema<ScenarioSpec> s = [] {
    config::Schema<ScenarioSpec> sc("scenario");
    sc.field("name", &ScenarioSpec::name,
             {.doc = "Scenario to generate (docs/scenarios.md).",
              .choices = {"paper-sec4", "paper-sec5", "mine", "mine-loads", "mine-runup"}})
        .field("seed", &ScenarioSpec::seed, {.doc = "Random seed; same seed, same samples."})
        .field("band_hz", &ScenarioSpec::band_hz,
               {.doc = "paper-sec4: top frequency of the random signal, Hz (paper: 10, 50, 100).",
                .positive = true})
        .field("duration_s", &ScenarioSpec::duration_s,
               {.doc = "Nominal length, s (0 = scenario default); the stream itself never ends.",
                .min = 0.0})
        .field(
            "output", &ScenarioSpec::output,
            {.doc = "calibrated: values in the scenario unit; raw: sensor output (paper-sec5: V).",
             .choices = {"calibrated", "raw"}})
        .field("fs2_hz", &ScenarioSpec::fs2_hz,
               {.doc = "Override of the sensor-2 (high) rate, Hz.", .positive = true})
        .field("ratio", &ScenarioSpec::ratio,
               {.doc = "Override of r = fs2 / fs1.", .min = 1.0, .max = 1.0e6})
        .field("noise1_std", &ScenarioSpec::noise1_std,
               {.doc = "Override of the sensor-1 white-noise std, scenario unit.", .min = 0.0})
        .field("noise2_std", &ScenarioSpec::noise2_std,
               {.doc = "Override of the sensor-2 white-noise std, scenario unit.", .min = 0.0})
        .field("drift_scale", &ScenarioSpec::drift_scale,
               {.doc = "Multiplies the drift (0 = none).", .min = 0.0})
        .field("signal_scale", &ScenarioSpec::signal_scale,
               {.doc = "Multiplies the vibration (0 = none).", .min = 0.0})
        .field("ramp_s", &ScenarioSpec::ramp_s,
               {.doc = "mine-runup: duration of each run-up and coast-down, s.",
                .min = 1.0,
                .max = 1.0e6})
        .field("tacho_loss_after_s", &ScenarioSpec::tacho_loss_after_s,
               {.doc = "mine-runup: the tacho stops after this much signal time, s (0 = never).",
                .min = 0.0})
        .check([](const ScenarioSpec& v, const YAML::Node& map, const config::Context& c) {
          try {
            (void)Scenario::make(v);
          } catch (const std::exception& e) {
            c.error(map, e.what());
          }
        });
    return sc;
  }();
  return s;
}

std::vector<std::string> Scenario::names() {
  return {"paper-sec4", "paper-sec5", "mine", "mine-loads", "mine-runup"};
}

std::unique_ptr<Scenario> Scenario::make(const ScenarioSpec& spec) {
  require(spec.output == "calibrated" || spec.output == "raw",
          "output must be 'calibrated' or 'raw', got '" + spec.output + "'");
  require(std::isfinite(spec.duration_s) && spec.duration_s >= 0, "duration_s must be >= 0");
  require(std::isfinite(spec.drift_scale) && spec.drift_scale >= 0, "drift_scale must be >= 0");
  require(std::isfinite(spec.signal_scale) && spec.signal_scale >= 0, "signal_scale must be >= 0");

  if (spec.name == "mine-loads") return mine_loads::make(spec);

  ScenarioInfo info;
  info.name = spec.name;
  info.raw_output = spec.output == "raw";
  double default_duration_s = 0.0;
  if (spec.name == "paper-sec4") {
    info.description = "Wu et al. 2019 Sec. 4: band-limited random signal, RMS 1, eq. 24 drift";
    info.unit = "1";
    info.fs2_hz = 10000.0;
    info.ratio = 50;
    info.noise1_std = 0.01;
    info.noise2_std = 0.1;
    info.drift_poly = {0.12, 0.031, 0.0065, 0.00087};
    default_duration_s = 20.0;
  } else if (spec.name == "paper-sec5") {
    info.description = "Wu et al. 2019 Sec. 5: 40 Hz sine 2 g p-p, 2.2 g/s drift, opposite axes";
    info.unit = "g";
    info.unit_to_si = kG;
    info.fs2_hz = 1000.0;
    info.ratio = 10;
    // sqrt(noise1^2 + noise2^2) = 0.332 g: the paper's observation RMSE 0.33 g (R1 = 0.11);
    // 0.1 g on the piezo matches its stage-2 measurement std.
    info.noise1_std = 0.316;
    info.noise2_std = 0.1;
    info.drift_poly = {2.2};
    info.sensitivity1 = 0.1;   // V/g: 2 mA/g into 50 ohm
    info.sensitivity2 = 0.05;  // V/g: 20 pC/g times 2.5 mV/pC
    info.sign2 = -1.0;
    info.band_hz = 40.0;
    default_duration_s = 2.4;
  } else if (spec.name == "mine" || spec.name == "mine-runup") {
    info.description =
        "slow mill: shaft harmonics, gear mesh, bearing impacts, exponential thermal drift";
    info.unit = "m/s^2";
    info.fs2_hz = 25600.0;
    info.ratio = 128;
    info.noise1_std = 0.003;
    info.noise2_std = 0.03;
    info.drift_exp_c1 = 0.8;
    info.drift_exp_c2 = 0.05;
    info.drift_exp_t_s = 1200.0;
    default_duration_s = 7200.0;
    if (spec.name == "mine-runup") {
      info.description += "; a 2-25 Hz run-up/coast-down rotor with a 12.5 Hz resonance, tacho";
      info.tacho_ppr = 1;
      info.rotor_low_hz = 2.0;
      info.rotor_high_hz = 25.0;
      info.rotor_ramp_s = spec.ramp_s;
      info.rotor_hold_s = 5.0;
      info.rotor_fn_hz = 12.5;
      info.rotor_zeta = 0.05;
      info.rotor_peak_m_s2 = 2.0;
      info.rotor_unbalance_deg = 30.0;
      default_duration_s = 2.0 * (spec.ramp_s + info.rotor_hold_s);
    }
  } else {
    throw std::invalid_argument("scenario: unknown name '" + spec.name +
                                "' (known: paper-sec4, paper-sec5, mine, mine-loads, mine-runup)");
  }
  if (spec.fs2_hz) {
    require(std::isfinite(*spec.fs2_hz) && *spec.fs2_hz > 0, "fs2_hz must be > 0");
    info.fs2_hz = *spec.fs2_hz;
  }
  if (spec.ratio) {
    require(*spec.ratio >= 1, "ratio must be >= 1");
    info.ratio = *spec.ratio;
  }
  if (spec.noise1_std) {
    require(std::isfinite(*spec.noise1_std) && *spec.noise1_std >= 0, "noise1_std must be >= 0");
    info.noise1_std = *spec.noise1_std;
  }
  if (spec.noise2_std) {
    require(std::isfinite(*spec.noise2_std) && *spec.noise2_std >= 0, "noise2_std must be >= 0");
    info.noise2_std = *spec.noise2_std;
  }
  info.fs1_hz = info.fs2_hz / info.ratio;
  info.duration_s = spec.duration_s > 0 ? spec.duration_s : default_duration_s;
  for (double& c : info.drift_poly) c *= spec.drift_scale;
  info.drift_exp_c1 *= spec.drift_scale;
  info.drift_exp_c2 *= spec.drift_scale;

  const double nyquist = 0.5 * info.fs2_hz;
  Rng sig_rng(spec.seed, kSignal);
  std::unique_ptr<Generator> g;
  if (spec.name == "paper-sec4") {
    require(std::isfinite(spec.band_hz) && spec.band_hz > 0 && spec.band_hz < nyquist,
            "band_hz must be in (0, fs2/2)");
    info.band_hz = spec.band_hz;
    g = std::make_unique<Generator>(info, spec);
    // 128 equal-amplitude tones at uniform random frequencies in (0, band] with random phases:
    // a stationary band-limited process, scaled to RMS exactly 1.
    constexpr int kTones = 128;
    for (int i = 0; i < kTones; ++i) {
      const double f = spec.band_hz * (1.0 - sig_rng.uniform());
      g->tones().add_tone(f, 1.0, kTwoPi * sig_rng.uniform(), info.fs2_hz);
    }
    g->tones().scale(1.0 / std::sqrt(g->tones().mean_square()));
  } else if (spec.name == "paper-sec5") {
    require(info.band_hz < nyquist, "fs2_hz too low for the 40 Hz tone");
    g = std::make_unique<Generator>(info, spec);
    g->tones().add_tone(40.0, 1.0, kTwoPi * sig_rng.uniform(), info.fs2_hz);  // 2 g p-p
  } else {
    // Shaft at 0.25 Hz (15 rpm) with 8 harmonics up to 2 Hz; gear mesh at 1230 Hz (50-tooth
    // pinion at 24.6 Hz) with pinion-rate sidebands; outer-race impacts at 6.1 Hz exciting a
    // 3.2 kHz resonance. Amplitudes in m/s^2.
    require(info.fs2_hz > 2.0 * 5000.0, "mine needs fs2_hz > 10 kHz (bearing resonance 3.2 kHz)");
    info.band_hz = 5000.0;
    info.quartz_corner_hz = info.fs1_hz / 4.0;
    g = std::make_unique<Generator>(info, spec);
    for (int h = 1; h <= 8; ++h) {
      g->tones().add_tone(0.25 * h, 0.3 / h, kTwoPi * sig_rng.uniform(), info.fs2_hz);
    }
    g->tones().add_tone(1230.0, 1.5, kTwoPi * sig_rng.uniform(), info.fs2_hz);
    g->tones().add_tone(1230.0 - 24.6, 0.3, kTwoPi * sig_rng.uniform(), info.fs2_hz);
    g->tones().add_tone(1230.0 + 24.6, 0.3, kTwoPi * sig_rng.uniform(), info.fs2_hz);
    g->set_impacts(6.1, 3200.0, 0.002, 4.0, 0.01, 0.3);
    g->set_quartz_filter(info.quartz_corner_hz);
    if (info.tacho_ppr > 0) g->set_rotor(spec.tacho_loss_after_s);
  }
  g->set_signal_scale(spec.signal_scale);
  return g;
}

}  // namespace vibfuse::scenarios
