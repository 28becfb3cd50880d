// Method runs and figures (docs/figures.md).
// Over 400 lines: every figure of docs/figures.md (RMSE, lag, Welch PSD, bounds, sine fits,
// response points) is computed here, so the bench and the paper tests share one definition of each.

#include "vibfuse/scenarios/eval.hpp"

#include "vibfuse/fusion/stages.hpp"

#include <Eigen/Dense>
#include <unsupported/Eigen/FFT>

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>
#include <stdexcept>

namespace vibfuse::scenarios {
namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

std::size_t next_pow2(std::size_t n) {
  std::size_t m = 1;
  while (m < n) m <<= 1;
  return m;
}

}  // namespace

std::string method_name(Method m) {
  switch (m) {
    case Method::faithful:
      return "faithful";
    case Method::vibfuse:
      return "vibfuse";
    case Method::vibfuse_lag:
      return "vibfuse_lag";
    case Method::two_stage:
      return "two_stage";
    case Method::complementary:
      return "complementary";
    case Method::highpass:
      return "highpass";
    case Method::sensor1:
      return "sensor1";
  }
  return "?";
}

std::vector<Method> all_methods() {
  return {Method::faithful,      Method::vibfuse,  Method::vibfuse_lag, Method::two_stage,
          Method::complementary, Method::highpass, Method::sensor1};
}

fusion::ChannelParams method_params(Method m, const ScenarioInfo& info) {
  fusion::ChannelParams p;
  p.fs2_hz = info.fs2_hz;
  p.ratio = info.ratio;
  const double var1 = info.noise1_std * info.noise1_std;
  const double var2 = info.noise2_std * info.noise2_std;
  switch (m) {
    case Method::faithful:
      p.drift.method = fusion::DriftMethod::faithful;
      p.drift.observation = fusion::DriftObservation::point;  // eq. 3, as published
      p.drift.order_q = 4;
      p.denoise.method = fusion::DenoiseMethod::faithful_window;
      p.denoise.order_p = 2;
      if (info.name == "paper-sec5") {
        // Sec. 5: Q1 = 1e-6 I, R1 = 0.11; stage 2 measurement std 1e-1, prediction-error std 1e-2.
        p.drift.faithful_q1 = 1e-6;
        p.drift.observation_var = 0.11;
        p.denoise.measurement_var = 1e-2;
        p.denoise.faithful_process_var = 1e-4;
      } else {
        // Sec. 4: Q1 = 1e-13 I, R1 = sigma1^2 + sigma2^2 (eq. 23; 1.01e-2 for paper-sec4); stage 2
        // observation error sigma2^2 = 1e-2, prediction-error std 1e-4.
        p.drift.faithful_q1 = 1e-13;
        p.drift.observation_var = var1 + var2;
        p.denoise.measurement_var = var2;
        p.denoise.faithful_process_var = 1e-8;
      }
      break;
    case Method::vibfuse:
    case Method::vibfuse_lag:
    case Method::two_stage:
    case Method::complementary:
      // Production defaults except what the scenario knows: its band and its noise variances.
      p.denoise.signal_bandwidth_hz = info.band_hz;
      p.drift.observation_var = var1 + var2;
      p.drift.quartz_corner_hz = info.quartz_corner_hz;  // the quartz's own roll-off, if any
      p.denoise.measurement_var = var2;
      if (m == Method::complementary) p.drift.method = fusion::DriftMethod::complementary;
      if (m == Method::two_stage) p.method = fusion::FusionMethod::two_stage;
      // 20 ms, rounded to whole samples at the scenario's rate.
      if (m == Method::vibfuse_lag) p.lag_s = std::round(0.02 * info.fs2_hz) / info.fs2_hz;
      break;
    case Method::highpass:
      // Complementary stage 1 fed with x1 = 0: its drift estimate is the 0.5 Hz low-pass of x2,
      // so the output is x2 minus that, a 2nd-order high-pass. No stage 2.
      p.drift.method = fusion::DriftMethod::complementary;
      p.denoise.method = fusion::DenoiseMethod::none;
      break;
    case Method::sensor1:
      break;
  }
  return p;
}

Trace run_method(Method m, const ScenarioSpec& spec_in,
                 std::optional<fusion::ChannelParams> params) {
  ScenarioSpec spec = spec_in;
  spec.output = "calibrated";
  auto sc = Scenario::make(spec);
  Trace t;
  t.info = sc->info();
  const int r = t.info.ratio;
  const auto ru = static_cast<std::size_t>(r);
  const fusion::ChannelParams p = params ? *params : method_params(m, t.info);
  // A lagged method runs `lag` samples longer, so that the trace covers exactly the requested
  // duration of fused samples.
  const std::size_t lag =
      m == Method::sensor1 ? 0 : static_cast<std::size_t>(fusion::Channel(p).lag_samples());
  const auto n = static_cast<std::size_t>(std::llround(t.info.duration_s * t.info.fs2_hz)) + lag;
  if (n < 2 * ru) throw std::invalid_argument("run_method: duration shorter than two low periods");
  t.output.assign(n, 0.0);
  t.truth.assign(n, 0.0);
  t.x2.assign(n, 0.0);
  t.true_drift.assign(n, 0.0);
  std::vector<double> x1((n - 1) / ru + 1, 0.0);
  {
    const std::size_t chunk = ru * std::max<std::size_t>(1, 8192 / ru);
    std::vector<double> buf(sc->low_capacity(chunk));
    for (std::size_t done = 0; done < n;) {
      const std::size_t len = std::min(chunk, n - done);
      const auto idx =
          sc->next(std::span(t.x2).subspan(done, len), std::span(t.truth).subspan(done, len),
                   std::span(t.true_drift).subspan(done, len), buf);
      for (std::size_t j = 0; j < idx.n_x1; ++j) {
        x1[static_cast<std::size_t>(idx.first_k1) + j] = buf[j];
      }
      done += len;
    }
  }

  if (m == Method::sensor1) {
    for (std::size_t k = 0; k < n; ++k) {
      const std::size_t k1 = k / ru;
      const double frac = static_cast<double>(k % ru) / r;
      t.output[k] = k1 + 1 < x1.size() ? (1.0 - frac) * x1[k1] + frac * x1[k1 + 1] : x1[k1];
    }
    return t;
  }

  if (p.ratio != r || p.fs2_hz != t.info.fs2_hz) {
    throw std::invalid_argument("run_method: channel rates differ from the scenario's");
  }
  fusion::Channel ch(p);
  t.drift_estimate.assign(n, 0.0);
  std::vector<double> out_buf(ru);
  for (std::size_t k1 = 0; k1 < x1.size(); ++k1) {
    const std::size_t k2 = k1 * ru;
    const double x1v = m == Method::highpass ? 0.0 : x1[k1];
    ch.update_low(static_cast<std::int64_t>(k1), x1v, t.x2[k2]);
    const std::size_t len = std::min(ru, n - k2);
    for (std::size_t i = 0; i < len; ++i) {
      t.drift_estimate[k2 + i] = ch.drift_at(static_cast<std::int64_t>(k2 + i));
    }
    std::span<double> out = std::span(out_buf).first(len);
    ch.process(static_cast<std::int64_t>(k2), std::span<const double>(t.x2).subspan(k2, len), out);
    // out[i] is the fused sample of index k2 - lag + i.
    for (std::size_t i = 0; i < len; ++i) {
      if (k2 + i >= lag) t.output[k2 + i - lag] = out[i];
    }
  }
  t.stats = ch.stats();
  // The last `lag` samples were still in the lag line when the input ended.
  for (auto* v : {&t.output, &t.truth, &t.x2, &t.true_drift, &t.drift_estimate}) v->resize(n - lag);

  if (p.drift.method == fusion::DriftMethod::faithful && !t.info.drift_poly.empty()) {
    // drift_at(k2) = sum_j c_j t^j: q samples determine c. Solve in t / T for conditioning.
    const int q = p.drift.order_q;
    const double big_t = static_cast<double>(n) / t.info.fs2_hz;
    Eigen::MatrixXd v(q, q);
    Eigen::VectorXd d(q);
    for (int i = 0; i < q; ++i) {
      const auto k2 = static_cast<std::int64_t>(n * static_cast<std::size_t>(i + 1) /
                                                static_cast<std::size_t>(q)) -
                      1;
      const double u = static_cast<double>(k2) / t.info.fs2_hz / big_t;
      for (int j = 0; j < q; ++j) v(i, j) = std::pow(u, j + 1);
      d(i) = ch.drift_at(k2);
    }
    const Eigen::VectorXd c = v.colPivHouseholderQr().solve(d);
    for (int j = 0; j < q; ++j) t.drift_coeffs.push_back(c(j) / std::pow(big_t, j + 1));
  }
  return t;
}

double rmse(std::span<const double> a, std::span<const double> b) {
  const std::size_t n = std::min(a.size(), b.size());
  double s = 0.0;
  for (std::size_t i = 0; i < n; ++i) s += (a[i] - b[i]) * (a[i] - b[i]);
  return std::sqrt(s / static_cast<double>(n));
}

int xcorr_argmax_lag(std::span<const double> y, std::span<const double> x, int max_lag) {
  const std::size_t n = std::min(x.size(), y.size());
  const std::size_t m = next_pow2(2 * n);
  double my = 0.0, mx = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    my += y[i];
    mx += x[i];
  }
  my /= static_cast<double>(n);
  mx /= static_cast<double>(n);
  std::vector<double> ty(m, 0.0), tx(m, 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    ty[i] = y[i] - my;
    tx[i] = x[i] - mx;
  }
  Eigen::FFT<double> fft;
  std::vector<std::complex<double>> fy, fx;
  fft.fwd(fy, ty);
  fft.fwd(fx, tx);
  for (std::size_t i = 0; i < m; ++i) fy[i] *= std::conj(fx[i]);
  std::vector<double> corr;
  fft.inv(corr, fy);  // corr[L] = sum_k y[k] x[k - L], negative L at m + L
  int best = 0;
  double best_v = -std::numeric_limits<double>::infinity();
  const int lim = std::min<int>(max_lag, static_cast<int>(n) - 1);
  for (int lag = -lim; lag <= lim; ++lag) {
    const double v =
        corr[lag >= 0 ? static_cast<std::size_t>(lag) : m - static_cast<std::size_t>(-lag)];
    if (v > best_v) {
      best_v = v;
      best = lag;
    }
  }
  return best;
}

std::vector<double> welch_psd(std::span<const double> x, double fs_hz, std::size_t nfft) {
  if (nfft < 2 || nfft % 2 != 0 || x.size() < nfft) {
    throw std::invalid_argument("welch_psd: nfft must be even, >= 2 and <= the record length");
  }
  std::vector<double> win(nfft);
  double w2 = 0.0;
  for (std::size_t i = 0; i < nfft; ++i) {
    win[i] = 0.5 * (1.0 - std::cos(kTwoPi * static_cast<double>(i) / static_cast<double>(nfft)));
    w2 += win[i] * win[i];
  }
  std::vector<double> psd(nfft / 2 + 1, 0.0), seg(nfft);
  std::vector<std::complex<double>> spec;
  Eigen::FFT<double> fft;
  std::size_t segments = 0;
  for (std::size_t start = 0; start + nfft <= x.size(); start += nfft / 2) {
    double mean = 0.0;
    for (std::size_t i = 0; i < nfft; ++i) mean += x[start + i];
    mean /= static_cast<double>(nfft);
    for (std::size_t i = 0; i < nfft; ++i) seg[i] = (x[start + i] - mean) * win[i];
    fft.fwd(spec, seg);
    for (std::size_t k = 0; k <= nfft / 2; ++k) psd[k] += std::norm(spec[k]);
    ++segments;
  }
  // One-sided: doubled except at DC and Nyquist; scaled by fs sum(w^2) for unit^2/Hz.
  const double scale = 1.0 / (static_cast<double>(segments) * fs_hz * w2);
  for (std::size_t k = 0; k <= nfft / 2; ++k) {
    psd[k] *= scale * (k == 0 || k == nfft / 2 ? 1.0 : 2.0);
  }
  return psd;
}

double wiener_bound_rmse(const ScenarioInfo& info, double signal_rms) {
  const double band = info.band_hz;
  const double ss = signal_rms * signal_rms / band;  // one-sided signal PSD on (0, band]
  const double sp = 2.0 * info.noise2_std * info.noise2_std / info.fs2_hz;
  const auto sos = info.quartz_corner_hz > 0.0
                       ? fusion::butterworth_lowpass(2, info.quartz_corner_hz, info.fs2_hz)
                       : std::array<fusion::Biquad, 4>{};
  constexpr int kSteps = 20000;
  double mse = 0.0;
  for (int i = 0; i < kSteps; ++i) {
    const double f = band * (i + 0.5) / kSteps;
    double n = sp;
    if (f < 0.5 * info.fs1_hz) {
      double hq2 = 1.0;
      if (info.quartz_corner_hz > 0.0) {
        const std::complex<double> z = std::polar(1.0, -kTwoPi * f / info.fs2_hz);
        const auto& b = sos[0];
        hq2 = std::norm((b.b0 + b.b1 * z + b.b2 * z * z) / (1.0 + b.a1 * z + b.a2 * z * z));
      }
      const double sq = 2.0 * info.noise1_std * info.noise1_std / info.fs1_hz / hq2;
      n = 1.0 / (1.0 / sp + 1.0 / sq);
    }
    mse += ss * n / (ss + n) * band / kSteps;
  }
  return std::sqrt(mse);
}

double band_power(std::span<const double> x, double fs_hz, double f_hi_hz) {
  const std::size_t n = x.size();
  const std::size_t m = next_pow2(n);
  std::vector<double> w(m, 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    const double hann =
        0.5 * (1.0 - std::cos(kTwoPi * static_cast<double>(i) / static_cast<double>(n - 1)));
    w[i] = hann * x[i];
  }
  Eigen::FFT<double> fft;
  std::vector<std::complex<double>> spec;
  fft.fwd(spec, w);
  double p = 0.0;
  for (std::size_t k = 0; k <= m / 2; ++k) {
    if (static_cast<double>(k) * fs_hz / static_cast<double>(m) >= f_hi_hz) break;
    p += std::norm(spec[k]);
  }
  return p;
}

SineFit fit_sine(std::span<const double> y, double freq_hz, double fs_hz,
                 std::int64_t first_index) {
  const double w = kTwoPi * freq_hz / fs_hz;
  const double half = 0.5 * static_cast<double>(y.size());
  Eigen::Matrix4d ata = Eigen::Matrix4d::Zero();
  Eigen::Vector4d aty = Eigen::Vector4d::Zero();
  for (std::size_t i = 0; i < y.size(); ++i) {
    const double k = static_cast<double>(first_index) + static_cast<double>(i);
    // Offset and slope absorb any drift residual; the slope regressor is centred and scaled to
    // [-1, 1] to keep the normal equations well conditioned.
    const Eigen::Vector4d row(std::sin(w * k), std::cos(w * k), 1.0,
                              (static_cast<double>(i) - half) / half);
    ata.noalias() += row * row.transpose();
    aty.noalias() += row * y[i];
  }
  const Eigen::Vector4d c = ata.ldlt().solve(aty);
  return SineFit{std::hypot(c(0), c(1)), std::atan2(c(1), c(0))};
}

Figures figures(const Trace& t, double lowband_hz) {
  Figures f;
  const std::size_t n = t.output.size();
  const double fs = t.info.fs2_hz;
  f.rmse = rmse(t.output, t.truth);
  f.noise_improvement_db = 20.0 * std::log10(t.info.noise2_std / f.rmse);
  const double band = t.info.band_hz > 0 ? t.info.band_hz : 0.25 * fs;
  const int max_lag = std::max(50, static_cast<int>(0.5 * fs / band));
  f.latency_samples = xcorr_argmax_lag(t.output, t.truth, max_lag);
  std::vector<double> e_raw(n), e_out(n), noise2(n);
  for (std::size_t i = 0; i < n; ++i) {
    e_raw[i] = t.x2[i] - t.truth[i];
    e_out[i] = t.output[i] - t.truth[i];
    noise2[i] = e_raw[i] - t.true_drift[i];
  }
  const double p_raw = band_power(e_raw, fs, lowband_hz);
  const double p_out = band_power(e_out, fs, lowband_hz);
  const double p_noise = band_power(noise2, fs, lowband_hz);
  f.lowband_improvement_db = 10.0 * std::log10(p_raw / p_out);
  f.lowband_vs_noise_floor_db = 10.0 * std::log10(p_out / p_noise);
  f.drift_coeff_max_rel_error = std::numeric_limits<double>::quiet_NaN();
  if (!t.drift_coeffs.empty()) {
    double worst = 0.0;
    for (std::size_t j = 0; j < t.info.drift_poly.size() && j < t.drift_coeffs.size(); ++j) {
      const double c = t.info.drift_poly[j];
      if (c != 0.0) worst = std::max(worst, std::abs(t.drift_coeffs[j] - c) / std::abs(c));
    }
    f.drift_coeff_max_rel_error = worst;
  }
  f.drift_residual_db = std::numeric_limits<double>::quiet_NaN();
  if (t.drift_estimate.size() == n && n >= 2 && t.info.noise2_std > 0) {
    const double r =
        rmse(std::span(t.drift_estimate).subspan(n / 2), std::span(t.true_drift).subspan(n / 2));
    f.drift_residual_db = 20.0 * std::log10(r / t.info.noise2_std);
  }
  return f;
}

ResponsePoint measure_response(const fusion::ChannelParams& params, double freq_hz,
                               const ResponseDrive& drive) {
  const double fs2 = params.fs2_hz;
  const auto r = static_cast<std::size_t>(params.ratio);
  const auto settle = static_cast<std::size_t>(std::llround(drive.settle_s * fs2));
  const auto fit =
      static_cast<std::size_t>(std::llround(std::max(drive.fit_s, 5.0 / freq_hz) * fs2));
  const std::size_t n = settle + fit;
  const double w = kTwoPi * freq_hz / fs2;
  fusion::Channel ch(params);
  const auto lag = static_cast<std::size_t>(ch.lag_samples());
  // The quartz sees the sine through its own roll-off, when the channel models one.
  fusion::SosCascade quartz;
  const auto& d = params.drift;
  if (d.quartz_corner_hz > 0.0) {
    quartz = fusion::SosCascade(
        fusion::butterworth_lowpass(d.quartz_order, d.quartz_corner_hz, fs2), d.quartz_order / 2);
    quartz.prime(0.0);
  }
  std::vector<double> x2(r), out(r), tail(fit);
  double x1 = 0.0;
  for (std::size_t k2 = 0; k2 < n + lag; k2 += r) {
    for (std::size_t i = 0; i < r; ++i) {
      const double k = static_cast<double>(k2 + i);
      const double ts = k / fs2;
      const double v = std::sin(w * k);
      x2[i] = v + drive.drift_lin * ts +
              drive.drift_exp_c1 * (1.0 - std::exp(-ts / drive.drift_exp_t_s));
      const double q = quartz.empty() ? v : quartz.step(v);
      if (i == 0) x1 = q;
    }
    ch.update_low(static_cast<std::int64_t>(k2 / r), x1, x2[0]);
    ch.process(static_cast<std::int64_t>(k2), x2, out);
    for (std::size_t i = 0; i < r; ++i) {
      if (k2 + i < lag) continue;
      const std::size_t k = k2 + i - lag;  // the index out[i] belongs to
      if (k >= settle && k < n) tail[k - settle] = out[i];
    }
  }
  const SineFit s = fit_sine(tail, freq_hz, fs2, static_cast<std::int64_t>(settle));
  ResponsePoint p;
  p.freq_hz = freq_hz;
  p.gain_db = 20.0 * std::log10(s.amplitude);
  p.delay_samples = -s.phase_rad / w;
  return p;
}

}  // namespace vibfuse::scenarios
