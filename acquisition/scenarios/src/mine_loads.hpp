#pragma once
// The `mine-loads` program, shared by the generator and by tests that compute what it should
// give. Every quantity is in SI units (s, Hz, m/s^2).

#include <memory>

#include "vibfuse/scenarios/scenario.hpp"

namespace vibfuse::scenarios::mine_loads {

inline constexpr double kLoadPeriodS = 60.0;   ///< full load for this long, then half, repeated
inline constexpr double kRampS = 4.0;          ///< speed and amplitude ramp at each change
inline constexpr double kFullSpeedHz = 24.6;   ///< pinion speed at full load
inline constexpr double kHalfSpeedHz = 16.4;   ///< pinion speed at half load
inline constexpr double kFullAmp = 0.328;      ///< pinion 1x line at full load (1.5 mm/s RMS)
inline constexpr double kHalfAmp = 0.0729;     ///< at half load (0.5 mm/s RMS)
inline constexpr double kFaultStartS = 480.0;  ///< the 2x line starts to grow (a full period)
inline constexpr double kFaultGrowth = 0.01;   ///< m/s^2 per second of full-load time

/// Load at time t: 1 full, 0 half, linear in between (ramps).
double load(double t_s);
/// Pinion speed at a load, Hz.
double speed_hz(double load);
/// Amplitude of the 2x line at t (only present while at full load), m/s^2.
double fault_amplitude(double t_s);
/// The generator (Scenario::make calls it for "mine-loads").
std::unique_ptr<Scenario> make(const ScenarioSpec& spec);

}  // namespace vibfuse::scenarios::mine_loads
