// The joint estimator at run time (joint.hpp; docs/fusion.md, "Joint fusion"); its design at
// construction is in joint_design.cpp.

#include "joint.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace vibfuse::fusion::detail {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
/// Weight of the newest squared innovation in the exponential RMS window (~100 updates).
constexpr double kInnovationAlpha = 0.01;
/// Low-rate samples a late quartz sample can still meet its piezo partner within.
constexpr std::size_t kLowRing = 512;
/// Input samples ingested between two emissions, so the rings stay bounded for any block size.
constexpr std::int64_t kPiece = 256;

[[noreturn]] void bad(const std::string& what) {
  throw std::invalid_argument("fusion: " + what);
}

std::int64_t floor_mod(std::int64_t a, std::int64_t b) {
  const std::int64_t m = a % b;
  return m < 0 ? m + b : m;
}

std::size_t pow2_at_least(std::size_t n) {
  std::size_t m = 1;
  while (m < n) m <<= 1;
  return m;
}

}  // namespace

void record_update(ChannelStats& stats, const Stage1& s1, std::int64_t k1, double dx, int ratio) {
  ++stats.low_updates;
  stats.last_observation = dx;
  const double innov = s1.last_innovation();
  stats.last_innovation = innov;
  const double ms = stats.low_updates == 1
                        ? innov * innov
                        : (1.0 - kInnovationAlpha) * stats.innovation_rms * stats.innovation_rms +
                              kInnovationAlpha * innov * innov;
  stats.innovation_rms = std::sqrt(ms);
  const std::int64_t k2 = k1 * ratio;
  stats.drift = s1.drift_at(k2);
  stats.drift_rate = s1.drift_rate_at(k2);
}

Joint::Joint(const ChannelParams& p)
    : params_(p), r_(p.ratio), lag_(lag_samples(p)), hq_(quartz_model(p)) {
  d_ = design_joint(p, lag_);
  drift_ = make_drift();
  if (!std::isfinite(p.noise_window_s) || p.noise_window_s < 0.0) {
    bad("noise_window_s must be >= 0 s (got " + std::to_string(p.noise_window_s) + ")");
  }
  noise_window_ = std::llround(p.noise_window_s * p.fs2_hz / p.ratio);
  if (p.noise == NoiseSource::automatic && noise_window_ <= 0) {
    bad("noise: auto needs noise_window_s > 0 (the window its estimates come from)");
  }
  // A flat quartz measures the vibration itself in the band: with a band to keep, the denoiser
  // takes the quartz samples too (quartz_aided.hpp). A modelled roll-off would need its states
  // in the signal model; there the piezo-only stage 2 runs after the joint correction.
  const double var1 =
      p.drift.observation_var - std::min(p.denoise.measurement_var, p.drift.observation_var);
  const auto ring = pow2_at_least(static_cast<std::size_t>(lag_ + kPiece + 2 * r_ + 2));
  var2_ = std::min(p.denoise.measurement_var, p.drift.observation_var);
  var1_ = var1;
  stats_.piezo_var_in_use = var2_;
  stats_.quartz_var_in_use = var1_;
  if (hq_.empty() && p.denoise.method == DenoiseMethod::steady_state &&
      p.denoise.signal_bandwidth_hz > 0.0 && var1 > 0.0) {
    denoiser_ = make_quartz_aided(p, var1, lag_, ring);
    if (lag_ > 0) {
      // The fixed-lag denoiser's quartz updates already carry what the quartz says about the
      // piezo's noise; the noise share of the drift observation would count it twice.
      d_.noise_gain.clear();
      scratch_.assign(static_cast<std::size_t>(kPiece), 0.0);
    }
  }
  mask_ = ring - 1;
  raw_.assign(ring, kNaN);
  filt_.assign(ring, kNaN);
  acc_.assign(ring, 0.0);
  low_ = LowRatePairs(kLowRing, !d_.point, d_.quartz_tap);
}

std::unique_ptr<Stage1> Joint::make_drift() const {
  DriftParams dp = params_.drift;
  dp.observation_var = d_.observation_var();
  return make_stage1(dp, params_.fs2_hz / params_.ratio, params_.ratio);
}

void Joint::update_low(std::int64_t k1, double x1) {
  if (!low_.add_quartz(k1, x1)) {
    ++stats_.rejected_samples;
    return;
  }
  observe_ready();
}

void Joint::mark_missing(std::int64_t from, std::int64_t to) {
  from = std::max(from, to - static_cast<std::int64_t>(raw_.size()));
  for (std::int64_t k = from; k < to; ++k) {
    const std::size_t slot = static_cast<std::size_t>(k) & mask_;
    raw_[slot] = kNaN;
    filt_[slot] = kNaN;
    acc_[slot] = 0.0;
  }
}

void Joint::restart(std::int64_t first_k2) {
  if (have_high_) {
    // The index went backwards: a new sample clock. What was pending is lost; the low-rate
    // pairing state belongs to the old clock.
    stats_.lag_lost_samples += static_cast<std::uint64_t>(next_k2_ - next_emit_);
    low_.clear();
    std::fill(acc_.begin(), acc_.end(), 0.0);
    drift_ = make_drift();  // a clock restart, not the per-sample path
  }
  if (denoiser_) denoiser_->reset();
  have_high_ = true;
  mark_missing(first_k2 - lag_, first_k2);  // the lag line starts empty
  next_emit_ = first_k2 - lag_;
  next_k2_ = valid_from_ = pushed_ = first_k2;
  hq_primed_ = false;
  phase_ = floor_mod((d_.point ? 0 : d_.half) - first_k2, r_) + 1;
}

void Joint::jump(std::int64_t first_k2) {
  // A gap: samples of the lag line whose place now falls before this block's output range are
  // lost (counted); those after it still leave in order, the gap itself comes out as NaN.
  const std::int64_t gap = first_k2 - next_k2_;
  stats_.lag_lost_samples += static_cast<std::uint64_t>(std::min(gap, lag_));
  for (std::int64_t k = next_emit_; k < std::min(next_k2_, first_k2 - lag_); ++k) {
    acc_[static_cast<std::size_t>(k) & mask_] = 0.0;  // never emitted: free the slots
  }
  mark_missing(std::max(next_k2_, first_k2 - lag_), first_k2);
  if (denoiser_) denoiser_->reset();  // its history ends at the gap
  next_emit_ = first_k2 - lag_;
  next_k2_ = valid_from_ = pushed_ = first_k2;
  hq_primed_ = false;
  phase_ = floor_mod((d_.point ? 0 : d_.half) - first_k2, r_) + 1;
}

void Joint::process(std::int64_t first_k2, std::span<const double> x2, std::span<double> out) {
  if (!have_high_ || first_k2 < next_k2_) {
    restart(first_k2);
  } else if (first_k2 > next_k2_) {
    jump(first_k2);
  }
  out_ = out;
  out_first_ = first_k2 - lag_;
  const auto n = static_cast<std::int64_t>(x2.size());
  for (std::int64_t i0 = 0; i0 < n; i0 += kPiece) {
    const std::int64_t i1 = std::min(n, i0 + kPiece);
    ingest(first_k2 + i0, x2.data() + i0, i1 - i0);
    if (smooths()) smooth(first_k2 + i0, i1 - i0);
    emit_until(next_k2_ - lag_);
  }
  out_ = {};
}

void Joint::ingest(std::int64_t k0, const double* x, std::int64_t n) {
  // Runs of samples up to the next observation point, so the per-sample loop carries no
  // bookkeeping beyond the rings and the quartz model.
  for (std::int64_t i = 0; i < n;) {
    const std::int64_t run = std::min(n - i, phase_);
    double y = 0.0;
    for (std::int64_t t = i; t < i + run; ++t) {
      const double u = x[t];
      const std::size_t slot = static_cast<std::size_t>(k0 + t) & mask_;
      raw_[slot] = u;
      y = u;
      if (!std::isfinite(u)) {
        ++stats_.rejected_samples;  // spoils the observation it falls in, not the filter state
        y = kNaN;
      } else if (!hq_.empty()) {
        if (!hq_primed_) {  // steady state for this input: no transient after a gap
          hq_.prime(u);
          hq_primed_ = true;
        }
        y = hq_.step(u);
      }
      if (!d_.point) filt_[slot] = y;
    }
    i += run;
    phase_ -= run;
    next_k2_ = k0 + i;
    if (phase_ == 0) {
      phase_ = r_;
      observation_point(k0 + i - 1, y);
    }
  }
}

void Joint::observation_point(std::int64_t k, double y) {
  // Sample r k1 (point) or the window's last sample r k1 + h.
  const std::int64_t k1 = (k - (d_.point ? 0 : d_.half)) / r_;
  // Nothing is observed while the quartz model settles after a (re)start, or from a window
  // that started inside a gap.
  const std::int64_t from = k - 2 * d_.half;
  if (from < valid_from_ + d_.settle) return;
  double p = y;
  if (!d_.point) {
    const bool even = r_ % 2 == 0;
    double sum = 0.0;
    for (std::int64_t j = from; j <= k; ++j) {
      const double w = even && (j == from || j == k) ? 0.5 : 1.0;
      sum += w * filt_[static_cast<std::size_t>(j) & mask_];
    }
    p = sum / static_cast<double>(r_);
  }
  low_.add_observation(k1, p);
  observe_ready();
}

void Joint::observe_ready() {
  low_.pair([this](std::int64_t k, double dx) {
    // Samples that may not see this observation (more than the lag before it) leave first.
    emit_until(r_ * k + d_.t_rel - lag_);
    apply(k, dx);
  });
}

void Joint::apply(std::int64_t k1, double o) {
  if (!drift_->update(k1, o)) {
    ++stats_.rejected_samples;
    return;
  }
  record_update(stats_, *drift_, k1, o, params_.ratio);
  if (noise_window_ > 0) estimate_noise(k1);
  const double s = drift_->last_innovation_var();
  if (d_.noise_gain.empty() || !(s > 0.0)) return;
  const double scale = drift_->last_innovation() / s;
  const std::int64_t base = r_ * k1 + d_.j_first;
  const std::int64_t lo = std::max({next_emit_, valid_from_, base});
  const std::int64_t hi =
      std::min(base + static_cast<std::int64_t>(d_.noise_gain.size()), next_k2_);
  for (std::int64_t k = lo; k < hi; ++k) {
    acc_[static_cast<std::size_t>(k) & mask_] +=
        d_.noise_gain[static_cast<std::size_t>(k - base)] * scale;
  }
}

void Joint::estimate_noise(std::int64_t k1) {
  // The observation noise is not white across observations: one observation's piezo kernel
  // overlaps the next one's (the quartz model's impulse response, or the window's shared end
  // sample) and the 3-tap quartz filter overlaps too. Its covariances at lags 0 and 1 are
  // s2 (piezo_lag0, piezo_lag1) + s1 (quartz_lag0, quartz_lag1); the innovations show the same
  // (the drift's bandwidth is far below fs1, so it takes out only a sliver of either), plus the
  // drift's own predicted variance h P h' at lag 0.
  const double e = drift_->last_innovation();
  const double hph = drift_->last_innovation_var() - d_.observation_var();
  noise_s0_ += e * e;
  noise_hph_ += hph;
  ++noise_n_;
  if (prev_k1_ == k1 - 1) {
    noise_s1_ += e * prev_innov_;
    ++noise_n1_;
  }
  prev_innov_ = e;
  prev_k1_ = k1;
  if (noise_n_ < noise_window_) return;
  const double c0 = noise_s0_ / static_cast<double>(noise_n_) -
                    std::max(0.0, noise_hph_ / static_cast<double>(noise_n_));
  const double c1 = noise_n1_ > 0 ? noise_s1_ / static_cast<double>(noise_n1_) : 0.0;
  // [p0 q0; p1 q1] [s2; s1] = [c0; c1]
  const double det = d_.piezo_lag0 * d_.quartz_lag1 - d_.quartz_lag0 * d_.piezo_lag1;
  if (std::abs(det) > 1e-12 * d_.piezo_lag0 * d_.quartz_lag0) {
    const double v2 = (c0 * d_.quartz_lag1 - d_.quartz_lag0 * c1) / det;
    const double v1 = (d_.piezo_lag0 * c1 - d_.piezo_lag1 * c0) / det;
    const double fs2 = params_.fs2_hz, fs1 = params_.fs2_hz / params_.ratio;
    stats_.noise_density_piezo = v2 > 0.0 ? std::sqrt(2.0 * v2 / fs2) : 0.0;
    stats_.noise_density_quartz = v1 > 0.0 ? std::sqrt(2.0 * v1 / fs1) : 0.0;
    if (params_.noise == NoiseSource::automatic) adopt_noise(v2, v1);
  }
  noise_n_ = noise_n1_ = 0;
  noise_s0_ = noise_s1_ = noise_hph_ = 0.0;
}

void Joint::smooth(std::int64_t k0, std::int64_t n) {
  // Drift-corrected with the newest drift estimate (the one a causal chain would use) and fed
  // to the fixed-lag denoiser, which keeps the lag line's estimates itself.
  const std::span<double> x = std::span(scratch_).first(static_cast<std::size_t>(n));
  for (std::int64_t t = 0; t < n; ++t) {
    x[static_cast<std::size_t>(t)] = raw_[static_cast<std::size_t>(k0 + t) & mask_];
  }
  drift_->correct(k0, x, x);
  denoiser_->push(k0, x, low_.quartz());
  pushed_ = k0 + n;
}

void Joint::adopt_noise(double v2, double v1) {
  // Densities that moved by more than the tolerance (10 %) from those in use replace them: the
  // drift filter's R and the piezo-noise share (both linear in the variances), and the
  // band-limited denoiser's gains (its periodic Riccati iteration, warm-started, at this window
  // boundary; no allocation; cost in docs/fusion.md).
  constexpr double kTolerance = 0.1;
  if (!(v2 > 0.0) || !(v1 > 0.0)) return;
  const auto moved = [](double v, double in_use) {
    return !(in_use > 0.0) || std::abs(std::sqrt(v / in_use) - 1.0) > kTolerance;
  };
  if (!moved(v2, var2_) && !moved(v1, var1_)) return;
  const double scale = var2_ > 0.0 ? v2 / var2_ : 0.0;
  for (double& g : d_.noise_gain) g *= scale;
  var2_ = v2;
  var1_ = v1;
  d_.var_piezo = v2 * d_.piezo_lag0;
  d_.var_quartz = v1 * d_.quartz_lag0;
  drift_->set_observation_var(d_.observation_var());
  if (denoiser_) denoiser_->retune(v2, v1);  // false: keeps the gains in use
  stats_.piezo_var_in_use = v2;
  stats_.quartz_var_in_use = v1;
  ++stats_.noise_adoptions;
}

void Joint::emit_until(std::int64_t end) {
  if (out_.empty()) return;
  end = std::min(end, next_k2_ - lag_);
  if (smooths()) end = std::min(end, pushed_ - lag_);  // its lag line is complete up to there
  while (next_emit_ < end) {
    const std::size_t slot = static_cast<std::size_t>(next_emit_) & mask_;
    const std::size_t run =
        std::min(static_cast<std::size_t>(end - next_emit_), raw_.size() - slot);
    const std::span<double> o =
        out_.subspan(static_cast<std::size_t>(next_emit_ - out_first_), run);
    if (smooths()) {
      denoiser_->take(next_emit_, o);
      for (std::size_t t = 0; t < run; ++t) {
        if (std::isnan(raw_[slot + t])) o[t] = kNaN;  // a gap or a rejected sample
      }
      next_emit_ += static_cast<std::int64_t>(run);
      continue;
    }
    std::copy_n(raw_.data() + slot, run, o.data());
    drift_->correct(next_emit_, o, o);
    // Reading a correction frees its slot for the index that will reuse it.
    double* acc = acc_.data() + slot;
    for (std::size_t t = 0; t < run; ++t) {
      o[t] -= acc[t];
      acc[t] = 0.0;
    }
    if (denoiser_) denoiser_->run(next_emit_, o, low_.quartz());
    next_emit_ += static_cast<std::int64_t>(run);
  }
}

}  // namespace vibfuse::fusion::detail
