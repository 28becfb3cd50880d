#pragma once
// Deterministic, seeded simulated-sensor scenarios: a drift-free low-rate sensor 1 (quartz) and a
// drifting high-rate sensor 2 (piezo) observing one vibration, plus the ground truth, generated in
// chunks so that a streaming plugin can pull them forever without allocating (docs/scenarios.md).
//
// Frames. Every value is in the scenario's `unit` (paper-sec4: dimensionless, paper-sec5: g,
// mine: m/s^2). The *calibrated* sensor-2 value is true_signal + true_drift + noise2 and the
// calibrated sensor-1 value is the quartz's view of true_signal (band-limited in `mine`) + noise1.
// With output = "raw" the generator emits sensor output instead (paper-sec5: volts, through the
// sensitivity and mounting sign in ScenarioInfo); Calibration{sensitivity, 0, sign, unit_to_si}
// maps raw back to SI.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "vibfuse/config/schema.hpp"

namespace vibfuse::scenarios {

/// What to generate: a scenario name, its seed and optional overrides. Plain data, parsed from
/// settings with schema(); thread-safe to copy.
struct ScenarioSpec {
  std::string name = "paper-sec4";    ///< paper-sec4, paper-sec5 or mine
  std::uint64_t seed = 1;             ///< same seed -> bit-identical output
  double band_hz = 10.0;              ///< paper-sec4: top frequency of the random signal, Hz
  double duration_s = 0.0;            ///< nominal length, s; 0 = scenario default (the generator
                                      ///< itself never ends; this is what benches run)
  std::string output = "calibrated";  ///< "calibrated" (unit) or "raw" (sensor output)
  std::optional<double> fs2_hz;       ///< override of the high rate, Hz
  std::optional<int> ratio;           ///< override of r = fs2 / fs1
  std::optional<double> noise1_std;   ///< override of sensor-1 white-noise std, unit
  std::optional<double> noise2_std;   ///< override of sensor-2 white-noise std, unit
  double drift_scale = 1.0;           ///< multiplies the drift (0 = no drift)
  double signal_scale = 1.0;          ///< multiplies the vibration (0 = noise and drift only)
  double ramp_s = 60.0;               ///< mine-runup: duration of each run-up and coast-down, s
  /// mine-runup: the simulated tacho stops after this much signal time, s (0 = never; tests
  /// of a lost tacho).
  double tacho_loss_after_s = 0.0;

  /// Settings schema (keys as above); bounds and cross-field rules checked there.
  static const config::Schema<ScenarioSpec>& schema();
};

/// Describes a constructed scenario: rates, units, sensor models. Immutable after make().
struct ScenarioInfo {
  std::string name;
  std::string description;    ///< one line
  std::string unit;           ///< "1" (dimensionless), "g" or "m/s^2"
  double unit_to_si = 1.0;    ///< m/s^2 per unit (9.80665 for g; 1 for "1" and m/s^2)
  double fs2_hz = 0.0;        ///< sensor-2 (piezo) rate, Hz
  int ratio = 1;              ///< r = fs2 / fs1
  double fs1_hz = 0.0;        ///< sensor-1 (quartz) rate, Hz
  double duration_s = 0.0;    ///< nominal length, s (spec or scenario default)
  double band_hz = 0.0;       ///< top frequency of the vibration content, Hz
  double noise1_std = 0.0;    ///< sensor-1 white-noise std, unit
  double noise2_std = 0.0;    ///< sensor-2 white-noise std, unit
  bool raw_output = false;    ///< true when next() emits sensor output (see sensitivity/sign)
  double sensitivity1 = 1.0;  ///< sensor-1 raw output per unit (paper-sec5: 0.1 V/g)
  double sensitivity2 = 1.0;  ///< sensor-2 raw output per unit (paper-sec5: 0.05 V/g)
  double sign1 = 1.0;         ///< sensor-1 mounting sign (raw = sign * sensitivity * value)
  double sign2 = 1.0;         ///< sensor-2 mounting sign (paper-sec5: -1, opposite axes)
  /// Polynomial drift coefficients c_1..c_q (unit/s^k), empty when the drift is not polynomial.
  std::vector<double> drift_poly;
  /// Exponential drift d(t) = C1 (1 - exp(-t/T)) + C2 (eq. 19); all zero when not exponential.
  double drift_exp_c1 = 0.0;   ///< unit
  double drift_exp_c2 = 0.0;   ///< unit
  double drift_exp_t_s = 0.0;  ///< time constant T, s
  /// `mine`: corner of the quartz's 2nd-order Butterworth bandwidth limit, Hz; 0 = none.
  double quartz_corner_hz = 0.0;
  /// `mine-runup`: the variable-speed rotor (docs/scenarios.md). Speed cycle: hold low for
  /// hold_s, ramp to high over ramp_s, hold high for hold_s, ramp back down over ramp_s.
  int tacho_ppr = 0;                 ///< pulses per revolution of the simulated tacho; 0 = none
  double rotor_low_hz = 0.0;         ///< lowest shaft speed, Hz
  double rotor_high_hz = 0.0;        ///< highest shaft speed, Hz
  double rotor_ramp_s = 0.0;         ///< s
  double rotor_hold_s = 0.0;         ///< s
  double rotor_fn_hz = 0.0;          ///< natural frequency of the single-degree-of-freedom mode, Hz
  double rotor_zeta = 0.0;           ///< its damping ratio
  double rotor_peak_m_s2 = 0.0;      ///< 1x acceleration amplitude at r = 1 (quasi-steady), m/s^2
  double rotor_unbalance_deg = 0.0;  ///< angle of the unbalance after the keyphasor, degrees
};

/// Where one chunk sits on the two sample clocks.
struct ChunkIndices {
  std::int64_t first_k2 = 0;  ///< high-rate index of x2[0]
  std::int64_t first_k1 = 0;  ///< low-rate index of x1_out[0] (valid when n_x1 > 0)
  std::size_t n_x1 = 0;       ///< low-rate samples written: those k1 with r*k1 in the chunk
};

/// A running scenario generator. Not thread-safe: one owner thread. next() never allocates.
class Scenario {
 public:
  /// Builds a generator; throws std::invalid_argument on an unknown name or bad parameters.
  static std::unique_ptr<Scenario> make(const ScenarioSpec& spec);
  /// The names make() accepts.
  static std::vector<std::string> names();

  virtual ~Scenario() = default;
  [[nodiscard]] virtual const ScenarioInfo& info() const = 0;

  /// Generates the next x2.size() high-rate samples: sensor 2 (drift + noise included), the true
  /// signal and the true drift (each may be empty to skip it, else sized like x2), and the
  /// sensor-1 samples k1 with r*k1 inside the chunk into x1_out (size >= low_capacity(n)).
  /// Indices continue from the previous call, starting at 0. Throws std::invalid_argument on
  /// wrong sizes (checked once per chunk).
  virtual ChunkIndices next(std::span<double> x2, std::span<double> true_signal,
                            std::span<double> true_drift, std::span<double> x1_out) = 0;

  /// Upper bound of low-rate samples in a chunk of n high-rate samples.
  [[nodiscard]] std::size_t low_capacity(std::size_t n) const {
    return n / static_cast<std::size_t>(info().ratio) + 1;
  }
  /// High-rate index the next chunk starts at.
  [[nodiscard]] virtual std::int64_t position() const = 0;
  /// Tacho pulses of the chunks generated since the last call (positions: fractional high-rate
  /// sample indices), at most out.size(); the rest wait for the next call. 0 without a tacho.
  virtual std::size_t take_pulses(std::span<double> out) {
    (void)out;
    return 0;
  }
  /// 1x response of the mine-runup rotor at shaft speed f: acceleration amplitude (m/s^2) and
  /// phase lag behind the keyphasor (degrees in [0, 360)); the quasi-steady SDOF formula the
  /// generator uses (for tests). Zero without a rotor.
  [[nodiscard]] virtual std::pair<double, double> rotor_response(double f_hz) const {
    (void)f_hz;
    return {0.0, 0.0};
  }
};

}  // namespace vibfuse::scenarios
