// The indicator engine's set-up (the settings checked against the sample rate, bins, names,
// buffers) and its public interface; the work per block is in short_window.cpp and spectrum.cpp.
#include <algorithm>
#include <stdexcept>

#include "engine_impl.hpp"
#include "vibfuse/outputs/history.hpp"

namespace vibfuse::indicators {

std::vector<double> hann_table(std::size_t n) {
  // Periodic Hann: its sidelobes fall at 18 dB/octave, so a strong running-speed line does not
  // leak into the velocity band edges or into the envelope band.
  std::vector<double> w(n);
  for (std::size_t i = 0; i < n; ++i) {
    w[i] = 0.5 - 0.5 * std::cos(kTwoPi * static_cast<double>(i) / static_cast<double>(n));
  }
  return w;
}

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

ChannelEngine::Impl::Impl(const IndicatorSettings& s, double fs_hz, EngineOptions opt)
    : cfg(s), fs(fs_hz), ws_owner(std::move(opt.workspace)), hop_phase(opt.hop_phase) {
  window.history = opt.history;
  window.history_channel = opt.history_channel;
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
  if (window.history == nullptr) {
    window.ring.assign(n, 0.0F);
  } else if (window.history->capacity(window.history_channel) < n) {
    throw std::invalid_argument("the shared sample history holds " +
                                std::to_string(window.history->capacity(window.history_channel)) +
                                " samples, fewer than the window's " + std::to_string(n));
  }
  spectrum.hann = ws->table({kHannTable, n, 0, 0, 0, 0}, [this] { return hann_table(n); });
  for (const double w : *spectrum.hann) {
    spectrum.hann_sum += w;
    spectrum.hann_sq_sum += w * w;
  }
  spectrum.bins = n / 2 + 1;
  Workspace::Impl::grow(ws->frame, n);
  Workspace::Impl::grow(ws->spec, spectrum.bins);
  const double df = fs / static_cast<double>(n);
  auto bins = [&](double lo_hz, double hi_hz, const char* what) {
    if (hi_hz >= nyq) {
      throw std::invalid_argument(
          std::string(what) + ": high edge must be below fs/2 = " + std::to_string(nyq) + " Hz");
    }
    BinRange r;
    r.lo = std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(lo_hz / df)));
    r.hi = static_cast<std::size_t>(std::floor(hi_hz / df));
    if (r.hi < r.lo) throw std::invalid_argument(std::string(what) + ": band narrower than a bin");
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
  spectrum.velocity = bins(cfg.velocity_low_hz, cfg.velocity_high_hz, "velocity band");
  shaft.nominal = cfg.shaft_speed_hz.value_or(kNaN);
  shaft.speed = shaft.nominal;
  shaft.search = cfg.speed_search.has_value();
  if (shaft.search) {
    if (!std::isfinite(shaft.nominal)) {
      throw std::invalid_argument("speed_search needs shaft_speed_hz");
    }
    const double tol = cfg.speed_search->tolerance;
    // The line's neighbours are needed for the interpolation: keep one bin on either side.
    shaft.bins.lo = std::max<std::size_t>(
        2, static_cast<std::size_t>(std::ceil(shaft.nominal * (1.0 - tol) / df)));
    shaft.bins.hi =
        std::min(n / 2 - 2, static_cast<std::size_t>(std::floor(shaft.nominal * (1.0 + tol) / df)));
    if (shaft.bins.hi < shaft.bins.lo) {
      throw std::invalid_argument("speed_search: the tolerance band around shaft_speed_hz (" +
                                  std::to_string(shaft.nominal) +
                                  " Hz) holds no spectral line of this window (bins of " +
                                  std::to_string(df) + " Hz); widen tolerance or window_s");
    }
  }
  // Highest speed an order band may be computed at: its edges must stay below Nyquist there.
  const double max_speed = shaft.nominal * (shaft.search ? 1.0 + cfg.speed_search->tolerance : 1.0);
  for (const auto& b : cfg.bands) {
    double lo = 0, hi = 0;
    if (b.low_hz && b.high_hz) {
      lo = *b.low_hz;
      hi = *b.high_hz;
    } else if (b.low_order && b.high_order && cfg.shaft_speed_hz) {
      lo = *b.low_order * shaft.nominal;
      hi = *b.high_order * shaft.nominal;
      spectrum.order_bands.push_back({spectrum.bands.size(), *b.low_order, *b.high_order, true});
      if (shaft.search)
        (void)bins(*b.low_order * max_speed, *b.high_order * max_speed,
                   ("band " + b.name + " at the highest searched speed").c_str());
    } else {
      throw std::invalid_argument("band " + b.name + ": no edges");
    }
    spectrum.bands.push_back(bins(lo, hi, ("band " + b.name).c_str()));
    names.push_back("band_" + b.name + "_rms_m_s2");
  }

  envelope.on = cfg.envelope.enabled;
  if (envelope.on) {
    envelope.bins = bins(cfg.envelope.low_hz, cfg.envelope.high_hz, "envelope band");
    envelope.index = names.size();
    names.push_back("envelope_rms_m_s2");
    if (const auto& b = cfg.envelope.bearing) {
      if (b->balls) {
        defects =
            bearing_defect_frequencies(*b->balls, *b->ball_diameter_mm, *b->pitch_diameter_mm,
                                       b->contact_angle_deg, cfg.shaft_speed_hz.value_or(0.0));
        shaft.geometry_defects = true;
        shaft.nominal_defects = defects;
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
        (shaft.geometry_defects && shaft.search ? 1.0 + cfg.speed_search->tolerance : 1.0);
    const std::size_t width = envelope.bins.hi - envelope.bins.lo + 1;
    envelope.m =
        std::min(n, next_fast_fft_size(std::max<std::size_t>(
                        {2 * width, 2 * static_cast<std::size_t>(max_defect / df) + 8, 64})));
    Workspace::Impl::grow(ws->zspec, envelope.m);
    Workspace::Impl::grow(ws->z, envelope.m);
    Workspace::Impl::grow(ws->env, envelope.m);
    envelope.hann =
        ws->table({kHannTable, envelope.m, 0, 0, 0, 0}, [this] { return hann_table(envelope.m); });
    for (const double w : *envelope.hann) {
      envelope.hann_sum += w;
      envelope.hann_sq_sum += w * w;
    }
    Workspace::Impl::grow(ws->env_spec, envelope.m / 2 + 1);
    Workspace::Impl::grow(ws->env_amp, envelope.m / 2 + 1);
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
ChannelEngine::Impl::~Impl() {
  if (ws->spec_owner == this) ws->spec_owner = nullptr;
  if (ws->env_owner == this) ws->env_owner = nullptr;
}

void ChannelEngine::Impl::reset() {
  // The rings need no clearing: no window is computed before they have been refilled.
  window.total = window.last_bad = 0;
  window.ref_set = false;
  window.to_short = n + static_cast<std::size_t>(hop_phase * static_cast<double>(hop));
  disp->reset();
  std::fill(values.begin(), values.end(), kNaN);
  shaft.speed = shaft.search ? kNaN : shaft.nominal;
  ++counters.resets;
}

Workspace::Workspace() : impl_(std::make_unique<Impl>()) {}
Workspace::~Workspace() = default;

ChannelEngine::ChannelEngine(const IndicatorSettings& settings, double fs_hz, EngineOptions options)
    : impl_(std::make_unique<Impl>(settings, fs_hz, std::move(options))) {}
ChannelEngine::~ChannelEngine() = default;
ChannelEngine::ChannelEngine(ChannelEngine&&) noexcept = default;
ChannelEngine& ChannelEngine::operator=(ChannelEngine&&) noexcept = default;

PushResult ChannelEngine::push(std::span<const double> samples) {
  return impl_->push(samples, impl_->window.next_first);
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
  return k < m.spectrum.bins && m.ws->spec_owner == &m
             ? 2.0 * magnitude(m.ws->spec[k]) / m.spectrum.hann_sum
             : kNaN;
}
std::size_t ChannelEngine::spectrum_bins() const {
  return impl_->spectrum.bins;
}
double ChannelEngine::spectrum_bin_hz() const {
  return impl_->fs / static_cast<double>(impl_->n);
}
std::span<const double> ChannelEngine::envelope_spectrum() const {
  const Impl& m = *impl_;
  if (!m.envelope.on || m.ws->env_owner != &m) return {};
  return {m.ws->env_amp.data(), m.envelope.m / 2 + 1};
}
double ChannelEngine::envelope_bin_hz() const {
  return impl_->fs / static_cast<double>(impl_->n);
}
const DefectFrequencies& ChannelEngine::defect_frequencies() const {
  return impl_->defects;
}
double ChannelEngine::shaft_speed_hz() const {
  return impl_->shaft.speed;
}
void ChannelEngine::set_external_speed(double hz) {
  impl_->shaft.external = std::isfinite(hz) && hz > 0 ? hz : kNaN;
}

}  // namespace vibfuse::indicators
