// Computed order tracking (docs/orders.md, "Order tracking").
//
// Angle from pulses: between pulses s and s+1 the shaft angle is the quadratic through pulses
// s-1, s, s+1 (exact for a constant angular acceleration, the Fyfe-Munck scheme), inverted in
// closed form for the time of each angle-grid point. Resampling: a Hann-windowed sinc whose width
// follows the local output spacing, so it is also the anti-alias filter of the angle-domain rate
// at every speed (cut at 0.8 of the angle Nyquist, usable to a quarter of samples_per_rev); its
// cost per input sample is constant (2 W taps), whatever the speed.
// Over 400 lines because the resampler, the per-revolution analysis and the order spectrum share
// one state (the angle-domain ring and its times); split, that state would have to be exposed.
#include "vibfuse/orders/tracker.hpp"

#include <unsupported/Eigen/FFT>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

namespace vibfuse::orders {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kTwoPi = 2.0 * std::numbers::pi;
constexpr int kHalfWidth = 4;    // kernel half-width, output samples
constexpr double kCutoff = 0.8;  // of the angle-domain Nyquist
constexpr int kTableRes = 1024;  // kernel table points per output sample
constexpr std::size_t kPulseRing = 1024;
constexpr std::size_t kMaxResults = 4096;
constexpr double kPulseLatencyS = 2.0;  // how late pulses may come relative to the samples

std::size_t next_pow2(std::size_t n) {
  std::size_t p = 1;
  while (p < n) p <<= 1;
  return p;
}
}  // namespace

const config::Schema<TrackerSettings>& TrackerSettings::schema() {
  static const config::Schema<TrackerSettings> s = [] {
    config::Schema<TrackerSettings> t("order tracking");
    t.field("samples_per_rev", &TrackerSettings::samples_per_rev,
            {.doc = "Angle-domain points per revolution; orders up to a quarter of it are tracked "
                    "free of aliasing.",
             .min = 8,
             .max = 1024})
        .field("track_revs", &TrackerSettings::track_revs,
               {.doc = "Window of the tracked orders' amplitude and phase, revolutions (one "
                       "result per revolution).",
                .min = 2,
                .max = 256})
        .field("spectrum_revs", &TrackerSettings::spectrum_revs,
               {.doc = "Order-spectrum frame, revolutions (resolution 1/spectrum_revs order).",
                .min = 2,
                .max = 1024})
        .field("orders", &TrackerSettings::orders,
               {.doc = "Tracked orders (1 = 1x), at most 8, each <= samples_per_rev / 4."})
        .field("min_speed_hz", &TrackerSettings::min_speed_hz,
               {.doc = "Slowest tracked shaft speed, Hz (sets the signal history held).",
                .max = 1000.0,
                .positive = true})
        .check([](const TrackerSettings& v, const YAML::Node& n, const config::Context& c) {
          if (v.samples_per_rev % 2 != 0) c.error(n, "samples_per_rev must be even");
          if (v.orders.empty() || v.orders.size() > kMaxOrders)
            c.error(n, "orders: between 1 and 8 orders");
          for (double o : v.orders) {
            if (!(o > 0) || o > v.samples_per_rev / 4.0) {
              c.error(n, "orders: each in (0, samples_per_rev / 4 = " +
                             std::to_string(v.samples_per_rev / 4) + "]");
              break;
            }
          }
        });
    return t;
  }();
  return s;
}

struct OrderTracker::Impl {
  TrackerSettings cfg;
  int ppr = 1;
  double fs = 0;
  std::size_t S = 0, n_track = 0, n_spec = 0, spec_hop_revs = 1;
  double max_interval = 0;  // samples between pulses at min_speed_hz
  std::vector<double> kernel;

  // signal history
  std::vector<double> buf;
  std::size_t mask = 0;
  std::int64_t head = 0;  // next expected sample index
  std::size_t filled = 0;

  // pulses (consecutive sequence numbers)
  std::vector<Pulse> pulses;
  std::uint64_t p_first = 0, p_count = 0;  // sequence of the oldest held, how many

  // angle grid
  bool have_ref = false;
  std::uint64_t ref_seq = 0;
  std::int64_t m = 0;         // next grid index
  std::vector<double> y, ty;  // grid values and times (sample index), ring of n_spec

  std::vector<std::vector<std::complex<double>>> track_w;  // Hann * e^{-j 2 pi k i / S}
  double track_wsum = 0;
  std::vector<double> spec_hann, lin, amp;
  double spec_wsum = 0;
  std::vector<std::complex<double>> spec;
  bool have_spectrum = false;
  Eigen::FFT<double> fft;

  std::vector<Revolution> results;
  bool taken = false;
  Revolution last;
  TrackerCounters counters;

  Impl(const TrackerSettings& s, int pulses_per_rev, double fs_hz)
      : cfg(s), ppr(pulses_per_rev), fs(fs_hz) {
    if (!(fs > 0) || !std::isfinite(fs)) throw std::invalid_argument("orders: bad sample rate");
    if (ppr < 1) throw std::invalid_argument("orders: pulses_per_rev must be >= 1");
    if (cfg.samples_per_rev < 8 || cfg.samples_per_rev % 2 != 0)
      throw std::invalid_argument("orders: samples_per_rev must be even and >= 8");
    if (cfg.orders.empty() || cfg.orders.size() > kMaxOrders)
      throw std::invalid_argument("orders: between 1 and 8 orders");
    if (cfg.track_revs < 2 || cfg.spectrum_revs < 2)
      throw std::invalid_argument("orders: track_revs and spectrum_revs must be >= 2");
    if (!(cfg.min_speed_hz > 0)) throw std::invalid_argument("orders: min_speed_hz must be > 0");
    S = static_cast<std::size_t>(cfg.samples_per_rev);
    for (double o : cfg.orders) {
      if (!(o > 0) || o > static_cast<double>(S) / 4.0)
        throw std::invalid_argument("orders: order " + std::to_string(o) +
                                    " outside (0, samples_per_rev / 4]");
    }
    n_track = static_cast<std::size_t>(cfg.track_revs) * S;
    n_spec = static_cast<std::size_t>(std::max(cfg.spectrum_revs, cfg.track_revs)) * S;
    spec_hop_revs = std::max<std::size_t>(1, static_cast<std::size_t>(cfg.spectrum_revs) / 2);
    max_interval = fs / (cfg.min_speed_hz * ppr);
    const double max_dt = fs / (cfg.min_speed_hz * static_cast<double>(S));
    const auto cap = static_cast<std::size_t>(2.0 * max_interval + 2.0 * kHalfWidth * max_dt +
                                              kPulseLatencyS * fs) +
                     4096;
    buf.assign(next_pow2(cap), 0.0);
    mask = buf.size() - 1;
    pulses.assign(kPulseRing, Pulse{});
    y.assign(n_spec, 0.0);
    ty.assign(n_spec, 0.0);

    // Kernel table over x in [0, W] output samples: sinc(c x) * Hann(x / W).
    kernel.resize(static_cast<std::size_t>(kHalfWidth * kTableRes) + 2);
    for (std::size_t i = 0; i < kernel.size(); ++i) {
      const double x = static_cast<double>(i) / kTableRes;
      const double a = std::numbers::pi * kCutoff * x;
      const double sinc = x == 0 ? 1.0 : std::sin(a) / a;
      const double w =
          x >= kHalfWidth ? 0.0 : 0.5 + 0.5 * std::cos(std::numbers::pi * x / kHalfWidth);
      kernel[i] = sinc * w;
    }

    track_w.assign(cfg.orders.size(), std::vector<std::complex<double>>(n_track));
    for (std::size_t i = 0; i < n_track; ++i) {
      const double w =
          0.5 - 0.5 * std::cos(kTwoPi * static_cast<double>(i) / static_cast<double>(n_track));
      track_wsum += w;
      for (std::size_t k = 0; k < cfg.orders.size(); ++k) {
        track_w[k][i] = std::polar(
            w, -kTwoPi * cfg.orders[k] * static_cast<double>(i) / static_cast<double>(S));
      }
    }
    const std::size_t ns = static_cast<std::size_t>(cfg.spectrum_revs) * S;
    spec_hann.resize(ns);
    for (std::size_t i = 0; i < ns; ++i) {
      spec_hann[i] =
          0.5 - 0.5 * std::cos(kTwoPi * static_cast<double>(i) / static_cast<double>(ns));
      spec_wsum += spec_hann[i];
    }
    lin.assign(ns, 0.0);
    spec.assign(ns / 2 + 1, {});
    amp.assign(ns / 2 + 1, 0.0);
    fft.SetFlag(Eigen::FFT<double>::HalfSpectrum);
    fft.fwd(spec.data(), lin.data(), static_cast<Eigen::Index>(ns));  // plans now, not later
    results.reserve(kMaxResults);
    last.rev = -1;
  }

  void restart_grid() {
    have_ref = false;
    m = 0;
  }

  void clear_pulses() {
    p_count = 0;
    restart_grid();
  }

  void reset() {
    clear_pulses();
    filled = 0;
    ++counters.restarts;
  }

  void begin_push() {
    if (taken) {
      results.clear();
      taken = false;
    }
  }

  [[nodiscard]] const Pulse& pulse(std::uint64_t seq) const { return pulses[seq % kPulseRing]; }

  void add_pulse(const Pulse& p) {
    if (p_count > 0) {
      const Pulse& lp = pulse(p_first + p_count - 1);
      const bool broken = p.seq != lp.seq + 1;
      const bool too_slow = p.position - lp.position > max_interval;
      if (!(p.position > lp.position) && !broken) return;  // not after the previous: ignore
      if (broken || too_slow) {
        ++counters.restarts;
        clear_pulses();
      }
    }
    if (p_count == kPulseRing) {  // far ahead of the samples: the oldest is needed no more
      ++p_first;
      --p_count;
      if (have_ref) {  // it was (the grid had not reached it): the angle is lost
        ++counters.restarts;
        restart_grid();
      }
    }
    if (p_count == 0) p_first = p.seq;
    pulses[p.seq % kPulseRing] = p;
    ++p_count;
    if (!have_ref && p.seq % static_cast<std::uint64_t>(ppr) == 0) {
      have_ref = true;
      ref_seq = p.seq;
      m = 0;
    }
  }

  [[nodiscard]] double sample(std::int64_t k) const {
    return buf[static_cast<std::size_t>(k) & mask];
  }

  void process() {
    while (have_ref) {
      const auto num = static_cast<std::uint64_t>(m) * static_cast<std::uint64_t>(ppr);
      const std::uint64_t s = ref_seq + num / S;
      const double u = static_cast<double>(num % S) / static_cast<double>(S);
      if (s < p_first) {  // dropped from the pulse ring: cannot happen unless far behind
        ++counters.restarts;
        restart_grid();
        return;
      }
      if (s + 1 >= p_first + p_count) return;  // wait for the next pulse
      const double t0 = pulse(s).position;
      const double d1 = pulse(s + 1).position - t0;
      double tau = u * d1;
      if (s > p_first && u > 0) {
        const double d0 = t0 - pulse(s - 1).position;
        const double c = (d0 - d1) / (d0 * d1 * (d0 + d1));
        const double b = (1.0 - c * d1 * d1) / d1;
        const double disc = b * b + 4.0 * c * u;
        const double den = b + std::sqrt(std::max(0.0, disc));
        if (b > 0 && den > 0) tau = std::clamp(2.0 * u / den, 0.0, d1);
      }
      const double t = t0 + tau;
      const double dt = std::max(1.0, d1 * static_cast<double>(ppr) / static_cast<double>(S));
      const double half = kHalfWidth * dt;
      const auto lo = static_cast<std::int64_t>(std::ceil(t - half));
      const auto hi = static_cast<std::int64_t>(std::floor(t + half));
      if (filled == 0 || hi >= head) return;  // wait for the samples
      if (lo < head - static_cast<std::int64_t>(filled)) {
        // The samples this angle needs are gone: the pulses came too late (or before the
        // samples restarted). Start again from the next reference pulse.
        ++counters.late_pulses;
        if (m > 0) ++counters.restarts;  // before the first point nothing was being tracked
        while (p_count > 0 && pulse(p_first).position - kHalfWidth * dt <
                                  static_cast<double>(head - static_cast<std::int64_t>(filled))) {
          ++p_first;
          --p_count;
        }
        restart_grid();
        for (std::uint64_t q = p_first; q < p_first + p_count; ++q) {
          if (q % static_cast<std::uint64_t>(ppr) == 0) {
            have_ref = true;
            ref_seq = q;
            break;
          }
        }
        continue;
      }
      const double inv = 1.0 / dt;
      double acc = 0.0, wsum = 0.0;
      for (std::int64_t k = lo; k <= hi; ++k) {
        const double x = std::abs(static_cast<double>(k) - t) * inv * kTableRes;
        const auto i = static_cast<std::size_t>(x);
        if (i + 1 >= kernel.size()) continue;
        const double f = x - static_cast<double>(i);
        const double w = kernel[i] + f * (kernel[i + 1] - kernel[i]);
        acc += w * sample(k);
        wsum += w;
      }
      const std::size_t slot = static_cast<std::size_t>(m) % n_spec;
      y[slot] = wsum != 0 ? acc / wsum : kNaN;
      ty[slot] = t;
      ++m;
      ++counters.angle_samples;
      // Pulses before s - 1 are no longer needed for the quadratic.
      while (p_count > 2 && p_first + 1 < s) {
        ++p_first;
        --p_count;
      }
      if (static_cast<std::size_t>(m) % S == 0) {
        const auto revs = static_cast<std::size_t>(m) / S;
        if (static_cast<std::size_t>(m) >= n_track) revolution(revs);
        if (static_cast<std::size_t>(m) >= lin.size() && revs % spec_hop_revs == 0)
          spectrum_frame();
      }
    }
  }

  void revolution(std::size_t revs) {
    const std::size_t base = static_cast<std::size_t>(m) - n_track;
    for (std::size_t i = 0; i < n_track; ++i) {
      if (!std::isfinite(y[(base + i) % n_spec])) {
        ++counters.invalid_windows;
        return;
      }
    }
    Revolution r;
    r.rev = static_cast<std::int64_t>(revs);
    const double t_first = ty[base % n_spec];
    const double t_last = ty[(base + n_track - 1) % n_spec];
    r.center_index = 0.5 * (t_first + t_last);
    r.speed_hz =
        (static_cast<double>(n_track - 1) / static_cast<double>(S)) / ((t_last - t_first) / fs);
    for (std::size_t k = 0; k < cfg.orders.size(); ++k) {
      std::complex<double> x{};
      const auto& w = track_w[k];
      for (std::size_t i = 0; i < n_track; ++i) x += y[(base + i) % n_spec] * w[i];
      r.orders[k].amplitude = 2.0 * std::abs(x) / track_wsum;
      double ph = -std::arg(x) * 180.0 / std::numbers::pi;
      if (ph < 0) ph += 360.0;
      if (ph >= 360.0) ph -= 360.0;
      r.orders[k].phase_deg = ph;
    }
    last = r;
    ++counters.revolutions;
    if (results.size() < kMaxResults) results.push_back(r);
  }

  void spectrum_frame() {
    const std::size_t ns = lin.size();
    const std::size_t base = static_cast<std::size_t>(m) - ns;
    double mean = 0;
    for (std::size_t i = 0; i < ns; ++i) {
      lin[i] = y[(base + i) % n_spec];
      if (!std::isfinite(lin[i])) {
        ++counters.invalid_windows;
        return;
      }
      mean += lin[i];
    }
    mean /= static_cast<double>(ns);
    for (std::size_t i = 0; i < ns; ++i) lin[i] = (lin[i] - mean) * spec_hann[i];
    fft.fwd(spec.data(), lin.data(), static_cast<Eigen::Index>(ns));
    for (std::size_t k = 0; k < amp.size(); ++k) amp[k] = 2.0 * std::abs(spec[k]) / spec_wsum;
    have_spectrum = true;
    ++counters.spectra;
  }

  void push_samples(std::int64_t first, std::span<const double> xs) {
    begin_push();
    if (filled > 0 && first != head) reset();
    for (double x : xs) {
      buf[static_cast<std::size_t>(first) & mask] = std::isfinite(x) ? x : kNaN;
      ++first;
      if (filled < buf.size()) ++filled;
    }
    head = first;
    counters.samples += xs.size();
    process();
  }

  void push_pulses(std::span<const Pulse> ps) {
    begin_push();
    for (const Pulse& p : ps) {
      if (!std::isfinite(p.position)) continue;
      add_pulse(p);
    }
    process();
  }

  [[nodiscard]] OrderLine find_line(double lo_order, double hi_order) const {
    OrderLine line;
    if (!have_spectrum) return line;
    const double bin = 1.0 / cfg.spectrum_revs;
    const auto lo = static_cast<std::size_t>(std::max(1.0, std::ceil(lo_order / bin)));
    const auto hi = std::min(amp.size() - 2, static_cast<std::size_t>(std::floor(hi_order / bin)));
    if (hi < lo) return line;
    std::size_t k = lo;
    for (std::size_t i = lo; i <= hi; ++i) {
      if (amp[i] > amp[k]) k = i;
    }
    // Hann-window ratio of the larger neighbour to the peak: alpha = (1 + d) / (2 - d) for a
    // line d bins from the peak bin towards it, so d = (2 alpha - 1) / (1 + alpha); the peak
    // bin then reads the amplitude times sinc(d) / (1 - d^2).
    const double left = amp[k - 1], right = amp[k + 1];
    const bool towards_right = right >= left;
    const double alpha = amp[k] > 0 ? (towards_right ? right : left) / amp[k] : 0.0;
    const double d = std::clamp((2.0 * alpha - 1.0) / (1.0 + alpha), 0.0, 0.5);
    const double gain =
        d == 0 ? 1.0 : std::sin(std::numbers::pi * d) / (std::numbers::pi * d) / (1.0 - d * d);
    line.order = (static_cast<double>(k) + (towards_right ? d : -d)) * bin;
    line.amplitude = amp[k] / gain;
    return line;
  }
};

OrderTracker::OrderTracker(const TrackerSettings& settings, int pulses_per_rev, double fs_hz)
    : impl_(std::make_unique<Impl>(settings, pulses_per_rev, fs_hz)) {}
OrderTracker::~OrderTracker() = default;
OrderTracker::OrderTracker(OrderTracker&&) noexcept = default;
OrderTracker& OrderTracker::operator=(OrderTracker&&) noexcept = default;

void OrderTracker::push_pulses(std::span<const Pulse> pulses) {
  impl_->push_pulses(pulses);
}
void OrderTracker::push_samples(std::int64_t first_index, std::span<const double> samples) {
  impl_->push_samples(first_index, samples);
}
std::span<const Revolution> OrderTracker::take() {
  impl_->taken = true;
  return impl_->results;
}
void OrderTracker::reset() {
  impl_->reset();
}
std::span<const double> OrderTracker::spectrum() const {
  if (!impl_->have_spectrum) return {};
  return impl_->amp;
}
double OrderTracker::spectrum_bin_order() const {
  return 1.0 / impl_->cfg.spectrum_revs;
}
OrderLine OrderTracker::find_line(double low_order, double high_order) const {
  return impl_->find_line(low_order, high_order);
}
const TrackerSettings& OrderTracker::settings() const {
  return impl_->cfg;
}
const TrackerCounters& OrderTracker::counters() const {
  return impl_->counters;
}
const Revolution& OrderTracker::latest() const {
  return impl_->last;
}

}  // namespace vibfuse::orders
