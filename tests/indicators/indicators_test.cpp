// Indicator accuracy against analytic signals. Every expected value is derived here from the
// signal's closed form, never copied from the implementation's output.
// Over 400 lines: one test per indicator against its closed form, on the same signal helpers.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

#include "vibfuse/config/schema.hpp"
#include "vibfuse/indicators/engine.hpp"

namespace vibfuse::indicators {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kG = 9.80665;  // standard gravity, m/s^2

std::vector<double> sine(double fs, double seconds, double f, double amp, double phase = 0.3) {
  std::vector<double> x(static_cast<std::size_t>(std::lround(fs * seconds)));
  for (std::size_t i = 0; i < x.size(); ++i) {
    x[i] = amp * std::sin(2 * kPi * f * static_cast<double>(i) / fs + phase);
  }
  return x;
}

// Feeds in blocks of the daemon's size (512) to exercise the hop logic across block borders.
void feed(ChannelEngine& e, const std::vector<double>& x) {
  for (std::size_t i = 0; i < x.size(); i += 512) {
    const std::size_t m = std::min<std::size_t>(512, x.size() - i);
    e.push(std::span<const double>(x.data() + i, m));
  }
}

TEST(Indicators, SineTimeDomainIndicators) {
  const double fs = 51200, amp = 3.7, f = 137.3;  // not an integer number of cycles per window
  ChannelEngine e(IndicatorSettings{}, fs);
  feed(e, sine(fs, 3.0, f, amp));
  const auto v = e.values();
  // A sine of amplitude A: RMS A/sqrt2, peak A, peak-to-peak 2A, crest sqrt2, kurtosis 3/2
  // (E[sin^4] / E[sin^2]^2 = (3/8) / (1/4)).
  EXPECT_NEAR(v[kAccRms], amp / std::sqrt(2.0), 0.005 * amp / std::sqrt(2.0));
  EXPECT_NEAR(v[kAccPeak], amp, 0.005 * amp);
  EXPECT_NEAR(v[kAccPeakToPeak], 2 * amp, 0.005 * 2 * amp);
  EXPECT_NEAR(v[kCrestFactor], std::sqrt(2.0), 0.01);
  EXPECT_NEAR(v[kKurtosis], 1.5, 0.01);
}

TEST(Indicators, GaussianNoiseKurtosisIsThree) {
  const double fs = 25600;
  IndicatorSettings s;
  s.window_s = 4.0;
  ChannelEngine e(s, fs);
  std::mt19937_64 rng(7);
  std::normal_distribution<double> nd(0.0, 2.0);
  std::vector<double> x(static_cast<std::size_t>(fs * 5));
  for (auto& v : x) v = nd(rng);
  feed(e, x);
  // Pearson kurtosis of a Gaussian is 3; with n = 102400 samples its standard error is
  // sqrt(24/n) = 0.015, so 0.1 is a > 6 sigma bound.
  EXPECT_NEAR(e.values()[kKurtosis], 3.0, 0.1);
  EXPECT_NEAR(e.values()[kAccRms], 2.0, 0.03);
}

TEST(Indicators, VelocityOf100HzOneGSine) {
  const double fs = 51200;
  ChannelEngine e(IndicatorSettings{}, fs);
  feed(e, sine(fs, 3.0, 100.0, kG));
  // v = a / (2 pi f): peak 9.80665 / 628.3 = 15.61 mm/s, RMS = peak / sqrt2 = 11.04 mm/s. The
  // issue's "15.6 mm/s RMS" is the peak; both are checked, each within 1 %.
  const double v_peak_mm_s = kG / (2 * kPi * 100.0) * 1e3;
  const double v_rms_mm_s = v_peak_mm_s / std::sqrt(2.0);
  ASSERT_EQ(e.names()[kVelocityRms], "velocity_rms_mm_s");
  ASSERT_EQ(e.names()[kVelocityPeak], "velocity_peak_mm_s");
  EXPECT_NEAR(e.values()[kVelocityRms], 11.04, 0.01 * 11.04);
  EXPECT_NEAR(e.values()[kVelocityRms], v_rms_mm_s, 0.01 * v_rms_mm_s);
  EXPECT_NEAR(e.values()[kVelocityPeak], 15.6, 0.01 * 15.6);
  EXPECT_NEAR(e.values()[kVelocityPeak], v_peak_mm_s, 0.01 * v_peak_mm_s);
}

TEST(Indicators, VelocityBandRejectsOutOfBandTones) {
  const double fs = 51200;
  ChannelEngine e(IndicatorSettings{}, fs);
  auto x = sine(fs, 3.0, 100.0, kG);
  const auto low = sine(fs, 3.0, 2.0, 5.0, 0.1);       // below 10 Hz: excluded
  const auto high = sine(fs, 3.0, 3000.0, 50.0, 0.2);  // above 1000 Hz: excluded
  for (std::size_t i = 0; i < x.size(); ++i) x[i] += low[i] + high[i];
  feed(e, x);
  const double v_rms_mm_s = kG / (2 * kPi * 100.0) * 1e3 / std::sqrt(2.0);
  EXPECT_NEAR(e.values()[kVelocityRms], v_rms_mm_s, 0.01 * v_rms_mm_s);
}

TEST(Indicators, BandRmsInHzAndOrders) {
  const double fs = 25600;
  IndicatorSettings s;
  s.shaft_speed_hz = 25.0;
  BandSettings hz;
  hz.name = "hz";
  hz.low_hz = 400;
  hz.high_hz = 600;
  BandSettings ord;
  ord.name = "x1";
  ord.low_order = 0.8;
  ord.high_order = 1.2;  // 20 .. 30 Hz
  s.bands = {hz, ord};
  ChannelEngine e(s, fs);
  auto x = sine(fs, 3.0, 500.0, 2.0);
  const auto one_x = sine(fs, 3.0, 25.0, 0.5, 1.0);
  for (std::size_t i = 0; i < x.size(); ++i) x[i] += one_x[i];
  feed(e, x);
  ASSERT_EQ(e.names()[kFirstBand], "band_hz_rms_m_s2");
  EXPECT_NEAR(e.values()[kFirstBand], 2.0 / std::sqrt(2.0), 0.005 * 2.0 / std::sqrt(2.0));
  EXPECT_NEAR(e.values()[kFirstBand + 1], 0.5 / std::sqrt(2.0), 0.005 * 0.5 / std::sqrt(2.0));
}

// speed_search: the machine runs 5 % faster than its nominal 25 Hz. The running-speed line must be
// found within 0.5 % of the truth (bins are 1 Hz wide at window_s 1, so that needs the
// interpolation), and an order band [4.5, 5.5] x speed must move with it: a tone at 5.4 x the true
// speed (141.75 Hz) lies inside the band at the true speed ([118.1, 144.4] Hz) and > 4 bins above
// the band at the nominal one ([112.5, 137.5] Hz), so only a band that followed reads its RMS.
IndicatorSettings speed_settings(bool search) {
  IndicatorSettings s;
  s.shaft_speed_hz = 25.0;
  if (search) s.speed_search = SpeedSearchSettings{.tolerance = 0.1};
  BandSettings five_x;
  five_x.name = "x5";
  five_x.low_order = 4.5;
  five_x.high_order = 5.5;
  s.bands = {five_x};
  return s;
}

std::vector<double> machine(double fs, double speed_hz, double seconds) {
  auto x = sine(fs, seconds, speed_hz, 1.0, 0.7);  // 1x line, 1 m/s^2
  const auto tone = sine(fs, seconds, 5.4 * speed_hz, 0.5, 2.1);
  for (std::size_t i = 0; i < x.size(); ++i) x[i] += tone[i];
  return x;
}

TEST(Indicators, MeasuredShaftSpeedFollowsTheMachine) {
  const double fs = 5120, truth = 25.0 * 1.05;
  ChannelEngine e(speed_settings(true), fs);
  feed(e, machine(fs, truth, 3.0));
  EXPECT_NEAR(e.shaft_speed_hz(), truth, 0.005 * truth);
  ASSERT_EQ(e.names()[kFirstBand], "band_x5_rms_m_s2");
  const double tone_rms = 0.5 / std::sqrt(2.0);
  EXPECT_NEAR(e.values()[kFirstBand], tone_rms, 0.01 * tone_rms);
  EXPECT_EQ(e.counters().speed_not_found, 0U);

  // The same machine with the speed taken as configured: the band misses the tone.
  ChannelEngine fixed(speed_settings(false), fs);
  feed(fixed, machine(fs, truth, 3.0));
  EXPECT_EQ(fixed.shaft_speed_hz(), 25.0);
  EXPECT_LT(fixed.values()[kFirstBand], 0.1 * tone_rms);
}

TEST(Indicators, TachoSpeedReplacesTheSearchAndTheSearchIsTheFallBack) {
  // The machine at +20 %: outside the search band, so speed_search finds nothing; a tacho
  // reading it gives the order band its speed; when the tacho goes (NaN) the search is back.
  const double fs = 5120, truth = 30.0;
  ChannelEngine e(speed_settings(true), fs);
  e.set_external_speed(truth);
  feed(e, machine(fs, truth, 3.0));
  EXPECT_DOUBLE_EQ(e.shaft_speed_hz(), truth);
  const double tone_rms = 0.5 / std::sqrt(2.0);
  EXPECT_NEAR(e.values()[kFirstBand], tone_rms, 0.01 * tone_rms);
  EXPECT_EQ(e.counters().speed_not_found, 0U);
  e.set_external_speed(std::numeric_limits<double>::quiet_NaN());
  feed(e, machine(fs, 25.0 * 1.05, 3.0));
  EXPECT_NEAR(e.shaft_speed_hz(), 25.0 * 1.05, 0.005 * 25.0 * 1.05);
}

TEST(Indicators, MeasuredShaftSpeedBetweenBins) {
  // Speeds at several fractions of a 1 Hz bin, both sides of nominal, within the tolerance.
  const double fs = 5120;
  for (const double ratio : {0.93, 0.95, 0.9871, 1.0, 1.0137, 1.05, 1.0822}) {
    const double truth = 25.0 * ratio;
    ChannelEngine e(speed_settings(true), fs);
    feed(e, machine(fs, truth, 2.0));
    EXPECT_NEAR(e.shaft_speed_hz(), truth, 0.005 * truth) << "ratio " << ratio;
  }
}

TEST(Indicators, SpeedOutsideTheToleranceIsNotFound) {
  // At 30 Hz (+20 %) the +-10 % band [22.5, 27.5] Hz holds only the flank of the line: no speed,
  // counted, and the order band reads NaN rather than a band of a made-up speed.
  const double fs = 5120;
  ChannelEngine e(speed_settings(true), fs);
  feed(e, machine(fs, 30.0, 3.0));
  EXPECT_TRUE(std::isnan(e.shaft_speed_hz()));
  EXPECT_GT(e.counters().speed_not_found, 0U);
  EXPECT_EQ(e.counters().speed_not_found, e.counters().short_windows);
  EXPECT_TRUE(std::isnan(e.values()[kFirstBand]));
  EXPECT_TRUE(std::isfinite(e.values()[kAccRms]));  // everything else is still published

  // A stopped machine: only sensor noise (0.002 m/s^2 RMS, ~2e-4 per 1 Hz bin) near nominal.
  ChannelEngine stopped(speed_settings(true), fs);
  std::mt19937_64 rng(11);
  std::normal_distribution<double> noise(0.0, 0.002);
  std::vector<double> x(static_cast<std::size_t>(fs * 3));
  for (auto& v : x) v = noise(rng);
  feed(stopped, x);
  EXPECT_TRUE(std::isnan(stopped.shaft_speed_hz()));
  EXPECT_EQ(stopped.counters().speed_not_found, stopped.counters().short_windows);
}

TEST(Indicators, BearingDefectFrequenciesFollowTheMeasuredSpeed) {
  // Kinematic defect frequencies are proportional to the shaft speed: from the geometry at the
  // true speed (not the nominal one) within the speed's own 0.5 %.
  const double fs = 5120, truth = 25.0 * 0.95;
  IndicatorSettings s = speed_settings(true);
  s.envelope.enabled = true;
  s.envelope.low_hz = 1000;
  s.envelope.high_hz = 2000;
  BearingSettings b;
  b.balls = 9;
  b.ball_diameter_mm = 7.94;
  b.pitch_diameter_mm = 39.04;
  s.envelope.bearing = b;
  ChannelEngine e(s, fs);
  feed(e, machine(fs, truth, 3.0));
  const auto want = bearing_defect_frequencies(9, 7.94, 39.04, 0.0, truth);
  const auto& got = e.defect_frequencies();
  EXPECT_NEAR(got.bpfo_hz, want.bpfo_hz, 0.005 * want.bpfo_hz);
  EXPECT_NEAR(got.bpfi_hz, want.bpfi_hz, 0.005 * want.bpfi_hz);
  EXPECT_NEAR(got.bsf_hz, want.bsf_hz, 0.005 * want.bsf_hz);
  EXPECT_NEAR(got.ftf_hz, want.ftf_hz, 0.005 * want.ftf_hz);
}

TEST(Indicators, SpeedSearchSettingsAreChecked) {
  config::Diagnostics d;
  const auto node = config::load_string("speed_search: {tolerance: 0.1}\n", d);
  EXPECT_FALSE(IndicatorSettings::schema().parse(node, config::Context{d, "indicators"}));
  EXPECT_NE(d.to_string().find("speed_search needs shaft_speed_hz"), std::string::npos)
      << d.to_string();
  // A tolerance band narrower than a bin cannot hold a line: refused at construction.
  IndicatorSettings s;
  s.shaft_speed_hz = 25.5;
  s.speed_search = SpeedSearchSettings{.tolerance = 0.005};  // 25.37..25.63 Hz: no 1 Hz bin
  EXPECT_THROW(ChannelEngine(s, 5120), std::invalid_argument);
}

// Displacement d(t) = D sin(w t) has acceleration -D w^2 sin(w t): feeding that acceleration must
// give back 2D peak-to-peak. 0.2 Hz needs the long window: the 1 s window cannot see it at all.
TEST(Indicators, SlowDisplacement0p2Hz) {
  const double fs = 6400, f = 0.2, d_amp = 5e-3;  // 5 mm amplitude, 10 mm = 10000 um pk-pk
  const double w = 2 * kPi * f;
  IndicatorSettings s;
  ChannelEngine e(s, fs);
  std::vector<double> x = sine(fs, 65.0, f, -d_amp * w * w, 0.7);
  // A 50 Hz vibration on top and a constant offset (gravity, residual drift) must not matter.
  const auto hum = sine(fs, 65.0, 50.0, 1.0, 0.0);
  for (std::size_t i = 0; i < x.size(); ++i) x[i] += hum[i] + 0.3;
  feed(e, x);
  ASSERT_GE(e.counters().displacement_windows, 1U);
  const double expected_um = 2 * d_amp * 1e6 + 2 * 1.0 / std::pow(2 * kPi * 50.0, 2) * 1e6;
  EXPECT_NEAR(e.values()[kDisplacementPkPk], expected_um, 0.02 * expected_um);
}

// Frequency response of the displacement path against its design: 4th-order Butterworth magnitude
// high-pass at displacement_low_hz times low-pass at displacement_high_hz.
TEST(Indicators, DisplacementBandFollowsButterworthDesign) {
  const IndicatorSettings s;
  const double fs = 6400, d_amp = 1e-3;
  for (double f : {0.12, 0.15, 1.0, 20.0, 90.0}) {
    const double w = 2 * kPi * f;
    ChannelEngine e(s, fs);
    feed(e, sine(fs, 61.0, f, -d_amp * w * w, 0.4));
    const double hp = 1 / std::sqrt(1 + std::pow(s.displacement_low_hz / f, 8));
    const double lp = 1 / std::sqrt(1 + std::pow(f / s.displacement_high_hz, 8));
    const double expected_um = 2 * d_amp * 1e6 * hp * lp;
    EXPECT_NEAR(e.values()[kDisplacementPkPk], expected_um, 0.01 * expected_um) << f << " Hz";
  }
}

TEST(Indicators, DisplacementAt51k2Hz) {
  const double fs = 51200, f = 0.2, d_amp = 1e-3;
  const double w = 2 * kPi * f;
  ChannelEngine e(IndicatorSettings{}, fs);
  feed(e, sine(fs, 61.0, f, -d_amp * w * w, 2.0));
  ASSERT_GE(e.counters().displacement_windows, 1U);
  EXPECT_NEAR(e.values()[kDisplacementPkPk], 2 * d_amp * 1e6, 0.02 * 2 * d_amp * 1e6);
}

// Bearing-like signal: a 3 kHz resonance rung by impacts repeating at 87 Hz. The envelope spectrum
// must peak at the repetition frequency (not at the carrier), and BPFO configured at 87 Hz must
// see it while the other defect frequencies do not.
TEST(Indicators, EnvelopeShowsImpulseRepetitionFrequency) {
  const double fs = 25600, rep_hz = 87.0, fres = 3000.0;
  IndicatorSettings s;
  s.envelope.enabled = true;
  s.envelope.low_hz = 2000;
  s.envelope.high_hz = 4000;
  BearingSettings b;
  b.bpfo_hz = rep_hz;
  b.bpfi_hz = 131.0;
  b.bsf_hz = 61.0;
  b.ftf_hz = 11.3;
  s.envelope.bearing = b;
  ChannelEngine e(s, fs);
  std::vector<double> x(static_cast<std::size_t>(fs * 3));
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise(0.0, 0.05);
  const double period = fs / rep_hz;  // samples, non-integer
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double t_in = std::fmod(static_cast<double>(i), period) / fs;  // since last impact, s
    x[i] = std::exp(-t_in * 800.0) * std::sin(2 * kPi * fres * t_in) + noise(rng) +
           2.0 * std::sin(2 * kPi * 25.0 * static_cast<double>(i) / fs);  // strong 1x line
  }
  feed(e, x);
  const auto spec = e.envelope_spectrum();
  const double df = e.envelope_bin_hz();
  std::size_t best = 0;
  for (std::size_t k = static_cast<std::size_t>(5 / df); k < static_cast<std::size_t>(500 / df);
       ++k) {
    if (best == 0 || spec[k] > spec[best]) best = k;
  }
  EXPECT_NEAR(static_cast<double>(best) * df, rep_hz, 1.5 * df);
  const std::size_t env = kFirstBand;
  ASSERT_EQ(e.names()[env], "envelope_rms_m_s2");
  ASSERT_EQ(e.names()[env + 1], "envelope_bpfo_m_s2");
  EXPECT_GT(e.values()[env], 0.0);
  EXPECT_GT(e.values()[env + 1], 5 * e.values()[env + 2]);  // BPFO >> BPFI
  EXPECT_GT(e.values()[env + 1], 5 * e.values()[env + 3]);  // BPFO >> BSF
}

// Envelope amplitude scale: an AM carrier (1 + m cos(2 pi fm t)) cos(2 pi fc t) has envelope
// 1 + m cos(...): a line of amplitude m at fm, and envelope fluctuation RMS m / sqrt2.
TEST(Indicators, EnvelopeOfAmplitudeModulation) {
  const double fs = 25600, fc = 5000, fm = 40, m = 0.4;
  IndicatorSettings s;
  s.envelope.enabled = true;
  s.envelope.low_hz = 4000;
  s.envelope.high_hz = 6000;
  BearingSettings b;
  b.bpfo_hz = fm;
  b.bpfi_hz = 97;
  b.bsf_hz = 71;
  b.ftf_hz = 13;
  s.envelope.bearing = b;
  ChannelEngine e(s, fs);
  std::vector<double> x(static_cast<std::size_t>(fs * 2));
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double t = static_cast<double>(i) / fs;
    x[i] = (1 + m * std::cos(2 * kPi * fm * t)) * std::cos(2 * kPi * fc * t);
  }
  feed(e, x);
  EXPECT_NEAR(e.values()[kFirstBand], m / std::sqrt(2.0), 0.01 * m);
  EXPECT_NEAR(e.values()[kFirstBand + 1], m, 0.01 * m);
}

// CWRU bearing data centre, drive-end SKF 6205-2RS: 9 balls, 0.3126 in ball, 1.537 in pitch,
// published defect frequencies in multiples of shaft speed: BPFI 5.4152, BPFO 3.5848,
// FTF 0.39828, and "ball" 4.7135, which is 2x the ball spin frequency (two race contacts).
TEST(Indicators, BearingGeometryMatchesPublishedCwruTable) {
  const auto f = bearing_defect_frequencies(9, 0.3126, 1.537, 0.0, 1.0);
  EXPECT_NEAR(f.bpfi_hz, 5.4152, 5e-4);
  EXPECT_NEAR(f.bpfo_hz, 3.5848, 5e-4);
  EXPECT_NEAR(f.ftf_hz, 0.39828, 5e-5);
  EXPECT_NEAR(2 * f.bsf_hz, 4.7135, 5e-4);
  EXPECT_THROW(bearing_defect_frequencies(9, 2.0, 1.0, 0.0, 1.0), std::invalid_argument);
}

TEST(Indicators, NonFiniteSamplesInvalidateOnlyTheirWindows) {
  const double fs = 12800;
  ChannelEngine e(IndicatorSettings{}, fs);
  auto x = sine(fs, 1.2, 100.0, 1.0);
  x[100] = std::numeric_limits<double>::quiet_NaN();
  feed(e, x);
  EXPECT_TRUE(std::isnan(e.values()[kAccRms]));
  EXPECT_EQ(e.counters().nonfinite_samples, 1U);
  EXPECT_GE(e.counters().invalid_short_windows, 1U);
  feed(e, sine(fs, 1.5, 100.0, 1.0));  // the NaN has left the window
  EXPECT_NEAR(e.values()[kAccRms], 1.0 / std::sqrt(2.0), 0.005);
}

TEST(Indicators, OverlapSetsHop) {
  IndicatorSettings s;
  s.overlap = 0.75;
  ChannelEngine e(s, 51200);
  EXPECT_EQ(e.window_samples(), 51200U);  // 2^11 * 5^2: already FFT-friendly
  EXPECT_EQ(e.hop_samples(), 12800U);
  std::vector<double> x(51200 + 3 * 12800, 0.1);
  const auto r = e.push(x);
  EXPECT_EQ(r.short_windows, 4U);
}

TEST(Indicators, RejectsSettingsTheRateCannotHonour) {
  IndicatorSettings s;
  s.velocity_high_hz = 6000;  // above fs/2 at 10 kHz
  EXPECT_THROW(ChannelEngine(s, 10000), std::invalid_argument);
  IndicatorSettings d;
  d.displacement_high_hz = 2000;  // needs fs >= 16 kHz
  EXPECT_THROW(ChannelEngine(d, 10000), std::invalid_argument);
}

TEST(Indicators, FastFftSizes) {
  EXPECT_EQ(next_fast_fft_size(51200), 51200U);
  EXPECT_EQ(next_fast_fft_size(7), 8U);
  EXPECT_EQ(next_fast_fft_size(31), 32U);  // 30 = 2*3*5 < 31
  EXPECT_EQ(next_fast_fft_size(1001), 1024U);
}

}  // namespace
}  // namespace vibfuse::indicators
