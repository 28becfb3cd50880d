// The short window: each block into the float32 ring (or the shared history), taint tracking,
// the windows' schedule, and per window the time-domain indicators and the spectrum.
#include <algorithm>
#include <array>

#include "engine_impl.hpp"
#include "vibfuse/outputs/history.hpp"

namespace vibfuse::indicators {

namespace {

// How many of x[0..n) are not storable; the common all-good case is one branch-free pass.
std::size_t count_unstorable(const double* x, std::size_t n) {
  std::size_t bad = 0;
  for (std::size_t i = 0; i < n; ++i) bad += storable(x[i]) ? 0 : 1;
  return bad;
}

}  // namespace

PushResult ChannelEngine::Impl::push(std::span<const double> xs, std::int64_t first_index) {
  PushResult r;
  window.block_first = first_index;
  window.next_first = first_index + static_cast<std::int64_t>(xs.size());
  counters.samples += xs.size();
  const std::size_t bad = count_unstorable(xs.data(), xs.size());
  if (bad > 0) {
    for (const double x : xs) counters.nonfinite_samples += std::isfinite(x) ? 0 : 1;
  }
  // The two paths are independent (each window reads its own ring and writes its own values),
  // so each takes the whole block in turn.
  push_short(xs.data(), xs.size(), bad > 0, r);
  r.displacement_windows =
      disp->push(xs.data(), xs.size(), bad > 0, values[kDisplacementPkPk], counters);
  return r;
}

// The short-window path over a block: into the float ring in runs that end where a window is
// due.
void ChannelEngine::Impl::push_short(const double* x, std::size_t m, bool any_bad, PushResult& r) {
  std::size_t i = 0;
  while (i < m) {
    const std::size_t run = std::min(m - i, window.to_short);
    if (!window.ref_set) {
      for (std::size_t k = 0; k < run; ++k) {
        if (storable(x[i + k])) {
          window.ref = x[i + k];
          window.ref_set = true;
          break;
        }
      }
    }
    std::size_t done = window.history != nullptr ? run : 0;  // a shared history has them already
    while (done < run) {
      const std::size_t seg = std::min(run - done, n - window.ring_pos);
      float* dst = &window.ring[window.ring_pos];
      const double* src = x + i + done;
      const double r0 = window.ref;
      for (std::size_t k = 0; k < seg; ++k) dst[k] = static_cast<float>(src[k] - r0);
      window.ring_pos = window.ring_pos + seg == n ? 0 : window.ring_pos + seg;
      done += seg;
    }
    if (any_bad) {
      if (const std::size_t lb = last_unstorable(x + i, run); lb != 0)
        window.last_bad = window.total + lb;
    }
    window.total += run;
    window.to_short -= run;
    i += run;
    if (window.to_short > 0) continue;
    window.to_short = hop;
    const bool tainted = window.last_bad != 0 && window.total - window.last_bad < n;
    if (tainted || !compute_short(false, window.block_first + static_cast<std::int64_t>(i))) {
      ++(tainted ? counters.invalid_short_windows : counters.history_lost_windows);
      for (std::size_t v = 0; v < values.size(); ++v) {
        if (v != kDisplacementPkPk) values[v] = kNaN;
      }
      if (shaft.search) shaft.speed = kNaN;  // not measured in this window
    }
    ++counters.short_windows;
    ++r.short_windows;
  }
}

// The window's n samples minus ref, oldest first, into the double frame: from the ring in time
// order ([ring_pos, n) then [0, ring_pos)), or those ending before sample index `end` from the
// shared history (false when it no longer holds them). The warm-up reads zeros.
bool ChannelEngine::Impl::fill_frame(double* frame, bool warm_up, std::int64_t end) {
  if (window.history == nullptr) {
    const std::size_t head = n - window.ring_pos;
    for (std::size_t i = 0; i < head; ++i)
      frame[i] = static_cast<double>(window.ring[window.ring_pos + i]);
    for (std::size_t i = 0; i < window.ring_pos; ++i)
      frame[head + i] = static_cast<double>(window.ring[i]);
    return true;
  }
  if (warm_up) {
    std::fill(frame, frame + n, 0.0);
    return true;
  }
  std::array<float, 4096> buf{};  // in slices: no window-sized copy of floats
  const std::int64_t from = end - static_cast<std::int64_t>(n);
  for (std::size_t i = 0; i < n; i += buf.size()) {
    const std::size_t k = std::min(buf.size(), n - i);
    if (!window.history->read(window.history_channel, from + static_cast<std::int64_t>(i), k,
                              buf.data())) {
      return false;
    }
    for (std::size_t j = 0; j < k; ++j) frame[i + j] = static_cast<double>(buf[j]) - window.ref;
  }
  return true;
}

// One short window ending before sample index `end`; false: its samples were lost.
bool ChannelEngine::Impl::compute_short(bool warm_up, std::int64_t end) {
  // The frame, then straight passes over it with four partial sums each (independent chains:
  // the loops run at the FPU's throughput instead of its latency).
  double* frame = ws->frame.data();
  if (!fill_frame(frame, warm_up, end)) return false;
  const std::size_t n4 = n / 4 * 4;  // n is even; the tail is at most 3 samples
  double s4[4] = {0, 0, 0, 0};
  double lo4[4] = {frame[0], frame[0], frame[0], frame[0]};
  double hi4[4] = {frame[0], frame[0], frame[0], frame[0]};
  for (std::size_t i = 0; i < n4; i += 4) {
    for (std::size_t q = 0; q < 4; ++q) {
      const double v = frame[i + q];
      s4[q] += v;
      lo4[q] = v < lo4[q] ? v : lo4[q];
      hi4[q] = v > hi4[q] ? v : hi4[q];
    }
  }
  for (std::size_t i = n4; i < n; ++i) {
    s4[0] += frame[i];
    lo4[0] = std::min(lo4[0], frame[i]);
    hi4[0] = std::max(hi4[0], frame[i]);
  }
  const double mean = ((s4[0] + s4[1]) + (s4[2] + s4[3])) / static_cast<double>(n);
  const double lo = std::min(std::min(lo4[0], lo4[1]), std::min(lo4[2], lo4[3]));
  const double hi = std::max(std::max(hi4[0], hi4[1]), std::max(hi4[2], hi4[3]));
  const double* w = spectrum.hann->data();
  double m2_4[4] = {0, 0, 0, 0}, m4_4[4] = {0, 0, 0, 0};
  for (std::size_t i = 0; i < n4; i += 4) {
    for (std::size_t q = 0; q < 4; ++q) {
      const double d = frame[i + q] - mean;
      const double d2 = d * d;
      m2_4[q] += d2;
      m4_4[q] += d2 * d2;
      frame[i + q] = d * w[i + q];
    }
  }
  for (std::size_t i = n4; i < n; ++i) {
    const double d = frame[i] - mean;
    m2_4[0] += d * d;
    m4_4[0] += d * d * d * d;
    frame[i] = d * w[i];
  }
  double m2 = (m2_4[0] + m2_4[1]) + (m2_4[2] + m2_4[3]);
  double m4 = (m4_4[0] + m4_4[1]) + (m4_4[2] + m4_4[3]);
  m2 /= static_cast<double>(n);
  m4 /= static_cast<double>(n);
  const double rms = std::sqrt(m2);
  // max |x - mean| is at one of the extremes.
  const double peak = std::max(hi - mean, mean - lo);
  values[kAccRms] = rms;
  values[kAccPeak] = peak;
  values[kAccPeakToPeak] = hi - lo;
  values[kCrestFactor] = rms > 0 ? peak / rms : kNaN;
  values[kKurtosis] = m2 > 0 ? m4 / (m2 * m2) : kNaN;

  ws->fft.fwd(ws->spec.data(), frame, static_cast<Eigen::Index>(n));
  ws->spec_owner = this;
  values[kVelocityRms] = std::sqrt(band_power(spectrum.velocity, true)) * 1e3;
  // The "peak" most transmitters and portable meters display is this derived one (exact for a
  // single tone); a true waveform peak would need an inverse FFT of the integrated band and a
  // taper-free stretch of the window, and is not what the ISO limits are written in anyway.
  values[kVelocityPeak] = std::numbers::sqrt2 * values[kVelocityRms];
  if (shaft.search) follow_speed();
  for (std::size_t b = 0; b < spectrum.bands.size(); ++b) {
    values[kFirstBand + b] = std::sqrt(band_power(spectrum.bands[b], false));
  }
  for (const auto& ob : spectrum.order_bands) {
    if (!ob.valid) values[kFirstBand + ob.index] = kNaN;
  }
  if (envelope.on) compute_envelope();
  return true;
}

}  // namespace vibfuse::indicators
