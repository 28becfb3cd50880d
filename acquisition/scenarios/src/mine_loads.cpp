// The `mine-loads` scenario (docs/scenarios.md): the `mine` mill with a VFD-driven pinion that
// alternates between full and half load, and a misalignment line that grows only at full load.
// For operating states and learned baselines (docs/alarms.md). Allocation happens in make().

#include <cmath>
#include <complex>
#include <memory>
#include <numbers>
#include <stdexcept>

#include "mine_loads.hpp"

namespace vibfuse::scenarios {

namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

// One phase-continuous line whose frequency and amplitude change with the load. Phase in cycles
// as a double wrapped every sample: exact enough for the hours a test runs (1e-16 relative).
struct Line {
  double phase = 0.0;
  double add(double f_hz, double amp, double dt_s) {
    phase += f_hz * dt_s;
    phase -= std::floor(phase);
    return amp * std::sin(kTwoPi * phase);
  }
};

class MineLoads final : public Scenario {
 public:
  MineLoads(std::unique_ptr<Scenario> base, const ScenarioSpec& spec) : base_(std::move(base)) {
    info_ = base_->info();
    info_.name = "mine-loads";
    info_.description =
        "mine with a VFD pinion alternating full/half load and a 2x line growing at full load";
    if (spec.duration_s <= 0) info_.duration_s = 1200.0;
    scale_ = spec.signal_scale;
    warp_ = std::tan(std::numbers::pi * info_.quartz_corner_hz / info_.fs2_hz);
  }
  const ScenarioInfo& info() const override { return info_; }
  std::int64_t position() const override { return base_->position(); }

  ChunkIndices next(std::span<double> x2, std::span<double> sig, std::span<double> drift,
                    std::span<double> x1) override {
    const std::int64_t k0 = base_->position();
    const ChunkIndices out = base_->next(x2, sig, drift, x1);
    const double dt = 1.0 / info_.fs2_hz;
    for (std::size_t i = 0; i < x2.size(); ++i) {
      const double t = static_cast<double>(k0 + static_cast<std::int64_t>(i)) * dt;
      const double load = mine_loads::load(t);  // 1 full, 0 half, ramps between
      const double f1 = mine_loads::speed_hz(load);
      const double a1 = mine_loads::kHalfAmp + load * (mine_loads::kFullAmp - mine_loads::kHalfAmp);
      // The fault grows with the time spent at full load after kFaultStartS.
      const double fault = mine_loads::fault_amplitude(t);
      const double a2 = load >= 1.0 ? fault : 0.0;
      const double v = scale_ * (one_.add(f1, a1, dt) + two_.add(2.0 * f1, a2, dt));
      x2[i] += v;
      if (!sig.empty()) sig[i] += v;
      const std::int64_t k = k0 + static_cast<std::int64_t>(i);
      // The quartz sees the lines through its bandwidth limit: the steady-state response of the
      // same 2nd-order Butterworth (bilinear, pre-warped) that `mine` applies, at each line's
      // current frequency (the speed changes slowly against the line's period).
      if (out.n_x1 > 0 && k % info_.ratio == 0) {
        const auto j = static_cast<std::size_t>(k / info_.ratio - out.first_k1);
        if (j < out.n_x1) {
          const auto h1 = quartz(f1), h2 = quartz(2.0 * f1);
          x1[j] += scale_ * (a1 * std::abs(h1) * std::sin(kTwoPi * one_.phase + std::arg(h1)) +
                             a2 * std::abs(h2) * std::sin(kTwoPi * two_.phase + std::arg(h2)));
        }
      }
    }
    return out;
  }

 private:
  std::unique_ptr<Scenario> base_;
  ScenarioInfo info_;
  /// Frequency response of the quartz's Butterworth low-pass at f: 1 / (1 - w^2 + j sqrt2 w),
  /// w = tan(pi f / fs2) / tan(pi fc / fs2) (the bilinear map of the pre-warped prototype).
  [[nodiscard]] std::complex<double> quartz(double f_hz) const {
    if (warp_ <= 0) return {1.0, 0.0};
    const double w = std::tan(std::numbers::pi * f_hz / info_.fs2_hz) / warp_;
    return 1.0 / std::complex<double>(1.0 - w * w, std::numbers::sqrt2 * w);
  }
  double scale_ = 1.0;
  double warp_ = 0.0;
  Line one_, two_;
};

}  // namespace

namespace mine_loads {

double load(double t_s) {
  const double period = 2.0 * kLoadPeriodS;
  const double u = std::fmod(t_s, period);
  // Full load first, then half; linear ramps of kRampS at each change.
  if (u < kLoadPeriodS) return u < kRampS && t_s >= period ? u / kRampS : 1.0;
  const double w = u - kLoadPeriodS;
  return w < kRampS ? 1.0 - w / kRampS : 0.0;
}

double speed_hz(double load) {
  return kHalfSpeedHz + load * (kFullSpeedHz - kHalfSpeedHz);
}

double fault_amplitude(double t_s) {
  if (t_s < kFaultStartS) return 0.0;
  // Full-load time since the start: the fault start lies at the beginning of a full period.
  const double period = 2.0 * kLoadPeriodS;
  const double since = t_s - kFaultStartS;
  const double full_periods = std::floor(since / period);
  const double in_period = std::min(since - full_periods * period, kLoadPeriodS);
  return kFaultGrowth * (full_periods * kLoadPeriodS + in_period);
}

std::unique_ptr<Scenario> make(const ScenarioSpec& spec) {
  ScenarioSpec base = spec;
  base.name = "mine";
  return std::make_unique<MineLoads>(Scenario::make(base), spec);
}

}  // namespace mine_loads

}  // namespace vibfuse::scenarios
