// The monitoring publisher's baseline keeping (StatesSupport): baselines survive a restart and a
// reload through the file, a changed relearn_id or an operator's relearn discards them, and a
// corrupt file is set aside with its reason and relearnt, never crashing.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "test_support.hpp"
#include "vibfuse/alarms/baseline_store.hpp"
#include "vibfuse/alarms/states_support.hpp"

namespace vibfuse::alarms {
namespace {

namespace fs = std::filesystem;
using test::metric;

AlarmsSettings config(const std::string& file, const std::string& relearn_id = "") {
  AlarmsSettings a;
  RuleSettings v;
  v.indicator = "velocity_rms_mm_s";
  LearnedSettings l;
  l.zone_bc = 2.8;
  l.zone_cd = 4.5;
  v.learned = l;
  a.rules = {v};
  StatesSettings s;
  StateSettings half, full;
  half.name = "half_load";
  half.max_speed_hz = 20.0;
  full.name = "full_load";
  full.min_speed_hz = 20.0;
  s.list = {half, full};
  s.min_dwell_s = 1.0;
  s.settle_s = 0.0;
  a.states = s;
  a.baselines.learn_s = 20.0;
  a.baselines.file = file;
  a.baselines.relearn_id = relearn_id;
  a.running.threshold = 0.1;
  return a;
}

struct Keeper : ::testing::Test {
  void SetUp() override {
    dir = fs::temp_directory_path() /
          ("vibfuse-keeper-" + std::to_string(::getpid()) + "-" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir);
    fs::create_directories(dir);
    path = (dir / "state" / "baselines.json").string();  // its directory is created on save
  }
  void TearDown() override { fs::remove_all(dir); }
  // 50 s at full load (1.0 mm/s) then 50 s at half load (0.4 mm/s), a window every 0.5 s.
  static void learn(ChannelMonitor& m, StatesSupport& k) {
    double speed = 0;
    m.set_speed_source([&speed] { return speed; });
    std::vector<double> v(m.indicator_names().size(), 0.0);
    double t = 0;
    for (const double s : {24.0, 16.0}) {
      speed = s;
      for (int i = 0; i < 100; ++i, t += 0.5) {
        v[indicators::kVelocityRms] = s > 20 ? 1.0 : 0.4;
        m.evaluate(t, v);
        k.after_window(0, m.take_levels_changed());
      }
    }
    m.set_speed_source({});
  }
  fs::path dir;
  std::string path;
};

TEST_F(Keeper, BaselinesSurviveARestartAndAReload) {
  const auto cfg = config(path);
  {
    prometheus::Registry reg;
    ChannelMonitor m(indicators::IndicatorSettings{}, cfg, 2560.0);
    StatesSupport k(cfg, &reg);
    k.add_channel("pump", {{"channel", "pump"}}, &m);
    k.load();  // no file yet
    learn(m, k);
    ASSERT_TRUE(m.learner(0, 1).done());
    EXPECT_DOUBLE_EQ(
        metric(reg, "vibfuse_velocity_rms_baseline_meters_per_second", {{"state", "full_load"}}),
        1.0e-3);  // m/s
    EXPECT_DOUBLE_EQ(
        metric(reg, "vibfuse_velocity_rms_baseline_meters_per_second", {{"state", "half_load"}}),
        0.4e-3);
    EXPECT_EQ(metric(reg, "vibfuse_machine_state", {{"state", "half_load"}}), 1.0);
    EXPECT_EQ(metric(reg, "vibfuse_machine_state", {{"state", "full_load"}}), 0.0);
    EXPECT_EQ(metric(reg, "vibfuse_baseline_learning_progress_ratio", {{"state", "full_load"}}),
              1.0);
    k.maybe_save(true);  // what the publisher does when it stops
  }
  ASSERT_EQ(load_baselines(path).status, BaselineLoad::kLoaded);
  // A new process (or a reload: the publisher is rebuilt) takes them over: levels at once.
  prometheus::Registry reg;
  ChannelMonitor m(indicators::IndicatorSettings{}, cfg, 2560.0);
  StatesSupport k(cfg, &reg);
  k.add_channel("pump", {{"channel", "pump"}}, &m);
  k.load();
  ASSERT_TRUE(m.learner(0, 0).done());
  ASSERT_TRUE(m.learner(0, 1).done());
  EXPECT_DOUBLE_EQ(m.learner(0, 1).median(), 1.0);
  EXPECT_DOUBLE_EQ(m.learner(0, 0).median(), 0.4);
  EXPECT_DOUBLE_EQ(
      metric(reg, "vibfuse_velocity_rms_baseline_meters_per_second", {{"state", "half_load"}}),
      0.4e-3);
  EXPECT_EQ(metric(reg, "vibfuse_baseline_file_refused", {}), 0.0);
}

TEST_F(Keeper, ChangedRelearnIdAndTheRelearnCommandDiscardThem) {
  {
    const auto cfg = config(path, "2026-01");
    ChannelMonitor m(indicators::IndicatorSettings{}, cfg, 2560.0);
    StatesSupport k(cfg, nullptr);
    k.add_channel("pump", {}, &m);
    learn(m, k);
    k.maybe_save(true);
  }
  {
    // The same id: taken over.
    const auto cfg = config(path, "2026-01");
    ChannelMonitor m(indicators::IndicatorSettings{}, cfg, 2560.0);
    StatesSupport k(cfg, nullptr);
    k.add_channel("pump", {}, &m);
    k.load();
    EXPECT_TRUE(m.learner(0, 1).done());
    // The operator's relearn (POST /api/v1/baselines/relearn -> kRelearn): forgotten and saved.
    k.relearn(StatesSupport::kAll);
    EXPECT_FALSE(m.learner(0, 1).done());
    const auto stored = load_baselines(path);
    ASSERT_EQ(stored.status, BaselineLoad::kLoaded);
    for (const auto& r : stored.data.channels.at("pump")) EXPECT_FALSE(r.done);
    learn(m, k);
    k.maybe_save(true);
  }
  // SIGHUP with a new relearn_id: the stored set is discarded.
  const auto cfg = config(path, "2026-02");
  ChannelMonitor m(indicators::IndicatorSettings{}, cfg, 2560.0);
  StatesSupport k(cfg, nullptr);
  k.add_channel("pump", {}, &m);
  k.load();
  EXPECT_FALSE(m.learner(0, 0).done());
  EXPECT_FALSE(m.learner(0, 1).done());
  k.maybe_save(true);
  EXPECT_EQ(load_baselines(path).data.relearn_id, "2026-02");
}

TEST_F(Keeper, ACorruptOrFutureFileIsSetAsideAndRelearnt) {
  const auto cfg = config(path);
  fs::create_directories(fs::path(path).parent_path());
  for (const std::string& body :
       {std::string("{\"format\": \"vibfuse-baselines\", \"version\": 1, \"chan"),
        std::string("{\"format\": \"vibfuse-baselines\", \"version\": 7, \"channels\": {}}"),
        std::string("\x01\x02garbage")}) {
    std::ofstream(path, std::ios::trunc | std::ios::binary) << body;
    prometheus::Registry reg;
    ChannelMonitor m(indicators::IndicatorSettings{}, cfg, 2560.0);
    StatesSupport k(cfg, &reg);
    k.add_channel("pump", {}, &m);
    k.load();
    EXPECT_EQ(metric(reg, "vibfuse_baseline_file_refused", {}), 1.0);
    EXPECT_FALSE(fs::exists(path));
    EXPECT_TRUE(fs::exists(path + ".rejected"));  // kept for inspection
    EXPECT_FALSE(m.learner(0, 1).done());
    learn(m, k);  // relearns
    EXPECT_TRUE(m.learner(0, 1).done());
    k.maybe_save(true);
    EXPECT_EQ(load_baselines(path).status, BaselineLoad::kLoaded);
  }
}

}  // namespace
}  // namespace vibfuse::alarms
