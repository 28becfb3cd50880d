// The plugin-metrics hook: SourceMetrics declares, finds and refuses series by the Prometheus
// naming rules and publishes them to a concurrent reader; CounterMirror carries per-instance
// counters into cells that survive instance restarts; SourceHost hands one table to every
// instance of its plugin. Part of acquisition_tests, so tools/ci-tsan.sh runs it under TSan.
#include <gtest/gtest.h>

#include <stdexcept>
#include <thread>

#include "helpers.hpp"
#include "vibfuse/acquisition/host.hpp"

namespace vibfuse::acquisition {
namespace {

using namespace std::chrono_literals;

TEST(SourceMetrics, DeclaredSeriesArePublishedWithTheirLabels) {
  SourceMetrics t;
  EXPECT_EQ(t.size(), 0U);
  MetricCell& c2 = t.counter("vibfuse_source_x_exceptions_total", "help", {{"code", "2"}});
  MetricCell& c3 = t.counter("vibfuse_source_x_exceptions_total", "help", {{"code", "3"}});
  MetricCell& g = t.gauge("vibfuse_source_x_level", "help");
  ASSERT_EQ(t.size(), 3U);
  EXPECT_NE(&c2, &c3);
  c2.add();
  c2.add(2);
  g.set(-1.5);
  const MetricSeries* s2 = t.find("vibfuse_source_x_exceptions_total", {{"code", "2"}});
  const MetricSeries* s3 = t.find("vibfuse_source_x_exceptions_total", {{"code", "3"}});
  ASSERT_NE(s2, nullptr);
  ASSERT_NE(s3, nullptr);
  EXPECT_EQ(s2->cell.value(), 3.0);
  EXPECT_EQ(s3->cell.value(), 0.0);
  EXPECT_EQ(s2->type, MetricType::counter);
  EXPECT_EQ(t.find("vibfuse_source_x_level")->cell.value(), -1.5);
  EXPECT_EQ(t.find("vibfuse_source_x_exceptions_total", {{"code", "9"}}), nullptr);
}

TEST(SourceMetrics, RedeclaringReturnsTheSameCell) {
  // What a restarted plugin instance does: same names and labels, the count carries on.
  SourceMetrics t;
  t.counter("vibfuse_source_x_total", "h", {{"a", "1"}}).add(5);
  MetricCell& again = t.counter("vibfuse_source_x_total", "h", {{"a", "1"}});
  EXPECT_EQ(again.value(), 5.0);
  EXPECT_EQ(t.size(), 1U);
  MetricCell& st = t.state_set("vibfuse_source_x_state", "h", {}, {"off", "on"}, 0);
  st.set(1);
  // A re-declared state set keeps its current state instead of resetting to `initial`.
  EXPECT_EQ(t.state_set("vibfuse_source_x_state", "h", {}, {"off", "on"}, 0).value(), 1.0);
}

TEST(SourceMetrics, InvalidDeclarationsThrowWithTheName) {
  SourceMetrics t;
  const auto throws = [](auto f, const char* what) {
    try {
      f();
      ADD_FAILURE() << "no exception for " << what;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("metric '"), std::string::npos) << e.what();
    }
  };
  throws([&] { t.counter("vibfuse_source_x", "h"); }, "counter without _total");
  throws([&] { t.gauge("vibfuse_source_x_total", "h"); }, "gauge with _total");
  throws([&] { t.gauge("9bad", "h"); }, "leading digit");
  throws([&] { t.gauge("bad-name", "h"); }, "dash");
  throws([&] { t.gauge("vibfuse_ok", "h", {{"source", "x"}}); }, "reserved label source");
  throws([&] { t.gauge("vibfuse_ok", "h", {{"__x", "x"}}); }, "reserved label prefix");
  throws([&] { t.gauge("vibfuse_ok", "h", {{"a:b", "x"}}); }, "colon in label");
  throws([&] { t.state_set("vibfuse_ok", "h", {}, {}); }, "empty state set");
  throws([&] { t.state_set("vibfuse_ok", "h", {{"state", "x"}}, {"a"}); }, "label state");
  t.gauge("vibfuse_kind", "h");
  throws([&] { t.state_set("vibfuse_kind", "h", {}, {"a"}); }, "type change");
  EXPECT_EQ(t.size(), 1U);  // nothing half-declared
}

TEST(SourceMetrics, FullTableHandsOutAnUnexportedCellAndCountsIt) {
  SourceMetrics t;
  for (std::size_t i = 0; i < SourceMetrics::kCapacity; ++i) {
    t.gauge("vibfuse_g", "h", {{"i", std::to_string(i)}});
  }
  MetricCell& extra = t.gauge("vibfuse_g", "h", {{"i", "extra"}});
  extra.set(1);
  EXPECT_EQ(t.size(), SourceMetrics::kCapacity);
  EXPECT_EQ(t.overflow(), 1U);
  EXPECT_EQ(t.find("vibfuse_g", {{"i", "extra"}}), nullptr);
}

TEST(SourceMetrics, ReaderThreadSeesOnlyCompleteEntries) {
  // A scrape thread reads while the plugin thread declares and counts: every published entry has
  // its name and labels (TSan checks the ordering in tools/ci-tsan.sh builds).
  SourceMetrics t;
  std::atomic<bool> done{false};
  std::jthread reader([&] {
    while (!done.load()) {
      const std::size_t n = t.size();
      for (std::size_t i = 0; i < n; ++i) {
        ASSERT_EQ(t.at(i).name, "vibfuse_c_total");
        ASSERT_EQ(t.at(i).labels.size(), 1U);
        (void)t.at(i).cell.value();
      }
    }
  });
  for (int i = 0; i < 200; ++i) t.counter("vibfuse_c_total", "h", {{"i", std::to_string(i)}}).add();
  done = true;
  reader.join();
  EXPECT_EQ(t.size(), 200U);
}

TEST(CounterMirror, CarriesGrowthOfEachInstanceIntoThePersistentCell) {
  SourceMetrics t;
  MetricCell& cell = t.counter("vibfuse_m_total", "h");
  for (int instance = 0; instance < 3; ++instance) {
    std::atomic<std::uint64_t> own{0};  // a plugin instance's counter, starting at 0 every time
    CounterMirror m;
    m.link(own, cell);
    own = 4;
    m.sync();
    own = 7;
    m.sync();
    m.sync();  // no growth, nothing added
  }
  EXPECT_EQ(cell.value(), 21.0);
}

/// Declares a counter and a state set and bumps the counter once per run; fails its first two
/// runs, so the host builds three instances.
class CountingPlugin final : public SourcePlugin {
 public:
  [[nodiscard]] std::vector<std::string> stream_names() const override { return {"s"}; }
  void run(SourceContext& ctx) override {
    ASSERT_NE(ctx.metrics, nullptr);
    ctx.metrics->counter("vibfuse_source_test_runs_total", "runs", {{"device", "d"}}).add();
    MetricCell& st = declare_connection_state(*ctx.metrics, {{"device", "d"}});
    set_state(st, ConnectionState::connected);
    if (runs_.fetch_add(1) < 2) throw std::runtime_error("flaky");
    while (!ctx.stop.stop_requested()) std::this_thread::sleep_for(1ms);
  }
  static inline std::atomic<int> runs_{0};
};

SourceSpec counting_spec(const SourceDescriptor& d, StreamQueue& q) {
  SourceSpec spec;
  spec.name = "dev1";
  spec.descriptor = &d;
  spec.settings = config::RawNode{YAML::Node(YAML::NodeType::Map), "settings"};
  StreamSetup st;
  st.binding.name = "s";
  st.queue = &q;
  spec.streams.push_back(st);
  spec.backoff.initial_s = 0.001;
  spec.backoff.max_s = 0.002;
  return spec;
}

TEST(SourceHostMetrics, OneTableForEveryInstanceOfThePlugin) {
  const SourceDescriptor d{.type = "counting",
                           .summary = "test",
                           .settings_markdown = [] { return std::string(); },
                           .create = [](const config::RawNode&,
                                        const config::Context&) -> std::unique_ptr<SourcePlugin> {
                             return std::make_unique<CountingPlugin>();
                           }};
  StreamQueue q(4);
  CountingPlugin::runs_ = 0;
  SourceHost host(counting_spec(d, q));
  host.start();
  ASSERT_TRUE(test::wait_for([&] { return CountingPlugin::runs_.load() >= 3; }, 20s));
  ASSERT_TRUE(test::wait_for([&] { return host.running(); }, 20s));
  host.stop();
  const MetricSeries* runs = host.metrics().find("vibfuse_source_test_runs_total");
  ASSERT_NE(runs, nullptr);
  EXPECT_EQ(runs->cell.value(), 3.0);  // three instances, one table
  EXPECT_EQ(host.metrics().size(), 2U);
  const MetricSeries* st = host.metrics().find("vibfuse_source_connection_state");
  ASSERT_NE(st, nullptr);
  EXPECT_EQ(st->states, (std::vector<std::string>{"disconnected", "connecting", "connected"}));
}

}  // namespace
}  // namespace vibfuse::acquisition
