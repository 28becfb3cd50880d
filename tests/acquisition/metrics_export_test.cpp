// The exporter of plugin series (outputs/metrics): a SourceMetrics table becomes registry series
// with the source label, state sets one gauge per state, values follow the cells, clear() removes
// them, a clashing name is rejected without throwing, and promtool accepts the exposition text of
// every series the real modbus, socketcan and candump plugins declare (when promtool is installed).
#include <gtest/gtest.h>
#include <prometheus/text_serializer.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <thread>

#include "vibfuse/acquisition/modbus/modbus_source.hpp"
#include "vibfuse/acquisition/source.hpp"
#include "vibfuse/can/plugin.hpp"
#include "vibfuse/config/schema.hpp"
#include "vibfuse/metrics/series_exporter.hpp"

namespace vibfuse::acquisition {
namespace {

/// The exposition text of a registry, as a scrape would get it.
std::string scrape(prometheus::Registry& r) {
  return prometheus::TextSerializer().Serialize(r.Collect());
}

/// The line of `text` that starts with `prefix`, or "".
std::string line_with(const std::string& text, const std::string& prefix) {
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) {
    if (l.rfind(prefix, 0) == 0) return l;
  }
  return {};
}

TEST(SeriesExporter, ExportsNewSeriesWithTheSourceLabelAndFollowsTheCells) {
  auto reg = std::make_shared<prometheus::Registry>();
  metrics::SeriesExporter ex(*reg);
  SourceMetrics a, b;
  ex.bind(a, {{"source", "dev-a"}});
  ex.bind(b, {{"source", "dev-b"}});
  ex.update();
  EXPECT_EQ(line_with(scrape(*reg), "vibfuse_source_y"), "");  // nothing declared yet
  MetricCell& ca = a.counter("vibfuse_source_y_total", "y", {{"code", "2"}});
  MetricCell& cb = b.counter("vibfuse_source_y_total", "y", {{"code", "2"}});
  MetricCell& st = declare_connection_state(a, {});
  ca.add(4);
  cb.add(1);
  set_state(st, ConnectionState::connecting);
  ex.update();
  std::string text = scrape(*reg);
  EXPECT_EQ(line_with(text, "vibfuse_source_y_total{code=\"2\",source=\"dev-a\"}"),
            "vibfuse_source_y_total{code=\"2\",source=\"dev-a\"} 4");
  EXPECT_EQ(line_with(text, "vibfuse_source_y_total{code=\"2\",source=\"dev-b\"}"),
            "vibfuse_source_y_total{code=\"2\",source=\"dev-b\"} 1");
  EXPECT_EQ(
      line_with(text, "vibfuse_source_connection_state{source=\"dev-a\",state=\"connecting\"}"),
      "vibfuse_source_connection_state{source=\"dev-a\",state=\"connecting\"} 1");
  EXPECT_EQ(
      line_with(text, "vibfuse_source_connection_state{source=\"dev-a\",state=\"disconnected\"}"),
      "vibfuse_source_connection_state{source=\"dev-a\",state=\"disconnected\"} 0");
  set_state(st, ConnectionState::connected);
  ca.add(1);
  ex.update();
  text = scrape(*reg);
  EXPECT_NE(line_with(text, "vibfuse_source_y_total{code=\"2\",source=\"dev-a\"} 5"), "");
  EXPECT_NE(
      line_with(text, "vibfuse_source_connection_state{source=\"dev-a\",state=\"connected\"} 1"),
      "");
  EXPECT_NE(
      line_with(text, "vibfuse_source_connection_state{source=\"dev-a\",state=\"connecting\"} 0"),
      "");
  // clear() (a reload) removes the series; the families stay, empty.
  ex.clear();
  text = scrape(*reg);
  EXPECT_EQ(line_with(text, "vibfuse_source_y_total{"), "");
  EXPECT_EQ(ex.rejected(), 0U);
}

TEST(SeriesExporter, NameClashWithAnotherTypeIsRejectedNotThrown) {
  auto reg = std::make_shared<prometheus::Registry>();
  prometheus::BuildGauge().Name("vibfuse_source_z_total").Help("a gauge").Register(*reg);
  metrics::SeriesExporter ex(*reg);
  SourceMetrics a;
  ex.bind(a, {{"source", "dev"}});
  a.counter("vibfuse_source_z_total", "counter").add();
  a.gauge("vibfuse_source_fine", "fine").set(2);
  ex.update();
  EXPECT_EQ(ex.rejected(), 1U);
  EXPECT_NE(line_with(scrape(*reg), "vibfuse_source_fine{source=\"dev\"} 2"), "");
}

/// promtool's findings on `text` (exit status and output), as the integration tests run it.
std::pair<int, std::string> promtool_check(const char* promtool, const std::string& text) {
  const std::string in = ::testing::TempDir() + "/lint.prom";
  const std::string out = ::testing::TempDir() + "/lint.out";
  std::ofstream(in) << text;
  const int rc = std::system(
      (std::string(promtool) + " check metrics < " + in + " > " + out + " 2>&1").c_str());
  std::ostringstream findings;
  findings << std::ifstream(out).rdbuf();
  return {rc, findings.str()};
}

/// Runs a real plugin built from `yaml` just long enough to declare its series into `table`
/// (plugins declare when run() starts), with one writer per stream at `rate_hz`.
void declare_from(const SourceDescriptor& d, const std::string& yaml, SourceMetrics& table) {
  config::Diagnostics diag("test");
  const YAML::Node n = config::load_string(yaml, diag);
  auto plugin = d.create(config::RawNode{n, "settings"}, config::Context{diag, "settings"});
  ASSERT_TRUE(plugin) << diag.to_string();
  std::vector<std::unique_ptr<StreamQueue>> queues;
  std::vector<std::unique_ptr<StreamWriter>> writers;
  SourceCounters counters;
  SourceContext ctx;
  for (const auto& name : plugin->stream_names()) {
    queues.push_back(std::make_unique<StreamQueue>(4));
    writers.push_back(std::make_unique<StreamWriter>(
        0, StreamBinding{.name = name, .nominal_rate_hz = 100}, *queues.back()));
    ctx.writers.push_back(writers.back().get());
  }
  ctx.counters = &counters;
  ctx.metrics = &table;
  ctx.source_name = d.type;
  std::stop_source stop;
  ctx.stop = stop.get_token();
  std::jthread t([&] {
    try {
      plugin->run(ctx);
    } catch (const std::exception&) {
      // A missing device or file is fine here: the series are declared before it matters.
    }
  });
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (table.size() == 0 && std::chrono::steady_clock::now() < end) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  stop.request_stop();
  t.join();  // declaration is complete once run() has returned
  ASSERT_GT(table.size(), 0U) << d.type << " declared nothing";
}

TEST(SeriesExporter, PromtoolFindsNothingToLintInEveryPluginsSeries) {
  const char* promtool = "/usr/bin/promtool";
  if (access(promtool, X_OK) != 0) {
    // tools/install-deps.sh test installs it; a developer machine may not have it.
    GTEST_SKIP() << "promtool not installed (Debian package prometheus)";
  }
  auto reg = std::make_shared<prometheus::Registry>();
  metrics::SeriesExporter ex(*reg);
  // The series the real plugins declare (a refused Modbus port, a missing CAN interface, a
  // one-line candump log: no peer needed), each as two sources sharing the families.
  const std::string log = ::testing::TempDir() + "/lint.log";
  std::ofstream(log) << "(1.0) vcan0 100#0100020000\n";
  const std::string modbus = R"(transport: tcp
host: 127.0.0.1
port: 1
reconnect_initial_s: 0.01
streams:
  - {name: a, address: 0, poll_period_s: 0.01}
  - {name: b, address: 10, poll_period_s: 0.1, block: {counter_address: 9, samples: 4}}
)";
  const std::string can = "layouts: [{id: 0x100, stream: s, samples_per_frame: 2}]\n";
  std::vector<std::unique_ptr<SourceMetrics>> tables;
  const auto add = [&](const SourceDescriptor& d, const std::string& yaml,
                       const std::string& name) {
    tables.push_back(std::make_unique<SourceMetrics>());
    declare_from(d, yaml, *tables.back());
    ex.bind(*tables.back(), {{"source", name}});
  };
  for (const char* name : {"daq1", "daq2"}) add(modbus_source_descriptor(), modbus, name);
  for (const char* name : {"can1", "can2"}) {
    add(can::socketcan_source_descriptor(), "interface: vfnone0\n" + can, name);
  }
  add(can::candump_source_descriptor(), "file: " + log + "\nspeed: 0\n" + can, "replay");
  // And a synthetic table with every kind of value.
  SourceMetrics synthetic;
  ex.bind(synthetic, {{"source", "dev"}});
  synthetic.counter("vibfuse_source_lint_exceptions_total", "Exceptions.", {{"code", "2"}}).add();
  synthetic.gauge("vibfuse_source_lint_level", "A level.").set(-0.5);
  declare_connection_state(synthetic, {{"device", "127.0.0.1:502"}});
  ex.update();
  EXPECT_EQ(ex.rejected(), 0U);
  const std::string text = scrape(*reg);
  for (const char* family :
       {"vibfuse_source_modbus_exceptions_total", "vibfuse_source_can_error_frames_total",
        "vibfuse_source_can_bus_state", "vibfuse_source_candump_malformed_lines_total",
        "vibfuse_source_connection_state", "vibfuse_source_behind_nominal_rate"}) {
    EXPECT_NE(text.find(std::string("# TYPE ") + family + " "), std::string::npos) << family;
  }
  const auto [rc, findings] = promtool_check(promtool, text);
  EXPECT_EQ(rc, 0) << findings << "\n" << text;
  EXPECT_EQ(findings, "") << text;
}

}  // namespace
}  // namespace vibfuse::acquisition
