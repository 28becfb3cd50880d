// The joint estimator's design at construction (joint.hpp; docs/fusion.md, "Joint fusion"): the
// lag, the observation geometry, the quartz model's impulse response and the noise kernel.

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "joint.hpp"

namespace vibfuse::fusion::detail {
namespace {

/// Longest lag accepted, s: beyond it a smoother has nothing left to gain (the quartz response
/// has decayed) and the daemon's publish delay would be noticeable.
constexpr double kMaxLagS = 1.0;
/// Longest modelled quartz impulse response, samples (a 2nd-order corner at 1e-4 fs2 decays
/// below 1e-9 of its peak well within this).
constexpr std::size_t kMaxImpulse = 1U << 16;

[[noreturn]] void bad(const std::string& what) {
  throw std::invalid_argument("fusion: " + what);
}

/// Impulse response of the quartz-response model at fs2, until it has decayed below 1e-9 of
/// its peak for two low-rate periods; {1} for a flat quartz.
std::vector<double> impulse_response(SosCascade hq, std::int64_t r) {
  if (hq.empty()) return {1.0};
  std::vector<double> h;
  double peak = 0.0;
  std::int64_t quiet = 0;
  for (std::size_t n = 0; n < kMaxImpulse && quiet < 2 * r; ++n) {
    const double y = hq.step(n == 0 ? 1.0 : 0.0);
    h.push_back(y);
    peak = std::max(peak, std::abs(y));
    quiet = std::abs(y) < 1e-9 * peak ? quiet + 1 : 0;
  }
  h.resize(h.size() - static_cast<std::size_t>(quiet));
  return h;
}

}  // namespace

SosCascade quartz_model(const ChannelParams& p) {
  const DriftParams& d = p.drift;
  if (d.quartz_corner_hz == 0.0) return {};
  if (!(d.quartz_corner_hz > 0.0) || !(d.quartz_corner_hz < 0.5 * p.fs2_hz)) {
    bad("drift.quartz_corner_hz must be 0 (flat) or in (0, " + std::to_string(0.5 * p.fs2_hz) +
        ") Hz (got " + std::to_string(d.quartz_corner_hz) + ")");
  }
  if (d.quartz_order < 2 || d.quartz_order > 8 || d.quartz_order % 2 != 0) {
    bad("drift.quartz_order must be even, 2..8 (got " + std::to_string(d.quartz_order) + ")");
  }
  return {butterworth_lowpass(d.quartz_order, d.quartz_corner_hz, p.fs2_hz), d.quartz_order / 2};
}

std::int64_t lag_samples(const ChannelParams& p) {
  if (!std::isfinite(p.lag_s) || p.lag_s < 0.0) {
    bad("lag_s must be >= 0 s (got " + std::to_string(p.lag_s) + ")");
  }
  if (p.lag_s > kMaxLagS) {
    bad("lag_s must be at most " + std::to_string(kMaxLagS) + " s (got " + std::to_string(p.lag_s) +
        ")");
  }
  const double n = p.lag_s * p.fs2_hz;
  const auto lag = std::llround(n);
  if (std::abs(n - static_cast<double>(lag)) > 1e-6 * std::max(1.0, n)) {
    bad("lag_s must be a whole number of high-rate samples (got " + std::to_string(p.lag_s) +
        " s = " + std::to_string(n) + " samples at fs2 = " + std::to_string(p.fs2_hz) + " Hz)");
  }
  if (lag > 0 && (p.method != FusionMethod::joint || p.drift.method != DriftMethod::local_poly)) {
    bad("lag_s > 0 needs method joint with drift.method local_poly");
  }
  return lag;
}

JointDesign design_joint(const ChannelParams& p, std::int64_t lag) {
  if (p.drift.method != DriftMethod::local_poly) {
    bad("method joint estimates the drift with drift.method local_poly");
  }
  const double var_obs = p.drift.observation_var;
  const double var_meas = p.denoise.measurement_var;
  if (!(var_obs > 0.0) || !std::isfinite(var_obs)) {
    bad("drift.observation_var must be positive and finite (got " + std::to_string(var_obs) + ")");
  }
  if (!(var_meas > 0.0) || !std::isfinite(var_meas)) {
    bad("denoise.measurement_var must be positive and finite (got " + std::to_string(var_meas) +
        ")");
  }
  // sigma1^2 + sigma2^2 = observation_var, sigma2^2 = measurement_var (a smaller observation_var
  // is read as all piezo noise, as in the two-stage window observation).
  const double var2 = std::min(var_meas, var_obs);
  const double var1 = var_obs - var2;
  const SosCascade hq = quartz_model(p);
  const std::int64_t r = p.ratio;

  JointDesign d;
  const DriftObservation obs = p.drift.observation;
  d.point = obs == DriftObservation::point || (obs == DriftObservation::automatic && !hq.empty());
  // Piezo-side weights c_i, i = -half .. half, summing to 1: a point sample, or the window of
  // one low-rate period (even r: r + 1 samples, the end ones halved and shared).
  std::vector<double> c;
  if (d.point) {
    c = {1.0};
    d.t_rel = 0;
  } else {
    d.half = r / 2;
    c.assign(static_cast<std::size_t>(2 * d.half + 1), 1.0 / static_cast<double>(r));
    if (r % 2 == 0) c.front() = c.back() = 0.5 / static_cast<double>(r);
    // The quartz filter [a, 1 - 2a, a] with the window's second moment (docs/fusion.md).
    double m2 = 0.0;
    for (std::int64_t i = -d.half; i <= d.half; ++i) {
      m2 += c[static_cast<std::size_t>(i + d.half)] * static_cast<double>(i * i);
    }
    d.quartz_tap = m2 / (2.0 * static_cast<double>(r * r));
    d.t_rel = r;  // the quartz sample k1 + 1
  }
  const std::vector<double> h = impulse_response(hq, r);
  const auto nh = static_cast<std::int64_t>(h.size());
  d.settle = hq.empty() ? 0 : nh;
  const std::int64_t j_min = -d.half - (nh - 1);
  const std::int64_t j_max = d.half;
  auto kappa = [&](std::int64_t j) {
    double s = 0.0;
    for (std::int64_t i = -d.half; i <= d.half; ++i) {
      const std::int64_t n = i - j;
      if (n >= 0 && n < nh) {
        s += c[static_cast<std::size_t>(i + d.half)] * h[static_cast<std::size_t>(n)];
      }
    }
    return s;
  };
  for (std::int64_t j = j_min; j <= j_max; ++j) {
    d.piezo_lag0 += kappa(j) * kappa(j);
    d.piezo_lag1 += kappa(j) * kappa(j + r);  // the next observation, r samples later
  }
  d.var_piezo = var2 * d.piezo_lag0;
  const double a = d.quartz_tap;
  d.quartz_lag0 = d.point ? 1.0 : (1.0 - 2.0 * a) * (1.0 - 2.0 * a) + 2.0 * a * a;
  d.quartz_lag1 = d.point ? 0.0 : 2.0 * a * (1.0 - 2.0 * a);
  d.var_quartz = var1 * d.quartz_lag0;
  // Sample r k1 + j may use data up to r k1 + j + lag, and the observation is complete at
  // r k1 + t_rel: only offsets j >= t_rel - lag can be corrected.
  d.j_first = std::max(j_min, d.t_rel - lag);
  // Only the point observation cancels the vibration exactly (aliases included); the window's
  // mean and the 3-tap quartz filter differ by up to 20 % near fs1/2, and a flat quartz sees the
  // vibration above fs1/2 aliased, which no window cancels. Subtracting a share of that residue
  // would bend the signal, so the window observation corrects the drift only.
  if (d.point) {
    for (std::int64_t j = d.j_first; j <= j_max; ++j) d.noise_gain.push_back(var2 * kappa(j));
  }
  return d;
}

}  // namespace vibfuse::fusion::detail
