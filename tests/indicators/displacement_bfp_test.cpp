// The displacement window stored as 16-bit block floating point (outputs/bfp.hpp, issue 14)
// against the same transform on the float32 window it replaced. The encoding's error is at most
// half a step (step = 2^(e-14) <= peak * 2^-14 of its block), roughly uniform: rms sigma_q <=
// step / sqrt(12). The transform is linear up to the peak-to-peak, which is a seminorm, so
//     |pkpk(L(x + e)) - pkpk(L x)| <= pkpk(L e) <= 2 max|L e|,
// and L on white noise of rms sigma_q gives rms sigma_q * sqrt((2/N) sum_k |G_k|^2) (Parseval;
// the Tukey window only lowers it). The bound checked is 10 times that (5 sigma each side).
// docs/indicators.md, "Displacement: its own long window", quotes the figures.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "../../outputs/indicators/src/displacement.hpp"

namespace vibfuse::indicators {

struct DisplacementPathTestAccess {
  // The displacement of a float32 window (oldest first), through the same transform.
  static double float_window_um(DisplacementPath& d, const std::vector<float>& window) {
    std::copy(window.begin(), window.end(), d.ws_.frame.begin());
    double v = 0;
    d.compute_frame(v);
    return v;
  }
  // sqrt((2/N) sum_k |G_k|^2), m per (m/s^2): rms output per rms of white input.
  static double noise_gain_m(const DisplacementPath& d) {
    double s = 0;
    for (std::size_t k = 1; k < d.gain_->size(); ++k) s += (*d.gain_)[k] * (*d.gain_)[k];
    return std::sqrt(2.0 * s / static_cast<double>(d.nd_));
  }
};

namespace {

TEST(DisplacementBfp, MatchesFloat32WindowWithinQuantisationBound) {
  constexpr double kFsBfp = 800;  // 8 x displacement_high_hz: no decimation, y = x
  const IndicatorSettings s;      // 0.1-100 Hz, 60 s window every 20 s
  Workspace::Impl ws;
  // A hop phase that puts the windows' ends off the BFP block grid (window + 0.37 hop).
  DisplacementPath d(s, kFsBfp, 0.37, ws);
  ASSERT_EQ(d.rate_hz(), kFsBfp);
  const std::size_t nd = d.window_samples();
  // 1 mm of 0.2 Hz displacement, a 1 m/s^2 50 Hz tone (it sets the blocks' steps), noise, DC.
  constexpr double kDispAmpM = 1e-3;
  const double w02 = 2 * std::numbers::pi * 0.2;
  std::mt19937 rng(14);
  std::normal_distribution<double> noise(0.0, 1e-4);  // double-integrated: ~3 um rms
  std::vector<double> x;
  EngineCounters c;
  int checked = 0;
  double peak = 0;
  while (checked < 3) {
    const double t = static_cast<double>(x.size()) / kFsBfp;
    x.push_back(0.3 - kDispAmpM * w02 * w02 * std::sin(w02 * t) +
                std::sin(2 * std::numbers::pi * 50 * t) + noise(rng));
    peak = std::max(peak, std::abs(x.back()));
    double bfp_um = 0;
    if (d.push(&x.back(), 1, false, bfp_um, c) == 0) continue;
    ASSERT_GE(x.size(), nd);
    std::vector<float> window(nd);
    for (std::size_t i = 0; i < nd; ++i) {
      window[i] = static_cast<float>(x[x.size() - nd + i] - x[0]);  // ref_: the first sample
    }
    const double float_um = DisplacementPathTestAccess::float_window_um(d, window);
    // The largest step of any block: 2^(floor(log2 peak) - 14) (peak of x - x[0] <= 2 peak).
    const double step = std::ldexp(1.0, std::ilogb(2 * peak) - 14);
    const double bound_um =
        10 * step / std::sqrt(12.0) * DisplacementPathTestAccess::noise_gain_m(d) * 1e6;
    RecordProperty("window" + std::to_string(checked) + "_diff_um",
                   std::to_string(bfp_um - float_um));
    RecordProperty("bound_um", std::to_string(bound_um));
    RecordProperty("noise_gain_m_per_m_s2",
                   std::to_string(DisplacementPathTestAccess::noise_gain_m(d)));
    EXPECT_NEAR(bfp_um, 2 * kDispAmpM * 1e6, 0.02 * 2 * kDispAmpM * 1e6);
    EXPECT_LE(std::abs(bfp_um - float_um), bound_um)
        << "window " << checked << ": BFP " << bfp_um << " um, float32 " << float_um << " um";
    // The bound itself is small against the signal, though the 50 Hz tone sets the steps.
    EXPECT_LT(bound_um, 1e-2 * float_um);
    ++checked;
  }
}

}  // namespace
}  // namespace vibfuse::indicators
