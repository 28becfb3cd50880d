// The short window's spectral indicators: band powers, the shaft speed that order bands and
// defect frequencies follow, and envelope analysis with the bearing defect amplitudes.
#include <algorithm>

#include "engine_impl.hpp"

namespace vibfuse::indicators {

double ChannelEngine::Impl::band_power(BinRange b, bool velocity) const {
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
  return 2.0 * sum / (static_cast<double>(n) * spectrum.hann_sq_sum);
}

// The shaft speed of this window: the largest line within the tolerance band around the
// nominal speed, refined by a parabola through the log magnitudes of it and its neighbours
// (for a Hann window the main lobe is close to a Gaussian, whose log is a parabola, so this
// is far more exact than a parabola through the magnitudes). A maximum that is not a local
// one (the band only holds the flank of a line outside it), or one weaker than
// min_amplitude_m_s2 (noise always has some maximum), is no speed. Order bands and
// bearing defect frequencies from geometry then follow the speed; without one they read NaN.
void ChannelEngine::Impl::follow_speed() {
  const double df = fs / static_cast<double>(n);
  if (std::isfinite(shaft.external)) {
    shaft.speed = shaft.external;
    apply_speed(df);
    return;
  }
  const Complex* spec = ws->spec.data();
  std::size_t k = shaft.bins.lo;
  for (std::size_t i = shaft.bins.lo; i <= shaft.bins.hi; ++i) {
    if (std::norm(spec[i]) > std::norm(spec[k])) k = i;
  }
  const double a = magnitude(spec[k - 1]), b = magnitude(spec[k]), c = magnitude(spec[k + 1]);
  shaft.speed = kNaN;
  // Sine amplitude of the peak bin (Hann coherent gain; up to 15 % low between bins).
  const double amplitude = 2.0 * b / spectrum.hann_sum;
  if (amplitude >= cfg.speed_search->min_amplitude_m_s2 && a > 0 && c > 0 && b >= a && b >= c) {
    const double la = std::log(a), lb = std::log(b), lc = std::log(c);
    const double den = la - 2.0 * lb + lc;
    const double p = den < 0 ? 0.5 * (la - lc) / den : 0.0;  // in (-0.5, 0.5) bins
    const double f = (static_cast<double>(k) + p) * df;
    const double tol = cfg.speed_search->tolerance;
    if (std::abs(f - shaft.nominal) <= tol * shaft.nominal) shaft.speed = f;
  }
  if (!std::isfinite(shaft.speed)) ++counters.speed_not_found;
  apply_speed(df);
}

// Order bands and bearing defect frequencies from geometry follow this window's speed.
void ChannelEngine::Impl::apply_speed(double df) {
  const std::size_t top = n / 2 - 1;
  for (auto& ob : spectrum.order_bands) {
    ob.valid = std::isfinite(shaft.speed);
    if (!ob.valid) continue;
    BinRange r;
    r.lo = std::max<std::size_t>(
        1, static_cast<std::size_t>(std::ceil(ob.low_order * shaft.speed / df)));
    r.hi = std::min(top, static_cast<std::size_t>(std::floor(ob.high_order * shaft.speed / df)));
    ob.valid = r.hi >= r.lo;
    if (ob.valid) spectrum.bands[ob.index] = r;
  }
  if (shaft.geometry_defects) {
    const double ratio = std::isfinite(shaft.speed) ? shaft.speed / shaft.nominal : kNaN;
    defects = {shaft.nominal_defects.bpfo_hz * ratio, shaft.nominal_defects.bpfi_hz * ratio,
               shaft.nominal_defects.bsf_hz * ratio, shaft.nominal_defects.ftf_hz * ratio};
  }
}

void ChannelEngine::Impl::compute_envelope() {
  // Analytic signal of the band: its positive-frequency bins, doubled, moved down by
  // envelope.bins.lo (a frequency shift, which leaves the magnitude alone); the inverse complex FFT
  // is then (x_band + j*Hilbert(x_band)) * e^(-j w_lo t) sampled at env_m points over the frame,
  // and its magnitude the envelope. Scale: Eigen's inverse divides by env_m, the frame's by n.
  Complex* zspec = ws->zspec.data();
  Complex* z = ws->z.data();
  double* env = ws->env.data();
  double* env_amp = ws->env_amp.data();
  const double* eh = envelope.hann->data();
  const std::size_t amp_bins = envelope.m / 2 + 1;
  std::fill(zspec, zspec + envelope.m, Complex{});
  const double scale = 2.0 * static_cast<double>(envelope.m) / static_cast<double>(n);
  for (std::size_t k = envelope.bins.lo; k <= envelope.bins.hi && k - envelope.bins.lo < envelope.m;
       ++k) {
    zspec[k - envelope.bins.lo] = scale * ws->spec[k];
  }
  ws->fft.inv(z, zspec, static_cast<Eigen::Index>(envelope.m));
  // The frame was Hann-tapered, so env = w * (true envelope): it is already windowed for its
  // own spectrum, and the taper is divided out of the sums below.
  double env_sum = 0;
  for (std::size_t i = 0; i < envelope.m; ++i) {
    env[i] = magnitude(z[i]);
    env_sum += env[i];
  }
  const double env_mean = env_sum / envelope.hann_sum;
  double fluct = 0;
  for (std::size_t i = 0; i < envelope.m; ++i) {
    const double d = env[i] - env_mean * eh[i];
    fluct += d * d;
  }
  values[envelope.index] = std::sqrt(fluct / envelope.hann_sq_sum);
  for (std::size_t i = 0; i < envelope.m; ++i) env[i] -= env_mean * eh[i];
  ws->fft.fwd(ws->env_spec.data(), env, static_cast<Eigen::Index>(envelope.m));
  for (std::size_t k = 0; k < amp_bins; ++k) {
    env_amp[k] =
        2.0 * magnitude(ws->env_spec[k]) / envelope.hann_sum;  // sine amplitude at bin centre
  }
  ws->env_owner = this;
  if (cfg.envelope.bearing) {
    const double freqs[4] = {defects.bpfo_hz, defects.bpfi_hz, defects.bsf_hz, defects.ftf_hz};
    const double df = fs / static_cast<double>(n);
    for (std::size_t d = 0; d < 4; ++d) {
      const double f = freqs[d];
      if (!std::isfinite(f)) {  // geometry with an unknown speed this window
        values[envelope.index + 1 + d] = kNaN;
        continue;
      }
      const double half = std::max(df, f * cfg.envelope.tolerance);
      const auto lo = static_cast<std::size_t>(std::max(1.0, std::floor((f - half) / df)));
      const auto hi = std::min(amp_bins - 1, static_cast<std::size_t>(std::ceil((f + half) / df)));
      double best = lo <= hi ? 0.0 : kNaN;
      for (std::size_t k = lo; k <= hi; ++k) best = std::max(best, env_amp[k]);
      values[envelope.index + 1 + d] = best;
    }
  }
}

}  // namespace vibfuse::indicators
