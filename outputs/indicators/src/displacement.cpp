#include "displacement.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

namespace vibfuse::indicators {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kTwoPi = 2.0 * std::numbers::pi;
// Order of the CIC (cascaded boxcar) decimator of the displacement path: its nulls sit on every
// multiple of the decimated rate, which is exactly where aliases into the 0.1 Hz region come from.
constexpr int kCicOrder = 4;
// The decimated rate is at least this multiple of displacement_high_hz (aliasing margin).
constexpr double kDecimatedOversampling = 8.0;
// Order of the zero-phase Butterworth magnitude band edges of the displacement band.
constexpr int kButterworthOrder = 4;

// Butterworth magnitude responses, applied as real (zero-phase) weights in the frequency domain.
double butter_highpass(double f, double fc) {
  if (f <= 0) return 0.0;
  return 1.0 / std::sqrt(1.0 + std::pow(fc / f, 2 * kButterworthOrder));
}
double butter_lowpass(double f, double fc) {
  return 1.0 / std::sqrt(1.0 + std::pow(f / fc, 2 * kButterworthOrder));
}
}  // namespace

DisplacementPath::DisplacementPath(const IndicatorSettings& cfg, double fs_hz, double hop_phase,
                                   Workspace::Impl& ws)
    : low_hz_(cfg.displacement_low_hz),
      high_hz_(cfg.displacement_high_hz),
      fs_(fs_hz),
      hop_phase_(hop_phase),
      ws_(ws) {
  if (high_hz_ * kDecimatedOversampling > fs_) {
    throw std::invalid_argument("displacement_high_hz must be at most fs/8 = " +
                                std::to_string(fs_ / kDecimatedOversampling) + " Hz");
  }
  decim_ = std::max<std::size_t>(
      1, static_cast<std::size_t>(std::floor(fs_ / (kDecimatedOversampling * high_hz_))));
  fs_d_ = fs_ / static_cast<double>(decim_);
  cic_ = ws_.table({kCicTable, decim_, 0, 0, 0, 0}, [this] {
    std::vector<double> taps_v = {1.0};
    for (int k = 0; k < kCicOrder; ++k) {
      std::vector<double> next(taps_v.size() + decim_ - 1, 0.0);
      for (std::size_t i = 0; i < taps_v.size(); ++i) {
        for (std::size_t j = 0; j < decim_; ++j) {
          next[i + j] += taps_v[i] / static_cast<double>(decim_);
        }
      }
      taps_v = std::move(next);
    }
    return taps_v;
  });
  taps_ = cic_->size();
  hist_.assign(2 * taps_, 0.0);
  nd_ =
      next_fast_fft_size(static_cast<std::size_t>(std::lround(cfg.displacement_window_s * fs_d_)));
  hop_d_ = std::max<std::size_t>(
      1, static_cast<std::size_t>(std::lround(cfg.displacement_period_s * fs_d_)));
  blocks_ = nd_ / kBlock + 1;
  q_.assign(blocks_ * kBlock, 0);
  exp_.assign(blocks_, 0);
  Workspace::Impl::grow(ws_.frame, nd_);
  Workspace::Impl::grow(ws_.dspec, nd_ / 2 + 1);
  // Tukey window with cosine tapers on the outer sixths: they stop the circular wrap-around of
  // the FFT from injecting a step (which double integration turns into a huge low-frequency
  // error). Peak-to-peak is read only on the middle third, a sixth of the window away from the
  // tapers, because the integrator-plus-high-pass has a long impulse response (its slowest pole
  // decays as exp(-0.38 * 2 pi f_low * t)): what the taper changed must have died out there.
  tukey_ = ws_.table({kTukeyTable, nd_, 0, 0, 0, 0}, [this] {
    std::vector<double> w(nd_);
    const double taper = static_cast<double>(nd_) / 6.0;
    for (std::size_t i = 0; i < nd_; ++i) {
      const double t = static_cast<double>(std::min(i, nd_ - 1 - i));
      w[i] = t >= taper ? 1.0 : 0.5 - 0.5 * std::cos(std::numbers::pi * t / taper);
    }
    return w;
  });
  // One table per (size, input rate, decimation, band): channels of the same rate share it.
  gain_ =
      ws_.table({kDisplacementGainTable, nd_, fs_, static_cast<double>(decim_), low_hz_, high_hz_},
                [this] { return gain(); });
  reset();
}

// Frequency-domain gain: double integration (-1/w^2), the band edges, and the inverse of the
// CIC's droop (its response is known exactly, so compensating it here costs nothing).
std::vector<double> DisplacementPath::gain() const {
  std::vector<double> g(nd_ / 2 + 1, 0.0);
  const double dfd = fs_d_ / static_cast<double>(nd_);
  for (std::size_t k = 1; k < g.size(); ++k) {
    const double f = static_cast<double>(k) * dfd;
    const double w = kTwoPi * f;
    const double x = std::numbers::pi * f / fs_;
    double cic_gain = 1.0;
    if (decim_ > 1) {
      cic_gain = std::pow(
          std::sin(x * static_cast<double>(decim_)) / (static_cast<double>(decim_) * std::sin(x)),
          kCicOrder);
    }
    const double band = butter_highpass(f, low_hz_) * butter_lowpass(f, high_hz_);
    g[k] = std::abs(cic_gain) > 1e-6 ? -band / (w * w * cic_gain) : 0.0;
  }
  return g;
}

void DisplacementPath::reset() {
  // The ring needs no clearing: no window is computed before it has been refilled.
  std::fill(hist_.begin(), hist_.end(), 0.0);
  hist_pos_ = decim_phase_ = 0;
  in_total_ = in_last_bad_ = 0;
  total_ = last_bad_ = 0;
  ref_set_ = false;
  to_window_ = nd_ + static_cast<std::size_t>(hop_phase_ * static_cast<double>(hop_d_));
}

// The decimated sample of the current input position: the CIC FIR over the last `taps_` inputs
// (four partial sums, independent chains), NaN when its support holds an unstorable sample.
double DisplacementPath::decimated_sample() const {
  if (in_last_bad_ != 0 && in_total_ - in_last_bad_ < taps_) return kNaN;
  const double* h = &hist_[hist_pos_];  // oldest..newest
  const double* c = cic_->data();
  double acc[4] = {0, 0, 0, 0};
  std::size_t j = 0;
  for (; j + 4 <= taps_; j += 4) {
    for (std::size_t q = 0; q < 4; ++q) acc[q] += c[j + q] * h[j + q];
  }
  for (; j < taps_; ++j) acc[0] += c[j] * h[j];
  return (acc[0] + acc[1]) + (acc[2] + acc[3]);
}

std::uint32_t DisplacementPath::push_decimated(double y, double& value_um, EngineCounters& c) {
  if (!storable(y)) {
    last_bad_ = total_ + 1;
  } else if (!ref_set_) {
    ref_ = y;
    ref_set_ = true;
  }
  const auto at = static_cast<std::size_t>(total_ % kBlock);
  tail_[at] = static_cast<float>(y - ref_);
  ++total_;
  if (at + 1 == kBlock) {
    const auto b = static_cast<std::size_t>((total_ / kBlock - 1) % blocks_);
    exp_[b] = outputs::bfp::encode(tail_.data(), &q_[b * kBlock]);
  }
  if (--to_window_ > 0) return 0;
  to_window_ = hop_d_;
  if (last_bad_ != 0 && total_ - last_bad_ < nd_) {
    ++c.invalid_displacement_windows;
    value_um = kNaN;
  } else {
    compute(value_um);
  }
  ++c.displacement_windows;
  return 1;
}

// The inputs go into the doubled history ring in runs that end where a decimated sample is due.
std::uint32_t DisplacementPath::push(const double* x, std::size_t m, bool any_bad, double& value_um,
                                     EngineCounters& c) {
  std::uint32_t windows = 0;
  std::size_t i = 0;
  while (i < m) {
    const std::size_t run = std::min(m - i, decim_ - decim_phase_);
    std::size_t done = 0;
    while (done < run) {
      const std::size_t seg = std::min(run - done, taps_ - hist_pos_);
      double* h0 = &hist_[hist_pos_];
      double* h1 = &hist_[hist_pos_ + taps_];  // doubled: the last taps_ samples are contiguous
      const double* src = x + i + done;
      for (std::size_t k = 0; k < seg; ++k) h0[k] = h1[k] = src[k];
      hist_pos_ = hist_pos_ + seg == taps_ ? 0 : hist_pos_ + seg;
      done += seg;
    }
    if (any_bad) {
      if (const std::size_t lb = last_unstorable(x + i, run); lb != 0) {
        in_last_bad_ = in_total_ + lb;
      }
    }
    in_total_ += run;
    decim_phase_ += run;
    i += run;
    if (decim_phase_ == decim_) {
      decim_phase_ = 0;
      windows += push_decimated(decimated_sample(), value_um, c);
    }
  }
  return windows;
}

// Decodes the window into the frame, oldest first. Before the first nd_ samples (the
// constructor's warm-up) the missing ones read as 0; no real window is computed before then.
void DisplacementPath::compute(double& value_um) {
  double* dlin = ws_.frame.data();
  const std::uint64_t encoded = total_ / kBlock * kBlock;  // samples before this are in q_
  std::size_t i = 0;
  if (total_ < nd_) {
    i = nd_ - static_cast<std::size_t>(total_);
    std::fill(dlin, dlin + i, 0.0);
  }
  while (i < nd_) {
    const std::uint64_t p = total_ - nd_ + i;
    const auto k = static_cast<std::size_t>(p % kBlock);
    const std::size_t m = std::min(nd_ - i, kBlock - k);  // within one block
    if (p >= encoded) {
      for (std::size_t j = 0; j < m; ++j) dlin[i + j] = static_cast<double>(tail_[k + j]);
    } else {
      const auto b = static_cast<std::size_t>((p / kBlock) % blocks_);
      const float step = outputs::bfp::step(exp_[b]);
      const std::int16_t* q = &q_[b * kBlock + k];
      for (std::size_t j = 0; j < m; ++j) {
        dlin[i + j] = static_cast<double>(outputs::bfp::decode(q[j], step));
      }
    }
    i += m;
  }
  compute_frame(value_um);
}

void DisplacementPath::compute_frame(double& value_um) {
  double* dlin = ws_.frame.data();
  double sum = 0;
  for (std::size_t i = 0; i < nd_; ++i) sum += dlin[i];
  const double mean = sum / static_cast<double>(nd_);
  const double* w = tukey_->data();
  for (std::size_t i = 0; i < nd_; ++i) dlin[i] = (dlin[i] - mean) * w[i];
  Complex* dspec = ws_.dspec.data();
  const double* g = gain_->data();
  ws_.fft.fwd(dspec, dlin, static_cast<Eigen::Index>(nd_));
  dspec[0] = 0;
  for (std::size_t k = 1; k <= nd_ / 2; ++k) dspec[k] *= g[k];
  ws_.fft.inv(dlin, dspec, static_cast<Eigen::Index>(nd_));
  const std::size_t a = nd_ / 3, b = nd_ - nd_ / 3;
  double lo = dlin[a], hi = dlin[a];
  for (std::size_t i = a; i < b; ++i) {
    lo = std::min(lo, dlin[i]);
    hi = std::max(hi, dlin[i]);
  }
  value_um = (hi - lo) * 1e6;
}

}  // namespace vibfuse::indicators
