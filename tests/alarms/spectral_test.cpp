// Spectral alarms: the highest line of a band in orders of the measured shaft speed, on the
// acceleration or velocity spectrum. Expected amplitudes and frequencies follow from the
// synthetic lines fed in (a Hann window's amplitude correction is exact on a bin centre).
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

#include "vibfuse/alarms/monitor.hpp"

namespace vibfuse::alarms {
namespace {

constexpr double kFs = 5120.0;  // 1 s window: 5120 points, 1 Hz bins

indicators::IndicatorSettings speed_search() {
  indicators::IndicatorSettings ind;
  ind.shaft_speed_hz = 25.0;
  indicators::SpeedSearchSettings ss;
  ss.tolerance = 0.25;  // 18.75 .. 31.25 Hz
  ind.speed_search = ss;
  return ind;
}

AlarmsSettings bands(const SpectralBandSettings& b) {
  AlarmsSettings a;
  RuleSettings v;  // keep the default velocity alarm out of the way
  v.indicator = "velocity_rms_mm_s";
  v.alert = 100;
  a.rules = {v};
  a.spectral = {b};
  a.running.threshold = 0.1;
  return a;
}

// Feeds `seconds` of a shaft line (0.3 m/s^2 at speed_hz) plus a fixed line, phase-continuous.
struct Feeder {
  double phase_speed = 0, phase_line = 0;
  std::int64_t index = 0;
  std::vector<Transition> seen;
  void run(ChannelMonitor& m, double seconds, double speed_hz, double line_hz, double line_amp) {
    outputs::FusedBlock b;
    b.count = acquisition::kBlockCapacity;
    const auto blocks = static_cast<int>(seconds * kFs / b.count);
    for (int k = 0; k < blocks; ++k) {
      b.first_index = index;
      for (std::uint32_t i = 0; i < b.count; ++i) {
        phase_speed += speed_hz / kFs;
        phase_line += line_hz / kFs;
        b.samples[i] = 0.3 * std::sin(2 * std::numbers::pi * phase_speed) +
                       line_amp * std::sin(2 * std::numbers::pi * phase_line);
      }
      index += b.count;
      m.on_block(b, static_cast<double>(index) / kFs);
      for (const auto& t : m.transitions()) seen.push_back(t);
      m.clear_transitions();
    }
  }
};

TEST(SpectralAlarm, OrderBandFollowsTheMeasuredSpeedAndNamesTheLine) {
  SpectralBandSettings b;
  b.name = "three_x";
  b.low_order = 2.8;
  b.high_order = 3.2;
  b.alert = 0.5;  // m/s^2
  b.on_delay_s = 1.0;
  b.off_delay_s = 1.0;
  ChannelMonitor m(speed_search(), bands(b), kFs);
  const auto& names = m.alarm_names();
  const auto it = std::find(names.begin(), names.end(), "spectral_three_x_m_s2");
  ASSERT_NE(it, names.end());
  const auto alarm = static_cast<std::size_t>(it - names.begin());
  Feeder f;
  // A 1 m/s^2 line at 74.6 Hz. At 20 Hz shaft speed it is order 3.73: outside [2.8, 3.2].
  f.run(m, 20, 20.0, 74.6, 1.0);
  EXPECT_EQ(m.alarm_state(alarm), Level::normal);
  EXPECT_NEAR(m.engine().shaft_speed_hz(), 20.0, 0.05);
  // The speed rises to 24.87 Hz: the same line is now order 3.0 and inside the band.
  f.run(m, 20, 24.87, 74.6, 1.0);
  EXPECT_EQ(m.alarm_state(alarm), Level::alert);
  std::vector<Transition> rises;
  for (const auto& t : f.seen) {
    if (t.alarm == alarm && t.to > t.from) rises.push_back(t);
  }
  ASSERT_EQ(rises.size(), 1U);
  // The band's highest line: within one bin (1 Hz) of 74.6 Hz; its amplitude within the Hann
  // window's scalloping (at most 15 % low between bins) of 1 m/s^2.
  EXPECT_NEAR(rises[0].frequency_hz, 74.6, m.engine().spectrum_bin_hz());
  EXPECT_GT(rises[0].value, 0.85);
  EXPECT_LE(rises[0].value, 1.0 + 1e-9);
  EXPECT_GT(rises[0].t_s, 20.0);  // never while the speed put the line outside the band
  // Back at 20 Hz: the line leaves the band, the alarm clears.
  f.run(m, 10, 20.0, 74.6, 1.0);
  EXPECT_EQ(m.alarm_state(alarm), Level::normal);
}

TEST(SpectralAlarm, VelocitySpectrumInHz) {
  SpectralBandSettings b;
  b.name = "mid";
  b.low_hz = 100;
  b.high_hz = 200;
  b.spectrum = "velocity";
  b.alert = 1.0;  // mm/s
  b.on_delay_s = 0;
  ChannelMonitor m(speed_search(), bands(b), kFs);
  Feeder f;
  f.run(m, 4, 25.0, 150.0, 2.0);  // on a bin centre: Hann-corrected amplitude exact
  const auto& names = m.indicator_names();
  const auto it = std::find(names.begin(), names.end(), "spectral_mid_mm_s");
  ASSERT_NE(it, names.end());
  const double v = m.values()[static_cast<std::size_t>(it - names.begin())];
  EXPECT_NEAR(v, 2.0 / (2 * std::numbers::pi * 150.0) * 1e3, 1e-3 * v);  // 2.122 mm/s
  EXPECT_DOUBLE_EQ(m.spectral()->frequency_hz(0), 150.0);
  ASSERT_FALSE(f.seen.empty());
}

TEST(SpectralAlarm, SettingsNeedOneKindOfEdgesAndLevels) {
  config::Diagnostics d;
  const auto node = config::load_string(
      "{name: a, low_hz: 10, high_hz: 20, low_order: 1, high_order: 2, alert: 1}", d);
  SpectralBandSettings s;
  EXPECT_FALSE(SpectralBandSettings::schema().parse_into(node, s, config::Context{d, "band"}));
  EXPECT_NE(d.to_string().find("low_hz/high_hz or low_order/high_order"), std::string::npos)
      << d.to_string();
  SpectralBandSettings env;
  env.name = "e";
  env.low_hz = 1;
  env.high_hz = 10;
  env.spectrum = "envelope";
  env.alert = 1;
  EXPECT_THROW(ChannelMonitor(speed_search(), bands(env), kFs), std::invalid_argument);
}

}  // namespace
}  // namespace vibfuse::alarms
