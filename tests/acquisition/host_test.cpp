// SourceHost and run_supervised: a plugin that throws or returns early is rebuilt after a growing
// backoff, counted; stop() is prompt even mid-backoff; a plugin ignoring stop is reported.
#include <gtest/gtest.h>

#include <mutex>

#include "helpers.hpp"
#include "vibfuse/acquisition/host.hpp"

namespace vibfuse::acquisition {
namespace {

using namespace std::chrono_literals;
using test::wait_for;

/// Settings of the test plugin: fail `fail_times` times (throwing, or returning when
/// `return_early`), then run until stopped; `ignore_stop` makes it spin until `release`.
struct FlakySettings {
  int fail_times = 0;
  bool return_early = false;
  bool ignore_stop = false;
  std::string stream = "s";
  static const config::Schema<FlakySettings>& schema() {
    static const config::Schema<FlakySettings> s = [] {
      config::Schema<FlakySettings> sc("flaky");
      sc.field("fail_times", &FlakySettings::fail_times, {.doc = "failures", .min = 0})
          .field("return_early", &FlakySettings::return_early, {.doc = "return, not throw"})
          .field("ignore_stop", &FlakySettings::ignore_stop, {.doc = "ignore the stop token"})
          .field("stream", &FlakySettings::stream, {.doc = "stream name"});
      return sc;
    }();
    return s;
  }
};

std::atomic<int> g_runs{0};
std::atomic<bool> g_release{false};

class FlakyPlugin final : public SourcePlugin {
 public:
  explicit FlakyPlugin(FlakySettings s) : s_(std::move(s)) {}
  [[nodiscard]] std::vector<std::string> stream_names() const override { return {s_.stream}; }
  void run(SourceContext& ctx) override {
    const int run = g_runs.fetch_add(1);
    // Each attempt writes 10 samples counting from 0, like a device that restarts its counter.
    std::vector<double> v(10, static_cast<double>(run));
    ctx.writers.at(0)->write(0, v, 0);
    if (run < s_.fail_times) {
      if (s_.return_early) return;
      throw std::runtime_error("simulated device failure");
    }
    if (s_.ignore_stop) {
      while (!g_release.load()) std::this_thread::sleep_for(1ms);
      return;
    }
    while (!ctx.stop.stop_requested()) std::this_thread::sleep_for(1ms);
  }

 private:
  FlakySettings s_;
};

SourceDescriptor flaky_descriptor() {
  return SourceDescriptor{.type = "flaky",
                          .summary = "test plugin",
                          .settings_markdown = [] { return FlakySettings::schema().markdown(); },
                          .create = [](const config::RawNode& n,
                                       const config::Context& c) -> std::unique_ptr<SourcePlugin> {
                            auto s = FlakySettings::schema().parse(n.node, c);
                            if (!s) return nullptr;
                            return std::make_unique<FlakyPlugin>(*s);
                          }};
}

SourceSpec spec_for(const SourceDescriptor& d, const std::string& yaml, StreamQueue& q,
                    Backoff backoff) {
  SourceSpec spec;
  spec.name = "test";
  spec.descriptor = &d;
  spec.settings = config::RawNode{YAML::Load(yaml), "sources[0].settings"};
  spec.streams.push_back(StreamSetup{0, StreamBinding{"s", 1000.0, {}}, &q});
  spec.backoff = backoff;
  return spec;
}

TEST(SourceHost, RestartsAThrowingPluginWithGrowingBackoff) {
  g_runs = 0;
  const auto d = flaky_descriptor();
  StreamQueue q(16);
  SourceHost host(spec_for(d, "{fail_times: 3}", q, Backoff{0.02, 0.08, 2.0, 60.0}));
  const auto t0 = std::chrono::steady_clock::now();
  host.start();
  ASSERT_TRUE(wait_for([&] { return g_runs.load() >= 4 && host.running(); }));
  const std::chrono::duration<double> took = std::chrono::steady_clock::now() - t0;
  EXPECT_EQ(host.restarts(), 3U);
  // Three waits of 0.02, 0.04 and 0.08 s: the backoff cannot have been skipped.
  EXPECT_GE(took.count(), 0.02 + 0.04 + 0.08);
  EXPECT_TRUE(host.stop());
  EXPECT_FALSE(host.running());
  // Every attempt's samples arrive; the block of each rebuilt instance is flagged as a restart.
  auto got = test::drain(q);
  ASSERT_EQ(got.size(), 4U);
  for (std::size_t i = 0; i < got.size(); ++i) {
    EXPECT_TRUE(got[i].flags & kBlockRestart) << i;
    EXPECT_EQ(got[i].samples.front(), static_cast<double>(i));
  }
}

TEST(SourceHost, EarlyReturnCountsAsFailure) {
  g_runs = 0;
  const auto d = flaky_descriptor();
  StreamQueue q(16);
  SourceHost host(
      spec_for(d, "{fail_times: 2, return_early: true}", q, Backoff{0.01, 0.01, 2.0, 60.0}));
  host.start();
  ASSERT_TRUE(wait_for([&] { return g_runs.load() >= 3 && host.running(); }));
  EXPECT_EQ(host.restarts(), 2U);
  EXPECT_TRUE(host.stop());
}

TEST(SourceHost, StopIsPromptDuringALongBackoff) {
  g_runs = 0;
  const auto d = flaky_descriptor();
  StreamQueue q(16);
  // Always failing, 30 s backoff: stop() must interrupt the wait rather than sit it out.
  SourceHost host(spec_for(d, "{fail_times: 1000}", q, Backoff{30.0, 30.0, 2.0, 60.0}));
  host.start();
  ASSERT_TRUE(wait_for([&] { return host.restarts() >= 1; }));
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_TRUE(host.stop());
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 10s);
  EXPECT_EQ(g_runs.load(), 1);
}

TEST(SourceHost, ReportsAPluginThatIgnoresStop) {
  g_runs = 0;
  g_release = false;
  const auto d = flaky_descriptor();
  StreamQueue q(16);
  auto spec = spec_for(d, "{ignore_stop: true}", q, Backoff{});
  spec.stop_timeout = 50ms;
  {
    SourceHost host(std::move(spec));
    host.start();
    ASSERT_TRUE(wait_for([&] { return host.running(); }));
    EXPECT_FALSE(host.stop()) << "stop() is bounded and says the thread did not end";
    g_release = true;  // the destructor joins once the plugin finally returns
  }
  EXPECT_EQ(g_runs.load(), 1) << "a run ending after stop was requested is not restarted";
}

TEST(SourceHost, UnboundStreamIsAFailureNotACrash) {
  g_runs = 0;
  const auto d = flaky_descriptor();
  StreamQueue q(16);
  SourceHost host(spec_for(d, "{stream: other}", q, Backoff{0.01, 0.01, 2.0, 60.0}));
  host.start();
  ASSERT_TRUE(wait_for([&] { return host.restarts() >= 2; }));
  EXPECT_EQ(g_runs.load(), 0) << "run() is never entered with a missing writer";
  EXPECT_TRUE(host.stop());
}

TEST(ValidateSource, ReturnsStreamNamesOrDiagnostics) {
  const auto d = flaky_descriptor();
  config::Diagnostics diag("test.yaml");
  auto ok = validate_source(d, config::RawNode{YAML::Load("{stream: piezo1}"), "s"},
                            config::Context{diag, "sources[0].settings"});
  ASSERT_TRUE(ok.has_value());
  EXPECT_EQ(*ok, std::vector<std::string>{"piezo1"});
  EXPECT_TRUE(diag.ok());
  auto bad = validate_source(d, config::RawNode{YAML::Load("{strem: x}"), "s"},
                             config::Context{diag, "sources[0].settings"});
  EXPECT_FALSE(bad.has_value());
  ASSERT_EQ(diag.items().size(), 1U);
  EXPECT_EQ(diag.items()[0].key_path, "sources[0].settings.strem");
}

TEST(RunSupervised, FactoryAndBodyTemplate) {
  SupervisorCounters counters;
  std::stop_source stop;
  int built = 0;
  std::vector<AttemptEnd> ends;
  run_supervised(
      "unit",
      [&]() -> std::unique_ptr<int> {
        ++built;
        if (built == 1) return nullptr;  // could not build
        return std::make_unique<int>(built);
      },
      [&](int& v) {
        if (v == 2) throw std::logic_error("boom");
        stop.request_stop();  // third instance runs until asked to stop
      },
      Backoff{0.001, 0.001, 2.0, 60.0}, stop.get_token(), counters,
      [&](AttemptEnd e) { ends.push_back(e); });
  EXPECT_EQ(built, 3);
  EXPECT_EQ(counters.attempts.load(), 3U);
  EXPECT_EQ(counters.restarts.load(), 2U);
  EXPECT_EQ(counters.build_failures.load(), 1U);
  EXPECT_EQ(ends, (std::vector<AttemptEnd>{AttemptEnd::build_failed, AttemptEnd::threw,
                                           AttemptEnd::stopped}));
}

TEST(RunSupervised, HealthyAttemptResetsTheBackoff) {
  // Without the reset the third attempt would wait 10 s (0.01 s x factor 1000); with it, 0.01 s.
  SupervisorCounters counters;
  std::stop_source stop;
  int attempt = 0;
  const auto t0 = std::chrono::steady_clock::now();
  run_supervised("unit", std::function<bool()>([&] {
                   ++attempt;
                   if (attempt == 1) throw std::runtime_error("fails at once");
                   if (attempt == 2) {
                     std::this_thread::sleep_for(100ms);  // longer than healthy_s
                     throw std::runtime_error("fails after a healthy run");
                   }
                   stop.request_stop();
                   return true;
                 }),
                 Backoff{0.01, 10.0, 1000.0, 0.05}, stop.get_token(), counters);
  EXPECT_EQ(attempt, 3);
  EXPECT_EQ(counters.restarts.load(), 2U);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 5s);
}

TEST(Backoff, SchemaRejectsInvertedBounds) {
  config::Diagnostics diag("t.yaml");
  auto b = Backoff::schema().parse(YAML::Load("{initial_s: 5, max_s: 1}"),
                                   config::Context{diag, "backoff"});
  EXPECT_FALSE(b.has_value());
  ASSERT_FALSE(diag.ok());
  EXPECT_EQ(diag.items()[0].key_path, "backoff.max_s");
}

TEST(SourceRegistry, FindsAndRejectsDuplicates) {
  SourceRegistry r;
  r.add(flaky_descriptor());
  EXPECT_NE(r.find("flaky"), nullptr);
  EXPECT_EQ(r.find("nope"), nullptr);
  EXPECT_THROW(r.add(flaky_descriptor()), std::invalid_argument);
  EXPECT_EQ(r.types(), std::vector<std::string>{"flaky"});
}

}  // namespace
}  // namespace vibfuse::acquisition
