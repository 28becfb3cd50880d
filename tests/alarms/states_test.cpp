// Operating states, learned baselines and their persistence. Expected values follow from the
// rules' definitions (dwell, ISO 20816-1's alarm rule, median and MAD) and from the scenario's
// own program (acquisition/scenarios/src/mine_loads.hpp), never from a previous run's output.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <vector>

#include "../../acquisition/scenarios/src/mine_loads.hpp"
#include "vibfuse/alarms/baseline.hpp"
#include "vibfuse/alarms/baseline_store.hpp"
#include "vibfuse/alarms/monitor.hpp"
#include "vibfuse/alarms/operating_state.hpp"
#include "vibfuse/scenarios/scenario.hpp"

namespace vibfuse::alarms {
namespace {

namespace fs = std::filesystem;
constexpr double kPi = std::numbers::pi;

StatesSettings two_speed_states(double dwell_s, double edge_hz = 20.0) {
  StatesSettings s;
  StateSettings half;
  half.name = "half_load";
  half.min_speed_hz = 5.0;
  half.max_speed_hz = edge_hz;
  StateSettings full;
  full.name = "full_load";
  full.min_speed_hz = edge_hz;
  full.max_speed_hz = 40.0;
  s.list = {half, full};
  s.min_dwell_s = dwell_s;
  s.settle_s = 2.0;
  return s;
}

// ---- operating states ----

TEST(OperatingStates, DwellStopsFlappingAtARangeEdge) {
  // 60 s clearly at full load, then 600 s dithering +-0.5 Hz around the 20 Hz edge with a 3 s
  // period, then 60 s clearly at half load; a decision every 0.5 s (an indicator hop).
  auto speed = [](double t) {
    if (t < 60) return 24.0;
    if (t < 660) return 20.0 + 0.5 * std::sin(2 * kPi * (t - 60) / 3.0);
    return 16.0;
  };
  OperatingStateMachine with_dwell(two_speed_states(10.0));
  OperatingStateMachine no_dwell(two_speed_states(0.0));
  // Reference: how often the range the speed lies in changes (what a state without dwell does).
  std::uint64_t edge_crossings = 0;
  int last_side = -1;
  std::uint64_t transitions_in_dither = 0;
  for (int k = 0; k < 1440; ++k) {
    const double t = 0.5 * k;
    const int side = speed(t) >= 20.0 ? 1 : 0;
    if (last_side >= 0 && side != last_side) ++edge_crossings;
    last_side = side;
    const bool changed = with_dwell.update(t, speed(t), std::nan(""));
    if (changed && t >= 60 && t < 660) ++transitions_in_dither;
    no_dwell.update(t, speed(t), std::nan(""));
    if (t == 59.5) {
      EXPECT_EQ(with_dwell.state_name(), "full_load");
    }
  }
  // Without dwell every crossing is a transition (plus the first decision); with a 10 s dwell
  // the 1.5 s excursions never hold long enough: full at start, half at the end, nothing between.
  ASSERT_GT(edge_crossings, 300U);  // the dither really crosses the edge
  EXPECT_EQ(no_dwell.transitions(), edge_crossings + 1);
  EXPECT_EQ(transitions_in_dither, 0U);
  EXPECT_EQ(with_dwell.transitions(), 2U);
  EXPECT_EQ(with_dwell.state_name(), "half_load");
}

TEST(OperatingStates, DwellAndSettleTiming) {
  OperatingStateMachine m(two_speed_states(3.0));
  EXPECT_EQ(m.state(), OperatingStateMachine::kUnknown);
  EXPECT_FALSE(m.update(0.0, 24.0, std::nan("")));
  EXPECT_FALSE(m.update(2.5, 24.0, std::nan("")));
  EXPECT_TRUE(m.update(3.0, 24.0, std::nan("")));  // held 3 s
  EXPECT_EQ(m.state_name(), "full_load");
  EXPECT_FALSE(m.settled(4.5));  // settle_s 2 after the change
  EXPECT_TRUE(m.settled(5.0));
  // No measured speed decides nothing: state and pending candidate stay.
  EXPECT_FALSE(m.update(6.0, 16.0, std::nan("")));
  EXPECT_FALSE(m.settled(6.0));  // a change is pending
  EXPECT_FALSE(m.update(7.0, std::nan(""), std::nan("")));
  EXPECT_TRUE(m.update(9.0, 16.0, std::nan("")));  // 3 s after the candidate first appeared
  EXPECT_EQ(m.state_name(), "half_load");
  // Outside every range: unknown, after the dwell too.
  EXPECT_FALSE(m.update(20.0, 50.0, std::nan("")));
  EXPECT_TRUE(m.update(23.0, 50.0, std::nan("")));
  EXPECT_EQ(m.state_name(), "unknown");
}

TEST(OperatingStates, ProcessValueRanges) {
  StatesSettings s;
  StateSettings low;
  low.name = "low";
  low.max_process = 50.0;
  StateSettings high;
  high.name = "high";
  high.min_process = 50.0;
  s.list = {low, high};
  s.min_dwell_s = 0;
  OperatingStateMachine m(s);
  EXPECT_TRUE(m.update(0, 10.0, 20.0));
  EXPECT_EQ(m.state_name(), "low");
  EXPECT_TRUE(m.update(1, 10.0, 80.0));
  EXPECT_EQ(m.state_name(), "high");
  EXPECT_TRUE(m.update(2, 10.0, std::nan("")));  // a needed input that is unknown: no state
  EXPECT_EQ(m.state_name(), "unknown");
}

// ---- baselines ----

TEST(Iso20816, AlertFromBaselineCappedAtOneAndAQuarterZoneBC) {
  const ZoneBoundaries z{2.8, 4.5};
  AlarmLevels timing;
  timing.on_delay_s = 3;
  // 1.0 + 0.25 * 2.8 = 1.7 (below the cap 1.25 * 2.8 = 3.5); danger = zone C/D.
  auto l = iso_20816_levels(1.0, z, std::nullopt, timing);
  EXPECT_DOUBLE_EQ(l.alert, 1.7);
  EXPECT_DOUBLE_EQ(*l.danger, 4.5);
  EXPECT_DOUBLE_EQ(l.on_delay_s, 3.0);
  // 3.0 + 0.7 = 3.7 is above the cap: 3.5.
  l = iso_20816_levels(3.0, z, std::nullopt, timing);
  EXPECT_DOUBLE_EQ(l.alert, 3.5);
  // A configured factor: danger = 2 x alert.
  l = iso_20816_levels(1.0, z, 2.0, timing);
  EXPECT_DOUBLE_EQ(*l.danger, 3.4);
}

TEST(BaselineLearner, MedianAndMadOfKnownValuesAfterTheLearningPeriod) {
  BaselineSettings s;
  s.learn_s = 10.0;
  s.min_samples = 5;
  BaselineLearner b(s, "fp");
  // 1..9 and one wild outlier, 1 s each: done at the tenth window (10 s).
  const double v[] = {1, 2, 3, 4, 1000, 5, 6, 7, 8, 9};
  for (int i = 0; i < 9; ++i) EXPECT_FALSE(b.add(v[i], 1.0));
  EXPECT_FALSE(b.done());
  EXPECT_NEAR(b.progress(), 0.9, 1e-12);
  EXPECT_TRUE(b.add(v[9], 1.0));
  ASSERT_TRUE(b.done());
  // Sorted: 1 2 3 4 5 6 7 8 9 1000: median (5 + 6) / 2 = 5.5; deviations 4.5 3.5 2.5 1.5 0.5
  // 0.5 1.5 2.5 3.5 994.5 -> median (2.5 + 2.5) / 2 = 2.5; spread = 1.4826 * 2.5.
  EXPECT_DOUBLE_EQ(b.median(), 5.5);
  EXPECT_DOUBLE_EQ(b.spread(), 1.4826 * 2.5);
}

TEST(BaselineLearner, AFullReservoirKeepsEvenlySpreadWindows) {
  BaselineSettings s;
  s.learn_s = 1e9;
  s.max_samples = 16;
  BaselineLearner b(s, "fp");
  for (int i = 0; i < 1000; ++i) b.add(i, 1.0);
  const auto r = b.record();
  ASSERT_LE(r.samples.size(), 16U);
  ASSERT_GE(r.samples.size(), 8U);
  // Kept windows are every stride-th: 0, stride, 2 stride, ...
  for (std::size_t k = 0; k < r.samples.size(); ++k) {
    EXPECT_DOUBLE_EQ(r.samples[k], static_cast<double>(k * r.stride));
  }
  EXPECT_GE(static_cast<double>(r.samples.back()), 1000.0 - 2.0 * r.stride);
}

// ---- the mine-loads scenario through the monitor ----

indicators::IndicatorSettings mine_indicators() {
  indicators::IndicatorSettings ind;
  ind.shaft_speed_hz = 20.5;  // nominal; the search covers 15.4 .. 25.6 Hz
  indicators::SpeedSearchSettings ss;
  ss.tolerance = 0.25;
  ind.speed_search = ss;
  return ind;
}

AlarmsSettings learned_velocity(double learn_s, const std::string& file = "") {
  AlarmsSettings a;
  RuleSettings v;
  v.indicator = "velocity_rms_mm_s";
  LearnedSettings l;
  l.zone_bc = 2.8;
  l.zone_cd = 4.5;
  v.learned = l;
  v.on_delay_s = 2.0;
  v.off_delay_s = 2.0;
  a.rules = {v};
  a.states = two_speed_states(3.0);
  a.baselines.learn_s = learn_s;
  a.baselines.file = file;
  a.running.threshold = 0.2;
  a.health.flat_line_rms_m_s2 = 0;
  return a;
}

// Velocity RMS (10-1000 Hz) of the scenario's pinion line at a load, mm/s, from its definition.
double pinion_velocity_mm_s(double load) {
  using namespace scenarios::mine_loads;
  const double a = kHalfAmp + load * (kFullAmp - kHalfAmp);
  return a / (2 * kPi * speed_hz(load)) / std::sqrt(2.0) * 1e3;
}

TEST(MineLoads, BaselinePerStateAndAnAlarmOnlyWhereTheFaultGrew) {
  using namespace scenarios::mine_loads;
  scenarios::ScenarioSpec spec;
  spec.name = "mine-loads";
  spec.fs2_hz = 12800.0;
  spec.noise2_std = 0.0;  // the fused signal: the truth (fusion is tested elsewhere)
  auto sc = scenarios::Scenario::make(spec);
  const double fs = sc->info().fs2_hz;
  ChannelMonitor m(mine_indicators(), learned_velocity(30.0), fs);
  const std::size_t alarm = kHealthCount;  // the velocity rule

  std::vector<double> x2(acquisition::kBlockCapacity), truth(x2.size());
  std::vector<double> x1(sc->low_capacity(x2.size()));
  outputs::FusedBlock b;
  std::vector<std::pair<double, std::string>> rises;  // time and state of each rise
  std::vector<std::string> states_seen;
  const double end_s = 700.0;
  bool checked_levels = false;
  while (static_cast<double>(sc->position()) / fs < end_s) {
    const auto idx = sc->next(x2, truth, {}, x1);
    b.first_index = idx.first_k2;
    b.count = static_cast<std::uint32_t>(x2.size());
    std::copy(truth.begin(), truth.end(), b.samples.begin());
    m.on_block(b, static_cast<double>(idx.first_k2) / fs);
    for (const auto& t : m.transitions()) {
      if (t.alarm == alarm && t.to > t.from) rises.emplace_back(t.t_s, m.state_name());
    }
    m.clear_transitions();
    if (m.take_state_changed()) states_seen.push_back(m.state_name());
    const double t = static_cast<double>(sc->position()) / fs;
    if (!checked_levels && t > 250.0) {
      checked_levels = true;
      // Both states learnt (30 s each, from the first full and half periods).
      const auto& full = m.learner(0, 1);
      const auto& half = m.learner(0, 0);
      ASSERT_TRUE(full.done());
      ASSERT_TRUE(half.done());
      // The baselines are the pinion line's velocity at each load (other content of `mine`
      // lies outside 10-1000 Hz or is far weaker): within 5 %.
      EXPECT_NEAR(full.median(), pinion_velocity_mm_s(1.0), 0.05 * pinion_velocity_mm_s(1.0));
      EXPECT_NEAR(half.median(), pinion_velocity_mm_s(0.0), 0.05 * pinion_velocity_mm_s(0.0));
      // ISO 20816-1 from the configured zone boundaries (B/C 2.8, C/D 4.5 mm/s): alert =
      // baseline + 0.7, capped at 3.5; danger 4.5. The levels in effect are the current state's.
      const double base = m.state_name() == "full_load" ? full.median() : half.median();
      // One lookup, checked once: GCC's aarch64 build sees the second call as possibly null.
      const auto* levels = m.levels(alarm);
      ASSERT_NE(levels, nullptr);
      EXPECT_DOUBLE_EQ(levels->alert, std::min(base + 0.25 * 2.8, 1.25 * 2.8));
      EXPECT_DOUBLE_EQ(*levels->danger, 4.5);
    }
  }
  ASSERT_TRUE(checked_levels);
  // The load alternated every 60 s: ~11 changes, each state recognised.
  EXPECT_GE(states_seen.size(), 10U);
  // No alarm before the fault began, although the state changed many times (the half-load
  // alert level, ~1.2 mm/s, is below the full-load normal, ~1.5 mm/s: judging a full-load
  // window against it would raise one).
  ASSERT_FALSE(rises.empty()) << "the growing fault raised no alarm";
  for (const auto& [t, state] : rises) {
    EXPECT_GT(t, kFaultStartS);
    EXPECT_EQ(state, "full_load") << "alarm at t=" << t;
  }
  // The fault crosses the full-load alert when the 2x line's velocity v2 gives
  // sqrt(v1^2 + v2^2) = alert: its amplitude grows 0.01 m/s^2 per full-load second.
  const double v1 = m.learner(0, 1).median();
  const double alert = std::min(v1 + 0.7, 3.5);
  const double v2 = std::sqrt(alert * alert - v1 * v1);
  const double a2 = v2 * 1e-3 * std::sqrt(2.0) * 2 * kPi * 2 * kFullSpeedHz;
  const double full_s = a2 / kFaultGrowth;  // full-load seconds after kFaultStartS
  // 60 s of it in the first full period, the rest after the half period (starting at 600 s).
  const double expect_t = full_s <= kLoadPeriodS ? kFaultStartS + full_s
                                                 : kFaultStartS + 2 * kLoadPeriodS + (full_s - 60);
  // Raised after the 2 s on-delay, with up to one 1 s window of lag.
  EXPECT_NEAR(rises.front().first, expect_t + 2.0 + 0.5, 1.5);
}

// ---- persistence ----

struct BaselineFile : ::testing::Test {
  void SetUp() override {
    dir = fs::temp_directory_path() /
          ("vibfuse-baselines-" + std::to_string(::getpid()) + "-" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir);
    fs::create_directories(dir);
    path = (dir / "baselines.json").string();
  }
  void TearDown() override { fs::remove_all(dir); }
  // Learns both states of a monitor from synthetic indicator values: 1.0 mm/s at full load, 0.4
  // at half load, with speed from a plugged-in source (the tacho interface).
  static void learn(ChannelMonitor& m, double& speed) {
    std::vector<double> v(m.indicator_names().size(), 0.0);
    double t = 0;
    for (const double s : {24.0, 16.0}) {
      speed = s;
      for (int k = 0; k < 100; ++k, t += 0.5) {
        v[indicators::kVelocityRms] = (s > 20 ? 1.0 : 0.4) + 0.01 * (k % 5);
        m.evaluate(t, v);
      }
    }
  }
  fs::path dir;
  std::string path;
};

TEST_F(BaselineFile, RoundTripRestoresLevelsAndRefusesChangedRanges) {
  double speed = 0;
  ChannelMonitor a(indicators::IndicatorSettings{}, learned_velocity(20.0), 2560.0);
  a.set_speed_source([&speed] { return speed; });
  learn(a, speed);
  ASSERT_TRUE(a.learner(0, 0).done());
  ASSERT_TRUE(a.learner(0, 1).done());
  StoredBaselines sb;
  sb.relearn_id = "one";
  sb.channels["pump"] = a.baseline_records();
  std::string err;
  ASSERT_TRUE(save_baselines(path, sb, err)) << err;
  EXPECT_FALSE(fs::exists(path + ".tmp"));

  const auto got = load_baselines(path);
  ASSERT_EQ(got.status, BaselineLoad::kLoaded) << got.error;
  EXPECT_EQ(got.data.relearn_id, "one");
  ChannelMonitor b(indicators::IndicatorSettings{}, learned_velocity(20.0), 2560.0);
  EXPECT_EQ(b.restore_baselines(got.data.channels.at("pump")), 2U);
  for (std::size_t s = 0; s < 2; ++s) {
    EXPECT_TRUE(b.learner(0, s).done());
    EXPECT_DOUBLE_EQ(b.learner(0, s).median(), a.learner(0, s).median());
    EXPECT_DOUBLE_EQ(b.learner(0, s).spread(), a.learner(0, s).spread());
  }
  // A state whose range changed in the config is not taken: its baseline is relearnt.
  auto moved = learned_velocity(20.0);
  moved.states = two_speed_states(3.0, 19.0);
  ChannelMonitor c(indicators::IndicatorSettings{}, moved, 2560.0);
  EXPECT_EQ(c.restore_baselines(got.data.channels.at("pump")), 0U);
  EXPECT_FALSE(c.learner(0, 0).done());
}

TEST_F(BaselineFile, CorruptForeignAndFutureFilesAreRefusedWithAReason) {
  auto write = [&](const std::string& body) { std::ofstream(path, std::ios::trunc) << body; };
  EXPECT_EQ(load_baselines(path).status, BaselineLoad::kMissing);
  write("{\"format\": \"vibfuse-baselines\", \"version\": 1, \"channels\": {\"p\": [{\"indic");
  auto r = load_baselines(path);
  EXPECT_EQ(r.status, BaselineLoad::kRefused);
  EXPECT_NE(r.error.find(path), std::string::npos);
  EXPECT_NE(r.error.find("not valid JSON"), std::string::npos) << r.error;
  write("{\"format\": \"something-else\", \"version\": 1}");
  r = load_baselines(path);
  EXPECT_EQ(r.status, BaselineLoad::kRefused);
  EXPECT_NE(r.error.find("not a vibfuse baselines file"), std::string::npos) << r.error;
  write("{\"format\": \"vibfuse-baselines\", \"version\": 2, \"channels\": {}}");
  r = load_baselines(path);
  EXPECT_EQ(r.status, BaselineLoad::kRefused);
  EXPECT_NE(r.error.find("version 2"), std::string::npos) << r.error;
  write("{\"format\": \"vibfuse-baselines\", \"version\": 1, \"channels\": {\"p\": [{}]}}");
  r = load_baselines(path);
  EXPECT_EQ(r.status, BaselineLoad::kRefused);
  EXPECT_NE(r.error.find("malformed entry"), std::string::npos) << r.error;
  // Stored statistics that cannot be true (a negative spread, more samples than the reservoir)
  // are refused by the learner: that baseline is relearnt.
  ChannelMonitor m(indicators::IndicatorSettings{}, learned_velocity(20.0), 2560.0);
  BaselineRecord bad;
  bad.indicator = "velocity_rms_mm_s";
  bad.state = "full_load";
  bad.fingerprint = two_speed_states(3.0).list[1].fingerprint();
  bad.done = true;
  bad.spread = -1;
  bad.samples = {1.0};
  EXPECT_EQ(m.restore_baselines({bad}), 0U);
  EXPECT_FALSE(m.learner(0, 1).done());
}

}  // namespace
}  // namespace vibfuse::alarms
