// Alarm state machine, suppression and running condition, driven by synthetic indicator
// sequences whose expected outcome follows from the rules' definitions.
// Over 400 lines: one test per rule of the state machine, on the same synthetic sequences.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

#include "vibfuse/alarms/monitor.hpp"
#include "vibfuse/alarms/publisher.hpp"
#include "vibfuse/alarms/settings.hpp"
#include "vibfuse/alarms/state_machine.hpp"

namespace vibfuse::alarms {
namespace {

AlarmLevels levels(double alert, double danger, double hyst = 0.1, double on = 0, double off = 0,
                   bool latch = false) {
  AlarmLevels l;
  l.alert = alert;
  l.danger = danger;
  l.hysteresis = hyst;
  l.on_delay_s = on;
  l.off_delay_s = off;
  l.latch = latch;
  return l;
}

TEST(AlarmStateMachine, LevelsAndHysteresis) {
  AlarmStateMachine m(levels(4.5, 7.1, 0.1));
  EXPECT_FALSE(m.update(0, 4.4));
  EXPECT_EQ(m.state(), Level::normal);
  EXPECT_TRUE(m.update(1, 4.5));  // thresholds are inclusive
  EXPECT_EQ(m.state(), Level::alert);
  // Clears only below 4.5 * 0.9 = 4.05.
  EXPECT_FALSE(m.update(2, 4.1));
  EXPECT_EQ(m.state(), Level::alert);
  EXPECT_TRUE(m.update(3, 8.0));
  EXPECT_EQ(m.state(), Level::danger);
  // Danger holds down to 7.1 * 0.9 = 6.39, then falls to alert (value still above 4.5).
  EXPECT_FALSE(m.update(4, 6.4));
  EXPECT_EQ(m.state(), Level::danger);
  EXPECT_TRUE(m.update(5, 6.3));
  EXPECT_EQ(m.state(), Level::alert);
  EXPECT_TRUE(m.update(6, 4.0));
  EXPECT_EQ(m.state(), Level::normal);
}

TEST(AlarmStateMachine, NonFiniteValuesAreIgnored) {
  AlarmStateMachine m(levels(1, 2));
  m.update(0, 1.5);
  EXPECT_FALSE(m.update(1, std::numeric_limits<double>::quiet_NaN()));
  EXPECT_EQ(m.state(), Level::alert);
}

TEST(AlarmStateMachine, OnDelayNeedsTheConditionToHold) {
  AlarmStateMachine m(levels(1, 2, 0.1, 5.0, 0));
  m.update(0, 1.5);
  m.update(4.9, 1.5);
  EXPECT_EQ(m.state(), Level::normal);
  m.update(5.0, 1.5);  // held for 5 s
  EXPECT_EQ(m.state(), Level::alert);
  // A dip restarts the on-delay: up at 10, down at 12, up again at 13 -> raised at 18, not 15.
  AlarmStateMachine n(levels(1, 2, 0.1, 5.0, 0));
  n.update(10, 1.5);
  n.update(12, 0.5);
  n.update(13, 1.5);
  n.update(17.9, 1.5);
  EXPECT_EQ(n.state(), Level::normal);
  n.update(18, 1.5);
  EXPECT_EQ(n.state(), Level::alert);
}

TEST(AlarmStateMachine, DangerHasItsOwnOnDelayAndMaySkipAlert) {
  AlarmStateMachine m(levels(1, 2, 0.1, 2.0, 0));
  m.update(0, 3.0);  // above both: both pending since 0
  m.update(1, 3.0);
  EXPECT_EQ(m.state(), Level::normal);
  m.update(2, 3.0);
  EXPECT_EQ(m.state(), Level::danger);  // straight to danger once both held 2 s
}

TEST(AlarmStateMachine, OffDelay) {
  AlarmStateMachine m(levels(1, 2, 0.0, 0, 10.0));
  m.update(0, 1.5);
  EXPECT_EQ(m.state(), Level::alert);
  m.update(1, 0.5);
  m.update(10.9, 0.5);
  EXPECT_EQ(m.state(), Level::alert);
  m.update(11, 0.5);
  EXPECT_EQ(m.state(), Level::normal);
  // Coming back above the level during the off-delay restarts it.
  AlarmStateMachine n(levels(1, 2, 0.0, 0, 10.0));
  n.update(0, 1.5);
  n.update(1, 0.5);
  n.update(5, 1.5);
  n.update(6, 0.5);
  n.update(15, 0.5);
  EXPECT_EQ(n.state(), Level::alert);
  n.update(16, 0.5);
  EXPECT_EQ(n.state(), Level::normal);
}

TEST(AlarmStateMachine, LatchHoldsUntilAcknowledged) {
  AlarmStateMachine m(levels(1, 2, 0.1, 0, 0, true));
  m.update(0, 2.5);
  EXPECT_EQ(m.state(), Level::danger);
  m.update(1, 0.1);
  m.update(100, 0.1);
  EXPECT_EQ(m.state(), Level::danger);
  EXPECT_TRUE(m.inhibit() == false);  // a latched alarm survives inhibition
  EXPECT_EQ(m.state(), Level::danger);
  m.update(101, 1.5);  // condition now supports alert only
  EXPECT_TRUE(m.acknowledge());
  EXPECT_EQ(m.state(), Level::alert);
  EXPECT_FALSE(m.acknowledge());  // still supported: stays
}

TEST(AlarmStateMachine, InhibitClearsUnlatched) {
  AlarmStateMachine m(levels(1, 2, 0.1, 3.0, 0));
  m.update(0, 1.5);
  m.update(3, 1.5);
  EXPECT_EQ(m.state(), Level::alert);
  EXPECT_TRUE(m.inhibit());
  EXPECT_EQ(m.state(), Level::normal);
  // Timers were cleared: after inhibition the on-delay starts afresh.
  m.update(4, 1.5);
  m.update(6, 1.5);
  EXPECT_EQ(m.state(), Level::normal);
  m.update(7, 1.5);
  EXPECT_EQ(m.state(), Level::alert);
}

TEST(IsoZones, Iso10816Part3Tables) {
  // ISO 10816-3:2009 Annex A: velocity RMS zone boundaries A/B, B/C, C/D in mm/s.
  const auto g1r = iso_10816_3_zones(1, true);
  EXPECT_DOUBLE_EQ(g1r.ab, 2.3);
  EXPECT_DOUBLE_EQ(g1r.bc, 4.5);
  EXPECT_DOUBLE_EQ(g1r.cd, 7.1);
  const auto g1f = iso_10816_3_zones(1, false);
  EXPECT_DOUBLE_EQ(g1f.ab, 3.5);
  EXPECT_DOUBLE_EQ(g1f.bc, 7.1);
  EXPECT_DOUBLE_EQ(g1f.cd, 11.0);
  const auto g2r = iso_10816_3_zones(2, true);
  EXPECT_DOUBLE_EQ(g2r.ab, 1.4);
  EXPECT_DOUBLE_EQ(g2r.bc, 2.8);
  EXPECT_DOUBLE_EQ(g2r.cd, 4.5);
  const auto g2f = iso_10816_3_zones(2, false);
  EXPECT_DOUBLE_EQ(g2f.ab, 2.3);
  EXPECT_DOUBLE_EQ(g2f.bc, 4.5);
  EXPECT_DOUBLE_EQ(g2f.cd, 7.1);
}

std::optional<MonitoringSettings> parse(const std::string& yaml, config::Diagnostics& d) {
  const auto node = config::load_string(yaml, d);
  return MonitoringSettings::schema().parse(node, config::Context{d, "settings"});
}

TEST(AlarmSettings, IsoDefaultsFromConfig) {
  config::Diagnostics d;
  const auto s = parse(R"(
alarms:
  rules:
    - indicator: velocity_rms_mm_s
      iso_10816_3: {group: 2, foundation: flexible}
      on_delay_s: 1
)",
                       d);
  ASSERT_TRUE(s) << d.to_string();
  const auto l = s->alarms.rules.at(0).levels();
  EXPECT_DOUBLE_EQ(l.alert, 4.5);
  EXPECT_DOUBLE_EQ(*l.danger, 7.1);
  EXPECT_DOUBLE_EQ(l.on_delay_s, 1.0);
}

TEST(AlarmSettings, ErrorsNameTheKey) {
  config::Diagnostics d;
  const auto s = parse(R"(
alarms:
  rules:
    - indicator: kurtosis
      alert: 5
      danger: 4
      latchh: true
  iso_10816_3: {group: 3}
webhook: {url: "https://x"}
)",
                       d);
  EXPECT_FALSE(s);
  const auto text = d.to_string();
  EXPECT_NE(text.find("latchh"), std::string::npos) << text;
  EXPECT_NE(text.find("did you mean 'latch'"), std::string::npos) << text;
  EXPECT_NE(text.find("alarms.iso_10816_3.group"), std::string::npos) << text;
  EXPECT_NE(text.find("http://"), std::string::npos) << text;
}

TEST(AlarmSettings, FactoryRejectsUnknownIndicator) {
  config::Diagnostics d;
  const auto node =
      config::load_string("alarms: {rules: [{indicator: velocity_rms, alert: 1}]}", d);
  const auto p = monitoring_publisher_descriptor().create(config::RawNode{node, "settings"},
                                                          config::Context{d, "settings"});
  EXPECT_EQ(p, nullptr);
  EXPECT_NE(d.to_string().find("unknown indicator 'velocity_rms'"), std::string::npos)
      << d.to_string();
}

// ---- ChannelMonitor: suppression, stopped machine, baselines ----

struct MonitorFixture : ::testing::Test {
  static AlarmsSettings alarms() {
    AlarmsSettings a;
    a.iso_10816_3.group = 1;  // rigid: alert 4.5, danger 7.1 mm/s
    RuleSettings v;
    v.indicator = "velocity_rms_mm_s";
    v.iso_10816_3 = a.iso_10816_3;
    v.on_delay_s = 0;
    v.off_delay_s = 0;
    a.rules = {v};
    a.running.threshold = 0.5;
    a.health.off_delay_s = 0;
    a.baseline_time_constant_s = 10.0;
    return a;
  }
  MonitorFixture() : m(indicators::IndicatorSettings{}, alarms(), 2560.0) {
    values.assign(m.indicator_names().size(), 0.0);
    vel = static_cast<std::size_t>(indicators::kVelocityRms);
  }
  std::size_t rule() const { return kHealthCount; }  // first rule follows the health alarms
  ChannelMonitor m;
  std::vector<double> values;
  std::size_t vel = 0;
};

TEST_F(MonitorFixture, RaisesWhileRunning) {
  values[vel] = 5.0;
  m.evaluate(0, values);
  EXPECT_TRUE(m.running());
  EXPECT_EQ(m.alarm_state(rule()), Level::alert);
  values[vel] = 7.5;
  m.evaluate(1, values);
  EXPECT_EQ(m.alarm_state(rule()), Level::danger);
  ASSERT_EQ(m.transitions().size(), 2U);
  EXPECT_EQ(m.transitions()[1].from, Level::alert);
  EXPECT_EQ(m.transitions()[1].to, Level::danger);
  EXPECT_EQ(m.alarm_names()[rule()], "velocity_rms_mm_s");
}

TEST_F(MonitorFixture, NoAlarmAndNoLearningWhileStopped) {
  // A stopped machine (velocity below the running threshold) is never in alarm, even if another
  // indicator of the same channel exceeds its level, and its baseline does not move.
  values[vel] = 0.2;
  m.evaluate(0, values);
  EXPECT_FALSE(m.running());
  EXPECT_TRUE(std::isnan(m.baselines()[vel]));
  // Running: baseline starts at the first value and then follows with time constant 10 s.
  values[vel] = 2.0;
  m.evaluate(1, values);
  EXPECT_TRUE(m.running());
  EXPECT_DOUBLE_EQ(m.baselines()[vel], 2.0);
  values[vel] = 3.0;
  m.evaluate(11, values);  // 10 s later: alpha = 1 - e^-1
  EXPECT_NEAR(m.baselines()[vel], 2.0 + (1 - std::exp(-1.0)), 1e-12);
  const double learnt = m.baselines()[vel];
  // Stops (below 0.8 * 0.5 = 0.4): no learning of the stopped level.
  values[vel] = 0.1;
  m.evaluate(12, values);
  EXPECT_FALSE(m.running());
  EXPECT_DOUBLE_EQ(m.baselines()[vel], learnt);
  // Running condition hysteresis: 0.45 is above 0.4 but below 0.5: stays stopped.
  values[vel] = 0.45;
  m.evaluate(13, values);
  EXPECT_FALSE(m.running());
}

TEST_F(MonitorFixture, StoppingClearsAnUnlatchedAlarm) {
  values[vel] = 5.0;
  m.evaluate(0, values);
  ASSERT_EQ(m.alarm_state(rule()), Level::alert);
  values[vel] = 0.1;
  m.evaluate(1, values);
  EXPECT_EQ(m.alarm_state(rule()), Level::normal);
}

outputs::FusedBlock block(std::int64_t first, std::uint32_t flags, double amp, double fs) {
  outputs::FusedBlock b;
  b.count = acquisition::kBlockCapacity;
  b.first_index = first;
  b.flags = flags;
  for (std::uint32_t i = 0; i < b.count; ++i) {
    b.samples[i] =
        amp * std::sin(2 * std::numbers::pi * 100.0 * static_cast<double>(first + i) / fs);
  }
  return b;
}

TEST(ChannelMonitorSpeed, MinSpeedStopsTheMachineBelowIt) {
  // running.min_speed_hz on top of the RMS condition, with the speed measured from the spectrum
  // around the nominal 25 Hz (+-10 %): a 1 m/s^2 line at 26 Hz runs, at 23 Hz (still found,
  // below 24) the machine counts as stopped although its RMS is the same.
  const double fs = 5120;
  indicators::IndicatorSettings ind;
  ind.shaft_speed_hz = 25.0;
  ind.speed_search = indicators::SpeedSearchSettings{};
  AlarmsSettings a;
  a.running.indicator = "acceleration_rms_m_s2";
  a.running.threshold = 0.01;
  a.running.min_speed_hz = 24.0;
  ChannelMonitor m(ind, a, fs);
  EXPECT_FALSE(m.running());
  std::int64_t idx = 0;
  auto run_at = [&](double f_hz, double seconds) {
    for (double t = 0; t < seconds; t += acquisition::kBlockCapacity / fs) {
      outputs::FusedBlock b;
      b.count = acquisition::kBlockCapacity;
      b.first_index = idx;
      for (std::uint32_t i = 0; i < b.count; ++i) {
        b.samples[i] = std::sin(2 * std::numbers::pi * f_hz * static_cast<double>(idx + i) / fs);
      }
      idx += b.count;
      m.on_block(b, static_cast<double>(idx) / fs);
    }
  };
  run_at(26.0, 3.0);
  EXPECT_NEAR(m.engine().shaft_speed_hz(), 26.0, 0.005 * 26.0);
  EXPECT_TRUE(m.running());
  run_at(23.0, 3.0);
  EXPECT_NEAR(m.engine().shaft_speed_hz(), 23.0, 0.005 * 23.0);
  EXPECT_FALSE(m.running());
  run_at(26.0, 3.0);
  EXPECT_TRUE(m.running());

  // Without a shaft speed to measure, min_speed_hz is a configuration error.
  EXPECT_THROW(ChannelMonitor(indicators::IndicatorSettings{}, a, fs), std::invalid_argument);
}

TEST_F(MonitorFixture, SensorFaultSuppressesInsteadOfRaising) {
  // A 100 Hz sine of 10 m/s^2 has velocity 10/(2 pi 100)/sqrt2 = 11.3 mm/s RMS: danger.
  // But the low-rate sensor is lost (degraded) the whole time: only low_rate_lost may be raised.
  const double fs = 2560;
  std::int64_t idx = 0;
  for (int i = 0; i < 20; ++i, idx += acquisition::kBlockCapacity) {
    m.on_block(block(idx, outputs::kFusedDegraded, 10.0, fs), i * 0.2);
  }
  EXPECT_EQ(m.alarm_state(kLowRateLost), Level::alert);
  EXPECT_TRUE(m.suppressed());
  EXPECT_EQ(m.alarm_state(rule()), Level::normal);
  EXPECT_NEAR(m.engine().values()[indicators::kVelocityRms],
              10.0 / (2 * std::numbers::pi * 100) / std::sqrt(2.0) * 1e3, 0.2);
  for (const auto& t : m.transitions()) EXPECT_NE(t.alarm, rule());
  // Healthy again: the same vibration now raises danger.
  for (int i = 20; i < 40; ++i, idx += acquisition::kBlockCapacity) {
    m.on_block(block(idx, 0, 10.0, fs), i * 0.2);
  }
  EXPECT_EQ(m.alarm_state(kLowRateLost), Level::normal);
  EXPECT_FALSE(m.suppressed());
  EXPECT_EQ(m.alarm_state(rule()), Level::danger);
}

TEST_F(MonitorFixture, LostTachoIsAHealthAlarmThatLeavesVibrationAlarmsAlone) {
  // The danger-level sine of SensorFaultSuppressesInsteadOfRaising, with the channel's tacho
  // lost: tacho_lost is raised, and so is the vibration alarm (the vibration sensors are fine).
  const double fs = 2560;
  std::int64_t idx = 0;
  for (int i = 0; i < 20; ++i, idx += acquisition::kBlockCapacity) {
    auto b = block(idx, 0, 10.0, fs);
    b.tacho_state = 3;  // orders::TachoState::lost
    b.pulses_per_rev = 1;
    m.on_block(b, i * 0.2);
  }
  EXPECT_EQ(m.alarm_names()[kTachoLost], "tacho_lost");
  EXPECT_TRUE(m.is_health(kTachoLost));
  EXPECT_EQ(m.alarm_state(kTachoLost), Level::alert);
  EXPECT_FALSE(m.suppressed());
  EXPECT_EQ(m.alarm_state(rule()), Level::danger);
  // Pulses again: cleared. A channel without a tacho (state 0) never raises it.
  for (int i = 20; i < 25; ++i, idx += acquisition::kBlockCapacity) {
    auto b = block(idx, 0, 10.0, fs);
    b.tacho_state = i < 22 ? 1 : 0;
    m.on_block(b, i * 0.2);
  }
  EXPECT_EQ(m.alarm_state(kTachoLost), Level::normal);
}

TEST_F(MonitorFixture, HealthChecksFromBlockFields) {
  const double fs = 2560;
  auto b = block(0, acquisition::kBlockClipped, 1.0, fs);
  b.drift = 50.0;          // beyond 20 m/s^2
  b.innovation_rms = 3.0;  // beyond the 2 m/s^2 gate
  m.on_block(b, 0.0);
  EXPECT_EQ(m.alarm_state(kClipping), Level::alert);
  EXPECT_EQ(m.alarm_state(kDriftRange), Level::alert);
  EXPECT_EQ(m.alarm_state(kDisagree), Level::alert);
  auto ok = block(acquisition::kBlockCapacity, 0, 1.0, fs);
  m.on_block(ok, 0.2);
  EXPECT_EQ(m.alarm_state(kClipping), Level::normal);
  EXPECT_EQ(m.alarm_state(kDriftRange), Level::normal);
}

TEST_F(MonitorFixture, FlatLineAndStall) {
  const double fs = 2560;
  std::int64_t idx = 0;
  for (int i = 0; i < 8; ++i, idx += acquisition::kBlockCapacity) {
    m.on_block(block(idx, 0, 0.0, fs), i * 0.2);  // a stuck sensor: exactly constant
  }
  EXPECT_EQ(m.alarm_state(kFlatLine), Level::alert);
  m.tick(1.5);
  EXPECT_EQ(m.alarm_state(kStalled), Level::normal);
  m.tick(1.4 + 2.01);  // last block at 1.4 s, timeout 2 s
  EXPECT_EQ(m.alarm_state(kStalled), Level::alert);
  EXPECT_TRUE(m.suppressed());
}

TEST_F(MonitorFixture, GapResetsTheWindows) {
  const double fs = 2560;
  m.on_block(block(0, 0, 1.0, fs), 0);
  m.on_block(block(10000, 0, 1.0, fs), 0.2);  // indices jump: windows must restart
  EXPECT_EQ(m.counters().gaps, 1U);
}

}  // namespace
}  // namespace vibfuse::alarms
