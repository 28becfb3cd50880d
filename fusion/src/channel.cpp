// Channel: validates the parameters, owns one stage 1 and one stage 2, keeps the counters.

#include "vibfuse/fusion/channel.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "joint.hpp"
#include "low_rate_pairs.hpp"
#include "vibfuse/fusion/stages.hpp"

namespace vibfuse::fusion {
namespace {

const ChannelParams& validated(const ChannelParams& p) {
  if (!(p.fs2_hz > 0.0) || !std::isfinite(p.fs2_hz)) {
    throw std::invalid_argument("fusion: fs2_hz must be positive and finite (got " +
                                std::to_string(p.fs2_hz) + ")");
  }
  if (p.ratio < 1) {
    throw std::invalid_argument("fusion: ratio must be an integer >= 1 (got " +
                                std::to_string(p.ratio) + ")");
  }
  return p;
}

/// Low-rate windows a late quartz sample can still meet (and the converse): at fs1 = 200 Hz,
/// 2.5 s, longer than the daemon's pairing history.
constexpr std::size_t kWindowRing = 512;

bool uses_observation_var(DriftMethod m) {
  return m == DriftMethod::faithful || m == DriftMethod::local_poly;
}

/// The two-stage window observation (automatic means window there).
bool observes_window(const DriftParams& d) {
  return d.observation != DriftObservation::point && d.method != DriftMethod::none;
}

/// Window geometry for ratio r: half-width h (high-rate samples) and the quartz tap a.
/// Even r: r + 1 samples, the two end ones weighted 1/2 and shared with the neighbouring
/// windows; odd r: r samples. Either way the weights sum to r and are centred on r k1. The
/// quartz filter [a, 1 - 2a, a] has the window's second moment, so both responses are
/// 1 - (2 pi f)^2 m2 / 2 + O(f^4) and the vibration cancels in the difference to that order.
struct WindowShape {
  std::int64_t half;
  double tap;
  double noise_gain;  ///< sum(w^2) / (sum w)^2: the piezo variance factor of the window mean
};

WindowShape window_shape(int r) {
  const auto h = static_cast<double>(r / 2);
  const double rr = r;
  double second_moment;  // sum(w j^2) / sum(w), high-rate samples^2
  double sum_w2;
  if (r % 2 == 0) {
    second_moment = ((h - 1.0) * h * (2.0 * h - 1.0) / 3.0 + h * h) / rr;
    sum_w2 = rr - 0.5;
  } else {
    const double ho = (rr - 1.0) / 2.0;
    second_moment = ho * (ho + 1.0) * (2.0 * ho + 1.0) / 3.0 / rr;
    sum_w2 = rr;
  }
  return {static_cast<std::int64_t>(r / 2), second_moment / (2.0 * rr * rr), sum_w2 / (rr * rr)};
}

/// Stage 1's parameters as it is built: in window mode its R is the windowed difference's.
DriftParams stage1_params(const ChannelParams& p) {
  DriftParams d = p.drift;
  if (!observes_window(d) || !uses_observation_var(d.method)) return d;
  // R1 = sigma1^2 + sigma2^2 is split with sigma2^2 = denoise.measurement_var; a tuned R1 below
  // that is read as all piezo (the share that averaging reduces), never as a negative sigma1^2.
  const double var2 = std::min(p.denoise.measurement_var, d.observation_var);
  const double var1 = d.observation_var - var2;
  const WindowShape w = window_shape(p.ratio);
  const double a = w.tap;
  d.observation_var =
      var1 * ((1.0 - 2.0 * a) * (1.0 - 2.0 * a) + 2.0 * a * a) + var2 * w.noise_gain;
  return d;
}

std::int64_t floor_mod(std::int64_t a, std::int64_t b) {
  const std::int64_t m = a % b;
  return m < 0 ? m + b : m;
}

}  // namespace

Channel::Channel(const ChannelParams& params)
    : params_(validated(params)), stage2_(make_stage2(params.denoise, params.fs2_hz)) {
  // The joint estimator is built on the local-polynomial drift model; the other stage-1 designs
  // are kept for comparison and always run in the two-stage structure.
  if (params.method == FusionMethod::joint && params.drift.method == DriftMethod::local_poly) {
    joint_ = std::make_unique<detail::Joint>(params);
    if (joint_->denoises()) {
      DenoiseParams none;
      none.method = DenoiseMethod::none;
      stage2_ = make_stage2(none, params.fs2_hz);
    }
    return;
  }
  (void)detail::lag_samples(params);  // rejects a lag without the joint method
  stage1_ = make_stage1(stage1_params(params), params.fs2_hz / params.ratio, params.ratio);
  windowed_ = observes_window(params.drift);
  if (windowed_) {
    const WindowShape w = window_shape(params.ratio);
    half_ = w.half;
    quartz_tap_ = w.tap;
    pairs_ = std::make_unique<detail::LowRatePairs>(kWindowRing, true, quartz_tap_);
    const DriftParams& d = params.drift;
    if (d.quartz_corner_hz != 0.0) {
      if (!(d.quartz_corner_hz > 0.0) || !(d.quartz_corner_hz < 0.5 * params.fs2_hz)) {
        throw std::invalid_argument("fusion: drift.quartz_corner_hz must be 0 (flat) or in (0, " +
                                    std::to_string(0.5 * params.fs2_hz) + ") Hz (got " +
                                    std::to_string(d.quartz_corner_hz) + ")");
      }
      if (d.quartz_order < 2 || d.quartz_order > 8 || d.quartz_order % 2 != 0) {
        throw std::invalid_argument("fusion: drift.quartz_order must be even, 2..8 (got " +
                                    std::to_string(d.quartz_order) + ")");
      }
      quartz_lp_ =
          SosCascade(butterworth_lowpass(d.quartz_order, d.quartz_corner_hz, params.fs2_hz),
                     d.quartz_order / 2);
    }
  }
}

Channel::~Channel() = default;
Channel::Channel(Channel&&) noexcept = default;
Channel& Channel::operator=(Channel&&) noexcept = default;

void Channel::update_low(std::int64_t k1, double x1, double x2_at_rk1) {
  if (joint_) {
    joint_->update_low(k1, x1);
    return;
  }
  if (!windowed_) {
    if (!std::isfinite(x1) || !std::isfinite(x2_at_rk1)) {
      ++stats_.rejected_samples;
      return;
    }
    apply_update(k1, x2_at_rk1 - x1);
    return;
  }
  if (!pairs_->add_quartz(k1, x1)) {
    ++stats_.rejected_samples;
    return;
  }
  observe_ready();
}

void Channel::accumulate(std::int64_t first_k2, std::span<const double> x2) {
  const std::int64_t r = params_.ratio;
  if (first_k2 != next_k2_) {  // a gap or the first block: the open window is incomplete
    acc_valid_ = false;
    quartz_primed_ = false;
    acc_pos_ = floor_mod(first_k2 + half_, r);
    acc_k1_ = (first_k2 + half_ - acc_pos_) / r;
  }
  const bool even = r % 2 == 0;
  const std::size_t n = x2.size();
  std::size_t i = 0;
  while (i < n) {
    if (acc_pos_ == 0) {
      if (even) {
        // The boundary sample r k1 - r/2 closes window k1 - 1 and opens k1, half in each.
        const double half_x = 0.5 * sum_segment(x2.data() + i, 1);
        if (acc_valid_) window_done(acc_k1_ - 1, (acc_sum_ + half_x) / static_cast<double>(r));
        acc_sum_ = half_x;
        ++i;
        acc_pos_ = 1;
      } else {
        acc_sum_ = 0.0;
      }
      acc_valid_ = true;
    }
    const std::size_t seg = std::min<std::size_t>(n - i, static_cast<std::size_t>(r - acc_pos_));
    acc_sum_ += sum_segment(x2.data() + i, seg);
    i += seg;
    acc_pos_ += static_cast<std::int64_t>(seg);
    if (acc_pos_ == r) {
      if (!even && acc_valid_) window_done(acc_k1_, acc_sum_ / static_cast<double>(r));
      acc_pos_ = 0;
      ++acc_k1_;
    }
  }
  next_k2_ = first_k2 + static_cast<std::int64_t>(n);
}

double Channel::sum_segment(const double* x, std::size_t n) {
  if (quartz_lp_.empty()) {
    // Four partial sums: a single running sum is one add-latency per sample.
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
    std::size_t j = 0;
    for (; j + 4 <= n; j += 4) {
      s0 += x[j];
      s1 += x[j + 1];
      s2 += x[j + 2];
      s3 += x[j + 3];
    }
    for (; j < n; ++j) s0 += x[j];
    return (s0 + s1) + (s2 + s3);
  }
  double sum = 0.0;
  for (std::size_t j = 0; j < n; ++j) {
    double y = x[j];
    if (!std::isfinite(y)) {  // spoils this window (stage 1 rejects it), not the filter state
      sum = std::numeric_limits<double>::quiet_NaN();
      continue;
    }
    if (!quartz_primed_) {  // steady state for this input: no transient after a gap
      quartz_lp_.prime(y);
      quartz_primed_ = true;
    }
    y = quartz_lp_.step(y);
    sum += y;
  }
  return sum;
}

void Channel::window_done(std::int64_t k1, double mean) {
  pairs_->add_observation(k1, mean);
}

void Channel::observe_ready() {
  pairs_->pair([this](std::int64_t k1, double dx) { apply_update(k1, dx); });
}

void Channel::apply_update(std::int64_t k1, double dx) {
  if (!stage1_->update(k1, dx)) {
    ++stats_.rejected_samples;
    return;
  }
  detail::record_update(stats_, *stage1_, k1, dx, params_.ratio);
}

void Channel::process(std::int64_t first_k2, std::span<const double> x2, std::span<double> out) {
  if (x2.size() != out.size()) {
    throw std::invalid_argument("fusion: process() needs out.size() == x2.size() (got " +
                                std::to_string(out.size()) + " and " + std::to_string(x2.size()) +
                                ")");
  }
  if (joint_) {
    joint_->process(first_k2, x2, out);
    // Every non-finite output was counted where it arose (a rejected input, or the lag line's
    // start or a gap); stage 2 passes it through untouched.
    const std::size_t missing = stage2_->run(out);
    joint_->stats().high_samples += x2.size() - missing;
    return;
  }
  if (windowed_) accumulate(first_k2, x2);  // before correct(): out may alias x2
  stage1_->correct(first_k2, x2, out);
  const std::size_t rejected = stage2_->run(out);
  stats_.rejected_samples += rejected;
  stats_.high_samples += x2.size() - rejected;
  // Updates from windows closed in this block take effect from the next block on, so a sample
  // is never corrected with quartz data from after it (causal, as eqs. 8-10).
  if (windowed_) observe_ready();
}

double Channel::drift_at(std::int64_t k2) const {
  return joint_ ? joint_->drift().drift_at(k2) : stage1_->drift_at(k2);
}

std::int64_t Channel::lag_samples() const {
  return joint_ ? joint_->lag() : 0;
}

void Channel::reset_denoiser() {
  if (joint_) joint_->reset_denoiser();
  stage2_->reset();
}

ChannelStats Channel::stats() const {
  return joint_ ? joint_->stats() : stats_;
}

}  // namespace vibfuse::fusion
