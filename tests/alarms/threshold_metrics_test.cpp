// The alarm levels are exported per indicator in base units, e.g.
// vibfuse_velocity_rms_threshold_meters_per_second{channel, <static labels>, level}
// (docs/metrics.md, "Indicator families"), so a dashboard can draw them beside the indicator, and
// every other per-channel series of the publisher carries the same static labels (names the
// publisher sets itself win). The expected values are the configured levels and the ISO 10816-3
// group 2 rigid zone boundaries (2.8 / 4.5 mm/s, the standard's table, so 0.0028 / 0.0045 m/s); the
// exposition of the whole monitoring publisher must pass promtool.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <prometheus/registry.h>
#include <prometheus/text_serializer.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <thread>

#include "vibfuse/alarms/publisher.hpp"

namespace vibfuse::alarms {
namespace {

std::string exposition(prometheus::Registry& r) {
  std::ostringstream os;
  prometheus::TextSerializer().Serialize(os, r.Collect());
  return os.str();
}

TEST(AlarmThresholdMetrics, EveryLevelIsExportedWithTheChannelLabelsAndPassesPromtool) {
  config::Diagnostics d;
  const auto node = config::load_string(
      "indicators: {shaft_speed_hz: 25, speed_search: {tolerance: 0.1}}\n"
      "alarms:\n  iso_10816_3: {group: 2, foundation: rigid}\n  rules:\n"
      "    - {indicator: kurtosis, alert: 5, danger: 8}\n"
      "    - {indicator: crest_factor, alert: 6}\n",
      d);
  auto pub = monitoring_publisher_descriptor().create(config::RawNode{node, "settings"},
                                                      config::Context{d, "settings"});
  ASSERT_NE(pub, nullptr) << d.to_string();
  prometheus::Registry registry;
  outputs::EventBus bus;
  outputs::PublisherContext ctx;
  // Static labels: two real ones, and three that collide with the publisher's own names.
  ctx.channels = {{0,
                   "pump1",
                   5120.0,
                   {{"machine", "pump"},
                    {"point", "de"},
                    {"level", "ignored"},
                    {"alarm", "ignored"},
                    {"indicator", "ignored"}}}};
  ctx.registry = &registry;
  ctx.events = &bus;
  ctx.next = [] { return static_cast<const outputs::FusedBlock*>(nullptr); };
  std::stop_source stop;
  ctx.stop = stop.get_token();
  std::thread t([&] { pub->run(ctx); });
  // The families are registered when run() starts; wait for them (bounded), then stop.
  std::string text;
  for (int i = 0; i < 400 && text.find("vibfuse_kurtosis_threshold_ratio{") == std::string::npos;
       ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    text = exposition(registry);
  }
  stop.request_stop();
  t.join();
  text = exposition(registry);

  // prometheus-cpp sorts labels by name; the static label "level" yields to ours.
  using testing::HasSubstr;
  const std::string c = "{channel=\"pump1\",level=\"";
  const std::string v = "vibfuse_velocity_rms_threshold_meters_per_second" + c;
  const std::string k = "vibfuse_kurtosis_threshold_ratio" + c;
  const std::string cf = "vibfuse_crest_factor_threshold_ratio" + c;
  EXPECT_THAT(text, HasSubstr(v + "alert\",machine=\"pump\",point=\"de\"} 0.0028\n"));
  EXPECT_THAT(text, HasSubstr(v + "danger\",machine=\"pump\",point=\"de\"} 0.0045\n"));
  EXPECT_THAT(text, HasSubstr(k + "alert\",machine=\"pump\",point=\"de\"} 5\n"));
  EXPECT_THAT(text, HasSubstr(k + "danger\",machine=\"pump\",point=\"de\"} 8\n"));
  EXPECT_THAT(text, HasSubstr(cf + "alert\",machine=\"pump\",point=\"de\"} 6\n"));
  EXPECT_THAT(text, testing::Not(HasSubstr(cf + "danger\"")));
  EXPECT_THAT(text, testing::Not(HasSubstr("stream_stalled_threshold")));  // health: no level
  EXPECT_THAT(text, HasSubstr("# TYPE vibfuse_velocity_rms_threshold_meters_per_second gauge\n"));
  // The old mixed-unit families are gone.
  EXPECT_THAT(text, testing::Not(HasSubstr("vibfuse_indicator_value")));
  EXPECT_THAT(text, testing::Not(HasSubstr("vibfuse_alarm_threshold")));

  // Every per-channel series (indicator values and baselines, alarm states and transitions,
  // running, suppressed, thresholds, ...) carries the static labels; none the colliding ones.
  std::map<std::string, int> per_family;
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);) {
    if (line.empty() || line[0] == '#' || line.find("channel=\"pump1\"") == std::string::npos) {
      continue;
    }
    ++per_family[line.substr(0, line.find('{'))];
    EXPECT_THAT(line, HasSubstr("machine=\"pump\""));
    EXPECT_THAT(line, HasSubstr("point=\"de\""));
    EXPECT_THAT(line, testing::Not(HasSubstr("\"ignored\"")));
  }
  for (const char* f :
       {"vibfuse_velocity_rms_meters_per_second", "vibfuse_velocity_rms_baseline_meters_per_second",
        "vibfuse_acceleration_rms_meters_per_second_squared",
        "vibfuse_displacement_peak_to_peak_meters", "vibfuse_kurtosis_ratio", "vibfuse_alarm_state",
        "vibfuse_alarm_transitions_total", "vibfuse_machine_running", "vibfuse_alarms_suppressed",
        "vibfuse_velocity_rms_threshold_meters_per_second", "vibfuse_alarm_acknowledgements_total",
        "vibfuse_shaft_speed_hz"}) {
    EXPECT_GT(per_family[f], 0) << f;
  }
  EXPECT_THAT(text, HasSubstr("vibfuse_kurtosis_ratio{channel=\"pump1\","
                              "machine=\"pump\",point=\"de\"} Nan\n"));
  EXPECT_THAT(text, HasSubstr("vibfuse_alarm_state{alarm=\"kurtosis\",channel=\"pump1\","
                              "machine=\"pump\",point=\"de\"} 0\n"));

  // promtool's linter, as the integration test does for the daemon's /metrics.
  const std::string path = testing::TempDir() + "thresholds-" + std::to_string(::getpid());
  std::ofstream(path) << text;
  FILE* p2 = popen(("promtool check metrics < '" + path + "' 2>&1").c_str(), "r");
  ASSERT_NE(p2, nullptr);
  std::string out;
  char buf[4096];
  std::size_t n = 0;
  while ((n = fread(buf, 1, sizeof buf, p2)) > 0) out.append(buf, n);
  const int rc = pclose(p2);
  std::remove(path.c_str());
  EXPECT_EQ(rc, 0) << out;
  EXPECT_EQ(out, "") << "promtool (Debian package prometheus, installed by tools/install-deps.sh)";
}

}  // namespace
}  // namespace vibfuse::alarms
