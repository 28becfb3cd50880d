#include "vibfuse/indicators/engine.hpp"

// Eigen's FFT module with its default kissfft backend: header-only, MPL2 like the rest of Eigen,
// mixed-radix (any size with small factors), no FFTW (GPL) to license.
#include <unsupported/Eigen/FFT>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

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

using Complex = std::complex<double>;

// Butterworth magnitude responses, applied as real (zero-phase) weights in the frequency domain.
double butter_highpass(double f, double fc) {
  if (f <= 0) return 0.0;
  return 1.0 / std::sqrt(1.0 + std::pow(fc / f, 2 * kButterworthOrder));
}
double butter_lowpass(double f, double fc) {
  return 1.0 / std::sqrt(1.0 + std::pow(f / fc, 2 * kButterworthOrder));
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

  Eigen::FFT<double> fft;  // HalfSpectrum for real transforms; complex ones are unaffected

  // --- short window ---
  std::size_t n = 0, hop = 0;
  std::vector<double> ring;  // last n samples (NaN kept as NaN)
  std::size_t ring_pos = 0, ring_filled = 0, since_hop = 0, ring_nonfinite = 0;
  std::vector<double> lin, tapered, hann;
  double hann_sum = 0, hann_sq_sum = 0;
  std::vector<Complex> spec;  // n/2+1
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
  std::vector<Complex> zspec, z;
  std::vector<double> env, env_amp, env_hann;
  double env_hann_sum = 0, env_hann_sq_sum = 0;
  std::vector<Complex> env_spec;
  std::size_t env_index = 0;  // position of envelope_rms in values

  // --- displacement path ---
  std::size_t decim = 1;  // decimation factor D
  double fs_d = 0;
  std::vector<double> cic;   // FIR taps of the CIC, normalised to unit DC gain
  std::vector<double> hist;  // doubled history ring of cic.size() samples
  std::size_t hist_pos = 0, decim_phase = 0, taint = 0;
  double last_finite = 0;
  std::size_t nd = 0, hop_d = 0;
  std::vector<double> dring;
  std::size_t dring_pos = 0, dring_filled = 0, dsince_hop = 0, dring_nonfinite = 0;
  std::vector<double> dlin, tukey, dgain;
  std::vector<Complex> dspec;

  Impl(const IndicatorSettings& s, double fs_hz) : cfg(s), fs(fs_hz) {
    if (!(fs > 0) || !std::isfinite(fs)) throw std::invalid_argument("sample rate must be > 0");
    const double nyq = fs / 2;
    fft.SetFlag(Eigen::FFT<double>::HalfSpectrum);

    n = next_fast_fft_size(static_cast<std::size_t>(std::lround(cfg.window_s * fs)));
    if (n < 64) throw std::invalid_argument("window_s holds fewer than 64 samples");
    hop = std::max<std::size_t>(1, static_cast<std::size_t>(std::lround(n * (1.0 - cfg.overlap))));
    ring.assign(n, 0.0);
    lin.assign(n, 0.0);
    tapered.assign(n, 0.0);
    hann.resize(n);
    // Periodic Hann: its sidelobes fall at 18 dB/octave, so a strong running-speed line does not
    // leak into the velocity band edges or into the envelope band.
    for (std::size_t i = 0; i < n; ++i) {
      hann[i] = 0.5 - 0.5 * std::cos(kTwoPi * static_cast<double>(i) / static_cast<double>(n));
      hann_sum += hann[i];
      hann_sq_sum += hann[i] * hann[i];
    }
    spec.assign(n / 2 + 1, Complex{});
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
      zspec.assign(env_m, Complex{});
      z.assign(env_m, Complex{});
      env.assign(env_m, 0.0);
      env_hann.resize(env_m);
      for (std::size_t i = 0; i < env_m; ++i) {
        env_hann[i] =
            0.5 - 0.5 * std::cos(kTwoPi * static_cast<double>(i) / static_cast<double>(env_m));
        env_hann_sum += env_hann[i];
        env_hann_sq_sum += env_hann[i] * env_hann[i];
      }
      env_spec.assign(env_m / 2 + 1, Complex{});
      env_amp.assign(env_m / 2 + 1, 0.0);
    }
    values.assign(names.size(), kNaN);

    // Displacement path: CIC decimation to >= 8x the band's high edge, then a long window.
    if (cfg.displacement_high_hz * kDecimatedOversampling > fs) {
      throw std::invalid_argument("displacement_high_hz must be at most fs/8 = " +
                                  std::to_string(fs / kDecimatedOversampling) + " Hz");
    }
    decim = std::max<std::size_t>(
        1, static_cast<std::size_t>(
               std::floor(fs / (kDecimatedOversampling * cfg.displacement_high_hz))));
    fs_d = fs / static_cast<double>(decim);
    cic = {1.0};
    for (int k = 0; k < kCicOrder; ++k) {
      std::vector<double> next(cic.size() + decim - 1, 0.0);
      for (std::size_t i = 0; i < cic.size(); ++i) {
        for (std::size_t j = 0; j < decim; ++j) next[i + j] += cic[i] / static_cast<double>(decim);
      }
      cic = std::move(next);
    }
    hist.assign(2 * cic.size(), 0.0);
    nd =
        next_fast_fft_size(static_cast<std::size_t>(std::lround(cfg.displacement_window_s * fs_d)));
    hop_d = std::max<std::size_t>(
        1, static_cast<std::size_t>(std::lround(cfg.displacement_period_s * fs_d)));
    dring.assign(nd, 0.0);
    dlin.assign(nd, 0.0);
    dspec.assign(nd / 2 + 1, Complex{});
    // Tukey window with cosine tapers on the outer sixths: they stop the circular wrap-around of
    // the FFT from injecting a step (which double integration turns into a huge low-frequency
    // error). Peak-to-peak is read only on the middle third, a sixth of the window away from the
    // tapers, because the integrator-plus-high-pass has a long impulse response (its slowest pole
    // decays as exp(-0.38 * 2 pi f_low * t)): what the taper changed must have died out there.
    tukey.resize(nd);
    const double taper = static_cast<double>(nd) / 6.0;
    for (std::size_t i = 0; i < nd; ++i) {
      const double t = static_cast<double>(std::min(i, nd - 1 - i));
      tukey[i] = t >= taper ? 1.0 : 0.5 - 0.5 * std::cos(std::numbers::pi * t / taper);
    }
    // Frequency-domain gain: double integration (-1/w^2), the band edges, and the inverse of the
    // CIC's droop (its response is known exactly, so compensating it here costs nothing).
    dgain.assign(nd / 2 + 1, 0.0);
    const double dfd = fs_d / static_cast<double>(nd);
    for (std::size_t k = 1; k < dgain.size(); ++k) {
      const double f = static_cast<double>(k) * dfd;
      const double w = kTwoPi * f;
      const double x = std::numbers::pi * f / fs;
      double cic_gain = 1.0;
      if (decim > 1) {
        cic_gain = std::pow(
            std::sin(x * static_cast<double>(decim)) / (static_cast<double>(decim) * std::sin(x)),
            kCicOrder);
      }
      const double band =
          butter_highpass(f, cfg.displacement_low_hz) * butter_lowpass(f, cfg.displacement_high_hz);
      dgain[k] = std::abs(cic_gain) > 1e-6 ? -band / (w * w * cic_gain) : 0.0;
    }

    // Run every transform once so kissfft builds its plans and twiddles now, not on the first
    // real window (push() must not allocate).
    compute_short();
    compute_displacement();
    reset();
    counters = EngineCounters{};
  }

  void reset() {
    std::fill(ring.begin(), ring.end(), 0.0);
    ring_pos = ring_filled = since_hop = ring_nonfinite = 0;
    std::fill(hist.begin(), hist.end(), 0.0);
    hist_pos = decim_phase = taint = 0;
    last_finite = 0;
    std::fill(dring.begin(), dring.end(), 0.0);
    dring_pos = dring_filled = dsince_hop = dring_nonfinite = 0;
    std::fill(values.begin(), values.end(), kNaN);
    speed = speed_search ? kNaN : nominal_speed;
    ++counters.resets;
  }

  void push_displacement(double x) {
    if (!std::isfinite(x)) {
      x = last_finite;  // hold, and taint every output whose FIR support holds this sample
      taint = cic.size();
    } else {
      last_finite = x;
    }
    const std::size_t l = cic.size();
    hist[hist_pos] = x;
    hist[hist_pos + l] = x;  // doubled ring: the last l samples are always contiguous
    hist_pos = (hist_pos + 1) % l;
    const bool tainted = taint > 0;
    if (taint > 0) --taint;
    if (++decim_phase < decim) return;
    decim_phase = 0;
    // hist[hist_pos .. hist_pos+l-1] is oldest..newest; the CIC taps are symmetric.
    const double* h = &hist[hist_pos];
    double y = 0;
    for (std::size_t j = 0; j < l; ++j) y += cic[j] * h[j];
    if (tainted) y = kNaN;
    if (!std::isfinite(dring[dring_pos])) --dring_nonfinite;
    if (!std::isfinite(y)) ++dring_nonfinite;
    dring[dring_pos] = y;
    dring_pos = (dring_pos + 1) % nd;
    if (dring_filled < nd) ++dring_filled;
    ++dsince_hop;
  }

  PushResult push(std::span<const double> xs) {
    PushResult r;
    for (double x : xs) {
      ++counters.samples;
      if (!std::isfinite(x)) {
        ++counters.nonfinite_samples;
        x = kNaN;
      }
      if (!std::isfinite(ring[ring_pos])) --ring_nonfinite;
      if (!std::isfinite(x)) ++ring_nonfinite;
      ring[ring_pos] = x;
      ring_pos = (ring_pos + 1) % n;
      if (ring_filled < n) ++ring_filled;
      ++since_hop;
      if (ring_filled == n && since_hop >= hop) {
        since_hop = 0;
        if (ring_nonfinite > 0) {
          ++counters.invalid_short_windows;
          for (std::size_t i = 0; i < values.size(); ++i) {
            if (i != kDisplacementPkPk) values[i] = kNaN;
          }
          if (speed_search) speed = kNaN;  // not measured in this window
        } else {
          compute_short();
        }
        ++counters.short_windows;
        ++r.short_windows;
      }
      push_displacement(x);
      if (dring_filled == nd && dsince_hop >= hop_d) {
        dsince_hop = 0;
        if (dring_nonfinite > 0) {
          ++counters.invalid_displacement_windows;
          values[kDisplacementPkPk] = kNaN;
        } else {
          compute_displacement();
        }
        ++counters.displacement_windows;
        ++r.displacement_windows;
      }
    }
    return r;
  }

  [[nodiscard]] double band_power(BinRange b, bool velocity) const {
    double sum = 0;
    const double df = fs / static_cast<double>(n);
    for (std::size_t k = b.lo; k <= b.hi; ++k) {
      double p = std::norm(spec[k]);
      if (velocity) {
        const double w = kTwoPi * static_cast<double>(k) * df;
        p /= w * w;
      }
      sum += p;
    }
    // One-sided Parseval for a Hann-windowed frame: mean square = 2 sum|X|^2 / (n sum w^2).
    return 2.0 * sum / (static_cast<double>(n) * hann_sq_sum);
  }

  void compute_short() {
    for (std::size_t i = 0; i < n; ++i) lin[i] = ring[(ring_pos + i) % n];
    double mean = 0;
    for (double v : lin) mean += v;
    mean /= static_cast<double>(n);
    double m2 = 0, m4 = 0, lo = lin[0], hi = lin[0], peak = 0;
    for (double v : lin) {
      const double d = v - mean;
      const double d2 = d * d;
      m2 += d2;
      m4 += d2 * d2;
      lo = std::min(lo, v);
      hi = std::max(hi, v);
      peak = std::max(peak, std::abs(d));
    }
    m2 /= static_cast<double>(n);
    m4 /= static_cast<double>(n);
    const double rms = std::sqrt(m2);
    values[kAccRms] = rms;
    values[kAccPeak] = peak;
    values[kAccPeakToPeak] = hi - lo;
    values[kCrestFactor] = rms > 0 ? peak / rms : kNaN;
    values[kKurtosis] = m2 > 0 ? m4 / (m2 * m2) : kNaN;

    for (std::size_t i = 0; i < n; ++i) tapered[i] = (lin[i] - mean) * hann[i];
    fft.fwd(spec.data(), tapered.data(), static_cast<Eigen::Index>(n));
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
    std::size_t k = speed_bins.lo;
    for (std::size_t i = speed_bins.lo; i <= speed_bins.hi; ++i) {
      if (std::abs(spec[i]) > std::abs(spec[k])) k = i;
    }
    const double a = std::abs(spec[k - 1]), b = std::abs(spec[k]), c = std::abs(spec[k + 1]);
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
    std::fill(zspec.begin(), zspec.end(), Complex{});
    const double scale = 2.0 * static_cast<double>(env_m) / static_cast<double>(n);
    for (std::size_t k = env_bins.lo; k <= env_bins.hi && k - env_bins.lo < env_m; ++k) {
      zspec[k - env_bins.lo] = scale * spec[k];
    }
    fft.inv(z.data(), zspec.data(), static_cast<Eigen::Index>(env_m));
    // The frame was Hann-tapered, so env = w * (true envelope): it is already windowed for its
    // own spectrum, and the taper is divided out of the sums below.
    double env_sum = 0;
    for (std::size_t i = 0; i < env_m; ++i) {
      env[i] = std::abs(z[i]);
      env_sum += env[i];
    }
    const double env_mean = env_sum / env_hann_sum;
    double fluct = 0;
    for (std::size_t i = 0; i < env_m; ++i) {
      const double d = env[i] - env_mean * env_hann[i];
      fluct += d * d;
    }
    values[env_index] = std::sqrt(fluct / env_hann_sq_sum);
    for (std::size_t i = 0; i < env_m; ++i) env[i] -= env_mean * env_hann[i];
    fft.fwd(env_spec.data(), env.data(), static_cast<Eigen::Index>(env_m));
    for (std::size_t k = 0; k < env_amp.size(); ++k) {
      env_amp[k] = 2.0 * std::abs(env_spec[k]) / env_hann_sum;  // sine amplitude at bin centre
    }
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
            std::min(env_amp.size() - 1, static_cast<std::size_t>(std::ceil((f + half) / df)));
        double best = lo <= hi ? 0.0 : kNaN;
        for (std::size_t k = lo; k <= hi; ++k) best = std::max(best, env_amp[k]);
        values[env_index + 1 + d] = best;
      }
    }
  }

  void compute_displacement() {
    for (std::size_t i = 0; i < nd; ++i) dlin[i] = dring[(dring_pos + i) % nd];
    double mean = 0;
    for (double v : dlin) mean += v;
    mean /= static_cast<double>(nd);
    for (std::size_t i = 0; i < nd; ++i) dlin[i] = (dlin[i] - mean) * tukey[i];
    fft.fwd(dspec.data(), dlin.data(), static_cast<Eigen::Index>(nd));
    dspec[0] = 0;
    for (std::size_t k = 1; k < dspec.size(); ++k) dspec[k] *= dgain[k];
    fft.inv(dlin.data(), dspec.data(), static_cast<Eigen::Index>(nd));
    const std::size_t a = nd / 3, b = nd - nd / 3;
    double lo = dlin[a], hi = dlin[a];
    for (std::size_t i = a; i < b; ++i) {
      lo = std::min(lo, dlin[i]);
      hi = std::max(hi, dlin[i]);
    }
    values[kDisplacementPkPk] = (hi - lo) * 1e6;
  }
};

ChannelEngine::ChannelEngine(const IndicatorSettings& settings, double fs_hz)
    : impl_(std::make_unique<Impl>(settings, fs_hz)) {}
ChannelEngine::~ChannelEngine() = default;
ChannelEngine::ChannelEngine(ChannelEngine&&) noexcept = default;
ChannelEngine& ChannelEngine::operator=(ChannelEngine&&) noexcept = default;

PushResult ChannelEngine::push(std::span<const double> samples) {
  return impl_->push(samples);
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
  return impl_->fs_d;
}
std::size_t ChannelEngine::displacement_window_samples() const {
  return impl_->nd;
}
double ChannelEngine::spectrum_amplitude(std::size_t k) const {
  return k < impl_->spec.size() ? 2.0 * std::abs(impl_->spec[k]) / impl_->hann_sum : kNaN;
}
std::size_t ChannelEngine::spectrum_bins() const {
  return impl_->spec.size();
}
double ChannelEngine::spectrum_bin_hz() const {
  return impl_->fs / static_cast<double>(impl_->n);
}
std::span<const double> ChannelEngine::envelope_spectrum() const {
  return impl_->env_amp;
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
