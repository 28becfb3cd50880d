// Over 400 lines: one channel's indicator pipeline (configuration checks, the short window and
// its spectrum, speed, envelope) shares one state; the displacement path is displacement.cpp, the
// shared buffers and tables workspace_impl.hpp.
#include "vibfuse/indicators/engine.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <optional>
#include <stdexcept>

#include "displacement.hpp"
#include "vibfuse/outputs/history.hpp"
#include "workspace_impl.hpp"

namespace vibfuse::indicators {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kTwoPi = 2.0 * std::numbers::pi;
// |z| as sqrt(re^2 + im^2): std::abs on a complex is hypot(), whose overflow care costs more
// than the FFTs around it here (16 % of the monitoring thread), for magnitudes of m/s^2.
double magnitude(const Complex& z) {
  return std::sqrt(std::norm(z));
}

// How many of x[0..n) are not storable; the common all-good case is one branch-free pass.
std::size_t count_unstorable(const double* x, std::size_t n) {
  std::size_t bad = 0;
  for (std::size_t i = 0; i < n; ++i) bad += storable(x[i]) ? 0 : 1;
  return bad;
}
std::vector<double> hann_table(std::size_t n) {
  // Periodic Hann: its sidelobes fall at 18 dB/octave, so a strong running-speed line does not
  // leak into the velocity band edges or into the envelope band.
  std::vector<double> w(n);
  for (std::size_t i = 0; i < n; ++i) {
    w[i] = 0.5 - 0.5 * std::cos(kTwoPi * static_cast<double>(i) / static_cast<double>(n));
  }
  return w;
}

}  // namespace

std::size_t next_fast_fft_size(std::size_t n) {
  for (std::size_t m = std::max<std::size_t>(n, 2);; ++m) {
    if (m % 2 != 0) continue;
    std::size_t r = m;
    for (std::size_t p : {2U, 3U, 5U}) {
      while (r % p == 0) r /= p;
    }
    if (r == 1) return m;
  }
}

struct ChannelEngine::Impl {
  IndicatorSettings cfg;
  double fs = 0;
  std::vector<std::string> names;
  std::vector<double> values;
  EngineCounters counters;
  DefectFrequencies defects;

  std::shared_ptr<Workspace> ws_owner;  // keeps the shared workspace alive
  Workspace::Impl* ws = nullptr;
  double hop_phase = 0;

  // --- short window ---
  std::size_t n = 0, hop = 0;
  // The last n samples minus `ref`, float32 (the one copy of the raw window); oldest at ring_pos.
  // Empty with a shared history, which then holds the window (EngineOptions::history).
  std::vector<float> ring;
  const outputs::SampleHistory* history = nullptr;
  std::uint32_t history_channel = 0;
  std::int64_t block_first = 0;  // sample index of the block being pushed
  std::int64_t next_first = 0;   // after the last block pushed (push() without an index)
  std::size_t ring_pos = 0;
  double ref = 0;  // subtracted before storing; the first storable sample since reset
  bool ref_set = false;
  std::uint64_t total = 0;     // samples since reset
  std::uint64_t last_bad = 0;  // 1 + index (since reset) of the latest unstorable sample; 0: none
  std::size_t to_short = 0;    // samples until the next short window is due
  Table hann;
  double hann_sum = 0, hann_sq_sum = 0;
  std::size_t spec_bins = 0;  // n/2+1; the spectrum itself is the workspace's
  struct BinRange {
    std::size_t lo = 0, hi = 0;  // inclusive bins
  };
  BinRange velocity_bins;
  std::vector<BinRange> band_bins;
  // Order bands keep their orders: with a measured speed their bins move every window.
  struct OrderBand {
    std::size_t index = 0;  // into band_bins
    double low_order = 0, high_order = 0;
    bool valid = true;  // false: this window's speed is unknown (band reads NaN)
  };
  std::vector<OrderBand> order_bands;
  // --- shaft speed ---
  double nominal_speed = kNaN;   // configured shaft_speed_hz
  double speed = kNaN;           // in use for this window: nominal, or measured (NaN: not found)
  double external_speed = kNaN;  // from a tacho; finite: replaces speed_search
  bool speed_search = false;
  BinRange speed_bins;
  bool geometry_defects = false;  // defects from bearing geometry: they scale with the speed
  DefectFrequencies nominal_defects;
  // envelope
  bool envelope = false;
  BinRange env_bins;
  std::size_t env_m = 0;  // envelope frame length after shifting the band to 0 Hz (<= n)
  Table env_hann;
  double env_hann_sum = 0, env_hann_sq_sum = 0;
  std::size_t env_index = 0;  // position of envelope_rms in values

  std::optional<DisplacementPath> disp;  // made after the checks above it in the constructor

  Impl(const IndicatorSettings& s, double fs_hz, EngineOptions opt)
      : cfg(s),
        fs(fs_hz),
        ws_owner(std::move(opt.workspace)),
        hop_phase(opt.hop_phase),
        history(opt.history),
        history_channel(opt.history_channel) {
    if (!(fs > 0) || !std::isfinite(fs)) throw std::invalid_argument("sample rate must be > 0");
    if (!(hop_phase >= 0.0 && hop_phase < 1.0)) {
      throw std::invalid_argument("hop_phase must be in [0, 1)");
    }
    if (!ws_owner) ws_owner = std::make_shared<Workspace>();
    ws = &ws_owner->impl();
    const double nyq = fs / 2;

    n = next_fast_fft_size(static_cast<std::size_t>(std::lround(cfg.window_s * fs)));
    if (n < 64) throw std::invalid_argument("window_s holds fewer than 64 samples");
    hop = std::max<std::size_t>(1, static_cast<std::size_t>(std::lround(n * (1.0 - cfg.overlap))));
    if (history == nullptr) {
      ring.assign(n, 0.0F);
    } else if (history->capacity(history_channel) < n) {
      throw std::invalid_argument("the shared sample history holds " +
                                  std::to_string(history->capacity(history_channel)) +
                                  " samples, fewer than the window's " + std::to_string(n));
    }
    hann = ws->table({kHannTable, n, 0, 0, 0, 0}, [this] { return hann_table(n); });
    for (const double w : *hann) {
      hann_sum += w;
      hann_sq_sum += w * w;
    }
    spec_bins = n / 2 + 1;
    Workspace::Impl::grow(ws->frame, n);
    Workspace::Impl::grow(ws->spec, spec_bins);
    const double df = fs / static_cast<double>(n);
    auto bins = [&](double lo_hz, double hi_hz, const char* what) {
      if (hi_hz >= nyq) {
        throw std::invalid_argument(
            std::string(what) + ": high edge must be below fs/2 = " + std::to_string(nyq) + " Hz");
      }
      BinRange r;
      r.lo = std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(lo_hz / df)));
      r.hi = static_cast<std::size_t>(std::floor(hi_hz / df));
      if (r.hi < r.lo)
        throw std::invalid_argument(std::string(what) + ": band narrower than a bin");
      return r;
    };

    names = {"acceleration_rms_m_s2",
             "acceleration_peak_m_s2",
             "acceleration_pk2pk_m_s2",
             "crest_factor",
             "kurtosis",
             "velocity_rms_mm_s",
             "velocity_peak_mm_s",
             "displacement_pk2pk_um"};
    velocity_bins = bins(cfg.velocity_low_hz, cfg.velocity_high_hz, "velocity band");
    nominal_speed = cfg.shaft_speed_hz.value_or(kNaN);
    speed = nominal_speed;
    speed_search = cfg.speed_search.has_value();
    if (speed_search) {
      if (!std::isfinite(nominal_speed)) {
        throw std::invalid_argument("speed_search needs shaft_speed_hz");
      }
      const double tol = cfg.speed_search->tolerance;
      // The line's neighbours are needed for the interpolation: keep one bin on either side.
      speed_bins.lo = std::max<std::size_t>(
          2, static_cast<std::size_t>(std::ceil(nominal_speed * (1.0 - tol) / df)));
      speed_bins.hi = std::min(
          n / 2 - 2, static_cast<std::size_t>(std::floor(nominal_speed * (1.0 + tol) / df)));
      if (speed_bins.hi < speed_bins.lo) {
        throw std::invalid_argument("speed_search: the tolerance band around shaft_speed_hz (" +
                                    std::to_string(nominal_speed) +
                                    " Hz) holds no spectral line of this window (bins of " +
                                    std::to_string(df) + " Hz); widen tolerance or window_s");
      }
    }
    // Highest speed an order band may be computed at: its edges must stay below Nyquist there.
    const double max_speed =
        nominal_speed * (speed_search ? 1.0 + cfg.speed_search->tolerance : 1.0);
    for (const auto& b : cfg.bands) {
      double lo = 0, hi = 0;
      if (b.low_hz && b.high_hz) {
        lo = *b.low_hz;
        hi = *b.high_hz;
      } else if (b.low_order && b.high_order && cfg.shaft_speed_hz) {
        lo = *b.low_order * nominal_speed;
        hi = *b.high_order * nominal_speed;
        order_bands.push_back({band_bins.size(), *b.low_order, *b.high_order, true});
        if (speed_search)
          (void)bins(*b.low_order * max_speed, *b.high_order * max_speed,
                     ("band " + b.name + " at the highest searched speed").c_str());
      } else {
        throw std::invalid_argument("band " + b.name + ": no edges");
      }
      band_bins.push_back(bins(lo, hi, ("band " + b.name).c_str()));
      names.push_back("band_" + b.name + "_rms_m_s2");
    }

    envelope = cfg.envelope.enabled;
    if (envelope) {
      env_bins = bins(cfg.envelope.low_hz, cfg.envelope.high_hz, "envelope band");
      env_index = names.size();
      names.push_back("envelope_rms_m_s2");
      if (const auto& b = cfg.envelope.bearing) {
        if (b->balls) {
          defects =
              bearing_defect_frequencies(*b->balls, *b->ball_diameter_mm, *b->pitch_diameter_mm,
                                         b->contact_angle_deg, cfg.shaft_speed_hz.value_or(0.0));
          geometry_defects = true;
          nominal_defects = defects;
        } else {
          defects = {b->bpfo_hz.value_or(0), b->bpfi_hz.value_or(0), b->bsf_hz.value_or(0),
                     b->ftf_hz.value_or(0)};
        }
        for (const char* d : {"bpfo", "bpfi", "bsf", "ftf"}) {
          names.push_back(std::string("envelope_") + d + "_m_s2");
        }
      }
      // The envelope's magnitude does not change when the band is shifted down to 0 Hz, so the
      // analytic signal is synthesised from the band's bins only, at a rate that just holds them
      // (and the highest defect frequency): 3-4x fewer points than the full frame at 51.2 kHz.
      const double max_defect =
          std::max({defects.bpfo_hz, defects.bpfi_hz, defects.bsf_hz, defects.ftf_hz}) *
          (1.0 + cfg.envelope.tolerance) *
          (geometry_defects && speed_search ? 1.0 + cfg.speed_search->tolerance : 1.0);
      const std::size_t width = env_bins.hi - env_bins.lo + 1;
      env_m = std::min(n, next_fast_fft_size(std::max<std::size_t>(
                              {2 * width, 2 * static_cast<std::size_t>(max_defect / df) + 8, 64})));
      Workspace::Impl::grow(ws->zspec, env_m);
      Workspace::Impl::grow(ws->z, env_m);
      Workspace::Impl::grow(ws->env, env_m);
      env_hann = ws->table({kHannTable, env_m, 0, 0, 0, 0}, [this] { return hann_table(env_m); });
      for (const double w : *env_hann) {
        env_hann_sum += w;
        env_hann_sq_sum += w * w;
      }
      Workspace::Impl::grow(ws->env_spec, env_m / 2 + 1);
      Workspace::Impl::grow(ws->env_amp, env_m / 2 + 1);
    }
    values.assign(names.size(), kNaN);

    disp.emplace(cfg, fs, hop_phase, *ws);

    // Run every transform once so kissfft builds its plans and twiddles now, not on the first
    // real window (push() must not allocate).
    // With a shared workspace only the first engine of a size builds them; the buffers were
    // grown above to the largest engine's sizes.
    compute_short(true);
    disp->compute(values[kDisplacementPkPk]);
    if (ws->spec_owner == this) ws->spec_owner = nullptr;  // no window of this channel yet
    if (ws->env_owner == this) ws->env_owner = nullptr;
    reset();
    counters = EngineCounters{};
  }

  // A later engine may be allocated where this one was: it must not inherit its spectra.
  ~Impl() {
    if (ws->spec_owner == this) ws->spec_owner = nullptr;
    if (ws->env_owner == this) ws->env_owner = nullptr;
  }
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;

  void reset() {
    // The rings need no clearing: no window is computed before they have been refilled.
    total = last_bad = 0;
    ref_set = false;
    to_short = n + static_cast<std::size_t>(hop_phase * static_cast<double>(hop));
    disp->reset();
    std::fill(values.begin(), values.end(), kNaN);
    speed = speed_search ? kNaN : nominal_speed;
    ++counters.resets;
  }

  // The short-window path over a block: into the float ring in runs that end where a window is
  // due.
  void push_short(const double* x, std::size_t m, bool any_bad, PushResult& r) {
    std::size_t i = 0;
    while (i < m) {
      const std::size_t run = std::min(m - i, to_short);
      if (!ref_set) {
        for (std::size_t k = 0; k < run; ++k) {
          if (storable(x[i + k])) {
            ref = x[i + k];
            ref_set = true;
            break;
          }
        }
      }
      std::size_t done = history != nullptr ? run : 0;  // a shared history has them already
      while (done < run) {
        const std::size_t seg = std::min(run - done, n - ring_pos);
        float* dst = &ring[ring_pos];
        const double* src = x + i + done;
        const double r0 = ref;
        for (std::size_t k = 0; k < seg; ++k) dst[k] = static_cast<float>(src[k] - r0);
        ring_pos = ring_pos + seg == n ? 0 : ring_pos + seg;
        done += seg;
      }
      if (any_bad) {
        if (const std::size_t lb = last_unstorable(x + i, run); lb != 0) last_bad = total + lb;
      }
      total += run;
      to_short -= run;
      i += run;
      if (to_short > 0) continue;
      to_short = hop;
      const bool tainted = last_bad != 0 && total - last_bad < n;
      if (tainted || !compute_short(false, block_first + static_cast<std::int64_t>(i))) {
        ++(tainted ? counters.invalid_short_windows : counters.history_lost_windows);
        for (std::size_t v = 0; v < values.size(); ++v) {
          if (v != kDisplacementPkPk) values[v] = kNaN;
        }
        if (speed_search) speed = kNaN;  // not measured in this window
      }
      ++counters.short_windows;
      ++r.short_windows;
    }
  }

  PushResult push(std::span<const double> xs, std::int64_t first_index) {
    PushResult r;
    block_first = first_index;
    next_first = first_index + static_cast<std::int64_t>(xs.size());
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

  [[nodiscard]] double band_power(BinRange b, bool velocity) const {
    double sum = 0;
    const double df = fs / static_cast<double>(n);
    for (std::size_t k = b.lo; k <= b.hi; ++k) {
      double p = std::norm(ws->spec[k]);
      if (velocity) {
        const double w = kTwoPi * static_cast<double>(k) * df;
        p /= w * w;
      }
      sum += p;
    }
    // One-sided Parseval for a Hann-windowed frame: mean square = 2 sum|X|^2 / (n sum w^2).
    return 2.0 * sum / (static_cast<double>(n) * hann_sq_sum);
  }

  // The window's n samples minus ref, oldest first, into the double frame: from the ring in time
  // order ([ring_pos, n) then [0, ring_pos)), or those ending before sample index `end` from the
  // shared history (false when it no longer holds them). The warm-up reads zeros.
  bool fill_frame(double* frame, bool warm_up, std::int64_t end) {
    if (history == nullptr) {
      const std::size_t head = n - ring_pos;
      for (std::size_t i = 0; i < head; ++i) frame[i] = static_cast<double>(ring[ring_pos + i]);
      for (std::size_t i = 0; i < ring_pos; ++i) frame[head + i] = static_cast<double>(ring[i]);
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
      if (!history->read(history_channel, from + static_cast<std::int64_t>(i), k, buf.data())) {
        return false;
      }
      for (std::size_t j = 0; j < k; ++j) frame[i + j] = static_cast<double>(buf[j]) - ref;
    }
    return true;
  }

  // One short window ending before sample index `end`; false: its samples were lost.
  bool compute_short(bool warm_up, std::int64_t end = 0) {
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
    const double* w = hann->data();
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
    values[kVelocityRms] = std::sqrt(band_power(velocity_bins, true)) * 1e3;
    // The "peak" most transmitters and portable meters display is this derived one (exact for a
    // single tone); a true waveform peak would need an inverse FFT of the integrated band and a
    // taper-free stretch of the window, and is not what the ISO limits are written in anyway.
    values[kVelocityPeak] = std::numbers::sqrt2 * values[kVelocityRms];
    if (speed_search) follow_speed();
    for (std::size_t b = 0; b < band_bins.size(); ++b) {
      values[kFirstBand + b] = std::sqrt(band_power(band_bins[b], false));
    }
    for (const auto& ob : order_bands) {
      if (!ob.valid) values[kFirstBand + ob.index] = kNaN;
    }
    if (envelope) compute_envelope();
    return true;
  }

  // The shaft speed of this window: the largest line within the tolerance band around the
  // nominal speed, refined by a parabola through the log magnitudes of it and its neighbours
  // (for a Hann window the main lobe is close to a Gaussian, whose log is a parabola, so this
  // is far more exact than a parabola through the magnitudes). A maximum that is not a local
  // one (the band only holds the flank of a line outside it), or one weaker than
  // min_amplitude_m_s2 (noise always has some maximum), is no speed. Order bands and
  // bearing defect frequencies from geometry then follow the speed; without one they read NaN.
  void follow_speed() {
    const double df = fs / static_cast<double>(n);
    if (std::isfinite(external_speed)) {
      speed = external_speed;
      apply_speed(df);
      return;
    }
    const Complex* spec = ws->spec.data();
    std::size_t k = speed_bins.lo;
    for (std::size_t i = speed_bins.lo; i <= speed_bins.hi; ++i) {
      if (std::norm(spec[i]) > std::norm(spec[k])) k = i;
    }
    const double a = magnitude(spec[k - 1]), b = magnitude(spec[k]), c = magnitude(spec[k + 1]);
    speed = kNaN;
    // Sine amplitude of the peak bin (Hann coherent gain; up to 15 % low between bins).
    const double amplitude = 2.0 * b / hann_sum;
    if (amplitude >= cfg.speed_search->min_amplitude_m_s2 && a > 0 && c > 0 && b >= a && b >= c) {
      const double la = std::log(a), lb = std::log(b), lc = std::log(c);
      const double den = la - 2.0 * lb + lc;
      const double p = den < 0 ? 0.5 * (la - lc) / den : 0.0;  // in (-0.5, 0.5) bins
      const double f = (static_cast<double>(k) + p) * df;
      const double tol = cfg.speed_search->tolerance;
      if (std::abs(f - nominal_speed) <= tol * nominal_speed) speed = f;
    }
    if (!std::isfinite(speed)) ++counters.speed_not_found;
    apply_speed(df);
  }

  // Order bands and bearing defect frequencies from geometry follow this window's speed.
  void apply_speed(double df) {
    const std::size_t top = n / 2 - 1;
    for (auto& ob : order_bands) {
      ob.valid = std::isfinite(speed);
      if (!ob.valid) continue;
      BinRange r;
      r.lo =
          std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(ob.low_order * speed / df)));
      r.hi = std::min(top, static_cast<std::size_t>(std::floor(ob.high_order * speed / df)));
      ob.valid = r.hi >= r.lo;
      if (ob.valid) band_bins[ob.index] = r;
    }
    if (geometry_defects) {
      const double ratio = std::isfinite(speed) ? speed / nominal_speed : kNaN;
      defects = {nominal_defects.bpfo_hz * ratio, nominal_defects.bpfi_hz * ratio,
                 nominal_defects.bsf_hz * ratio, nominal_defects.ftf_hz * ratio};
    }
  }

  void compute_envelope() {
    // Analytic signal of the band: its positive-frequency bins, doubled, moved down by env_bins.lo
    // (a frequency shift, which leaves the magnitude alone); the inverse complex FFT is then
    // (x_band + j*Hilbert(x_band)) * e^(-j w_lo t) sampled at env_m points over the frame, and
    // its magnitude the envelope. Scale: Eigen's inverse divides by env_m, the frame's by n.
    Complex* zspec = ws->zspec.data();
    Complex* z = ws->z.data();
    double* env = ws->env.data();
    double* env_amp = ws->env_amp.data();
    const double* eh = env_hann->data();
    const std::size_t amp_bins = env_m / 2 + 1;
    std::fill(zspec, zspec + env_m, Complex{});
    const double scale = 2.0 * static_cast<double>(env_m) / static_cast<double>(n);
    for (std::size_t k = env_bins.lo; k <= env_bins.hi && k - env_bins.lo < env_m; ++k) {
      zspec[k - env_bins.lo] = scale * ws->spec[k];
    }
    ws->fft.inv(z, zspec, static_cast<Eigen::Index>(env_m));
    // The frame was Hann-tapered, so env = w * (true envelope): it is already windowed for its
    // own spectrum, and the taper is divided out of the sums below.
    double env_sum = 0;
    for (std::size_t i = 0; i < env_m; ++i) {
      env[i] = magnitude(z[i]);
      env_sum += env[i];
    }
    const double env_mean = env_sum / env_hann_sum;
    double fluct = 0;
    for (std::size_t i = 0; i < env_m; ++i) {
      const double d = env[i] - env_mean * eh[i];
      fluct += d * d;
    }
    values[env_index] = std::sqrt(fluct / env_hann_sq_sum);
    for (std::size_t i = 0; i < env_m; ++i) env[i] -= env_mean * eh[i];
    ws->fft.fwd(ws->env_spec.data(), env, static_cast<Eigen::Index>(env_m));
    for (std::size_t k = 0; k < amp_bins; ++k) {
      env_amp[k] = 2.0 * magnitude(ws->env_spec[k]) / env_hann_sum;  // sine amplitude at bin centre
    }
    ws->env_owner = this;
    if (cfg.envelope.bearing) {
      const double freqs[4] = {defects.bpfo_hz, defects.bpfi_hz, defects.bsf_hz, defects.ftf_hz};
      const double df = fs / static_cast<double>(n);
      for (std::size_t d = 0; d < 4; ++d) {
        const double f = freqs[d];
        if (!std::isfinite(f)) {  // geometry with an unknown speed this window
          values[env_index + 1 + d] = kNaN;
          continue;
        }
        const double half = std::max(df, f * cfg.envelope.tolerance);
        const auto lo = static_cast<std::size_t>(std::max(1.0, std::floor((f - half) / df)));
        const auto hi =
            std::min(amp_bins - 1, static_cast<std::size_t>(std::ceil((f + half) / df)));
        double best = lo <= hi ? 0.0 : kNaN;
        for (std::size_t k = lo; k <= hi; ++k) best = std::max(best, env_amp[k]);
        values[env_index + 1 + d] = best;
      }
    }
  }
};

Workspace::Workspace() : impl_(std::make_unique<Impl>()) {}
Workspace::~Workspace() = default;

ChannelEngine::ChannelEngine(const IndicatorSettings& settings, double fs_hz, EngineOptions options)
    : impl_(std::make_unique<Impl>(settings, fs_hz, std::move(options))) {}
ChannelEngine::~ChannelEngine() = default;
ChannelEngine::ChannelEngine(ChannelEngine&&) noexcept = default;
ChannelEngine& ChannelEngine::operator=(ChannelEngine&&) noexcept = default;

PushResult ChannelEngine::push(std::span<const double> samples) {
  return impl_->push(samples, impl_->next_first);
}
PushResult ChannelEngine::push(std::span<const double> samples, std::int64_t first_index) {
  return impl_->push(samples, first_index);
}
void ChannelEngine::reset() {
  impl_->reset();
}
const std::vector<std::string>& ChannelEngine::names() const {
  return impl_->names;
}
std::span<const double> ChannelEngine::values() const {
  return impl_->values;
}
const EngineCounters& ChannelEngine::counters() const {
  return impl_->counters;
}
std::size_t ChannelEngine::window_samples() const {
  return impl_->n;
}
std::size_t ChannelEngine::hop_samples() const {
  return impl_->hop;
}
double ChannelEngine::displacement_rate_hz() const {
  return impl_->disp->rate_hz();
}
std::size_t ChannelEngine::displacement_window_samples() const {
  return impl_->disp->window_samples();
}
double ChannelEngine::spectrum_amplitude(std::size_t k) const {
  const Impl& m = *impl_;
  return k < m.spec_bins && m.ws->spec_owner == &m ? 2.0 * magnitude(m.ws->spec[k]) / m.hann_sum
                                                   : kNaN;
}
std::size_t ChannelEngine::spectrum_bins() const {
  return impl_->spec_bins;
}
double ChannelEngine::spectrum_bin_hz() const {
  return impl_->fs / static_cast<double>(impl_->n);
}
std::span<const double> ChannelEngine::envelope_spectrum() const {
  const Impl& m = *impl_;
  if (!m.envelope || m.ws->env_owner != &m) return {};
  return {m.ws->env_amp.data(), m.env_m / 2 + 1};
}
double ChannelEngine::envelope_bin_hz() const {
  return impl_->fs / static_cast<double>(impl_->n);
}
const DefectFrequencies& ChannelEngine::defect_frequencies() const {
  return impl_->defects;
}
double ChannelEngine::shaft_speed_hz() const {
  return impl_->speed;
}
void ChannelEngine::set_external_speed(double hz) {
  impl_->external_speed = std::isfinite(hz) && hz > 0 ? hz : kNaN;
}

}  // namespace vibfuse::indicators
