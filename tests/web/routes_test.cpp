// The server's own routes without sockets: every status they give, the JSON they build (always
// valid, whatever bytes a client sent), and the acknowledgement reaching the event bus.
#include <gtest/gtest.h>
#include <prometheus/gauge.h>
#include <prometheus/registry.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "vibfuse/web/routes.hpp"

namespace vibfuse::web {
namespace {

using nlohmann::json;

struct Fixture {
  prometheus::Registry registry;
  std::vector<prometheus::MetricFamily> families;
  std::vector<outputs::ChannelInfo> channels = {
      {0, "mill.de.x", 25600.0, {{"machine", "mill1"}, {"point", "de"}, {"axis", "x"}}},
      {1, "mill.nde.y", 25600.0, {{"machine", "mill1"}, {"point", "nde"}, {"axis", "y"}}}};
  TrendStore trends;
  outputs::EventBus bus;
  RouteView view() {
    families = registry.Collect();
    RouteView v;
    v.families = &families;
    v.channels = &channels;
    v.trends = &trends;
    v.assets = &embedded_assets();
    v.events = &bus;
    v.token = "tok-123";
    return v;
  }
  Fixture() {
    // The monitoring publisher's families are in base units (docs/metrics.md); the JSON API gives
    // the indicators back under their names and units (3.25e-3 m/s -> velocity_rms_mm_s 3.25).
    auto& vel = prometheus::BuildGauge()
                    .Name("vibfuse_velocity_rms_meters_per_second")
                    .Help("h")
                    .Register(registry);
    vel.Add({{"channel", "mill.de.x"}}).Set(3.25e-3);
    vel.Add({{"channel", "mill.nde.y"}}).Set(1.5e-3);
    prometheus::BuildGauge()
        .Name("vibfuse_kurtosis_ratio")
        .Help("h")
        .Register(registry)
        .Add({{"channel", "mill.de.x"}})
        .Set(2.5);
    auto& st = prometheus::BuildGauge().Name("vibfuse_alarm_state").Help("h").Register(registry);
    st.Add({{"channel", "mill.de.x"}, {"alarm", "velocity_rms_mm_s"}}).Set(2);
    auto& def =
        prometheus::BuildGauge().Name("vibfuse_bearing_defect_hz").Help("h").Register(registry);
    def.Add({{"channel", "mill.de.x"}, {"defect", "bpfo"}}).Set(6.1);
    def.Add({{"channel", "mill.de.x"}, {"defect", "bpfi"}}).Set(std::nan(""));
    prometheus::BuildGauge()
        .Name("vibfuse_channel_degraded")
        .Help("h")
        .Register(registry)
        .Add({{"channel", "mill.nde.y"}})
        .Set(1);
  }
};

Request get(std::string target) {
  Request r;
  r.target = std::move(target);
  return r;
}

Request post(std::string target, std::string auth = {}) {
  Request r;
  r.method = "POST";
  r.target = std::move(target);
  r.authorization = std::move(auth);
  return r;
}

TEST(WebRoutes, QueryParsingDecodes) {
  const auto q = parse_query("/x?channel=a%20b&samples=12&flag&bad=%zz&plus=a+b");
  EXPECT_EQ(q.at("channel"), "a b");
  EXPECT_EQ(q.at("samples"), "12");
  EXPECT_EQ(q.at("flag"), "");
  EXPECT_EQ(q.at("bad"), "%zz");
  EXPECT_EQ(q.at("plus"), "a b");
  EXPECT_EQ(path_of("/a/b?c=d"), "/a/b");
  std::uint64_t n = 0;
  EXPECT_TRUE(parse_count("4096", 10000, n));
  EXPECT_EQ(n, 4096U);
  for (const char* bad : {"", "0", "-3", "12x", " 1", "10001", "99999999999999999999"}) {
    EXPECT_FALSE(parse_count(bad, 10000, n)) << bad;
  }
}

TEST(WebRoutes, ErrorBodiesAreValidJsonWhateverTheQueryHeld) {
  // Invalid UTF-8 (a lone continuation byte, a truncated sequence, an overlong NUL) and control
  // characters all come back as a parseable JSON document.
  for (const std::string& bad : {std::string("\xff\xfe"), std::string("a\xc3"),
                                 std::string("\xc0\x80"), std::string("\x01\"\\")}) {
    const Reply r = json_error(404, "unknown channel '" + bad + "'");
    EXPECT_EQ(r.status, 404U);
    json j;
    ASSERT_NO_THROW(j = json::parse(r.body)) << r.body;
    EXPECT_TRUE(j["error"].is_string());
  }
  Fixture f;
  const Reply r = route(f.view(), get("/api/v1/trends?channel=%ff%c3"));
  EXPECT_EQ(r.status, 404U);
  EXPECT_TRUE(json::accept(r.body)) << r.body;
}

TEST(WebRoutes, MetricsAreTheRegistryInTextFormat) {
  Fixture f;
  const Reply r = route(f.view(), get("/metrics"));
  EXPECT_EQ(r.status, 200U);
  EXPECT_EQ(r.content_type, "text/plain; version=0.0.4; charset=utf-8");
  EXPECT_NE(r.body.find("# TYPE vibfuse_kurtosis_ratio gauge"), std::string::npos);
  EXPECT_NE(r.body.find("vibfuse_kurtosis_ratio{channel=\"mill.de.x\"} 2.5"), std::string::npos)
      << r.body;
  const Reply p = route(f.view(), post("/metrics"));
  EXPECT_EQ(p.status, 405U);
  ASSERT_EQ(p.headers.size(), 1U);
  EXPECT_EQ(p.headers[0], (std::pair<std::string, std::string>{"Allow", "GET"}));
}

TEST(WebRoutes, StaticFilesAndTraversal) {
  Fixture f;
  const Reply index = route(f.view(), get("/"));
  EXPECT_EQ(index.status, 200U);
  EXPECT_EQ(index.content_type, "text/html; charset=utf-8");
  EXPECT_NE(index.body.find("<html"), std::string::npos);
  const Reply js = route(f.view(), get("/ui/vendor/uPlot.iife.min.js"));
  EXPECT_EQ(js.status, 200U);
  EXPECT_EQ(js.content_type, "text/javascript; charset=utf-8");
  EXPECT_GT(js.body.size(), 10000U);
  for (const char* climb : {"/ui/../../etc/passwd", "/ui/%2e%2e/%2e%2e/etc/passwd",
                            "/../etc/passwd", "/ui/vendor/..%2f..%2findex.html"}) {
    const Reply r = route(f.view(), get(climb));
    EXPECT_EQ(r.status, 400U) << climb;
    EXPECT_EQ(r.rejected, "path_traversal") << climb;
  }
  const Reply missing = route(f.view(), get("/ui/nope.js"));
  EXPECT_EQ(missing.status, 404U);
  EXPECT_TRUE(json::accept(missing.body));
}

TEST(WebRoutes, AcknowledgeNeedsTheBearerToken) {
  Fixture f;
  outputs::EventBus::Reader reader(f.bus);
  auto v = f.view();
  EXPECT_EQ(route(v, post("/api/v1/alarms/ack")).status, 401U);
  EXPECT_EQ(route(v, post("/api/v1/alarms/ack", "Bearer tok-124")).status, 401U);
  EXPECT_EQ(route(v, post("/api/v1/alarms/ack", "Bearer tok-12")).status, 401U);
  EXPECT_EQ(route(v, post("/api/v1/alarms/ack", "Basic tok-123")).status, 401U);
  EXPECT_EQ(route(v, get("/api/v1/alarms/ack")).status, 405U);
  EXPECT_EQ(route(v, post("/api/v1/alarms/ack?channel=nope", "Bearer tok-123")).status, 404U);
  EXPECT_EQ(route(v, post("/api/v1/alarms/ack?chanel=x", "Bearer tok-123")).status, 400U);
  Request form = post("/api/v1/alarms/ack", "Bearer tok-123");
  form.body = "channel=mill.nde.y";  // a form body must not become "every channel"
  EXPECT_EQ(route(v, form).status, 400U);
  Request cross = post("/api/v1/alarms/ack", "Bearer tok-123");
  cross.origin = "http://evil.example";
  cross.host = "127.0.0.1:9787";
  EXPECT_EQ(route(v, cross).status, 403U);
  outputs::Event e;
  EXPECT_FALSE(reader.next(e)) << "a refused request reached the bus";

  Request same = post("/api/v1/alarms/ack?channel=mill.nde.y", "Bearer tok-123");
  same.origin = "http://127.0.0.1:9787";
  same.host = "127.0.0.1:9787";
  const Reply ok = route(v, same);
  EXPECT_EQ(ok.status, 202U) << ok.body;
  EXPECT_EQ(json::parse(ok.body)["channel"], "mill.nde.y");
  ASSERT_TRUE(reader.next(e));
  EXPECT_EQ(e.kind, outputs::EventKind::kAcknowledge);
  EXPECT_EQ(e.channel, 1U);

  v.token.clear();  // no token file: writes are disabled
  const Reply off = route(v, post("/api/v1/alarms/ack", "Bearer tok-123"));
  EXPECT_EQ(off.status, 403U);
  EXPECT_EQ(off.rejected, "forbidden");
}

TEST(WebRoutes, RelearnAndCaptureRequestsNeedTheTokenAndReachTheBus) {
  Fixture f;
  outputs::EventBus::Reader reader(f.bus);
  auto v = f.view();
  for (const char* p : {"/api/v1/baselines/relearn", "/api/v1/capture?channel=mill.de.x"}) {
    EXPECT_EQ(route(v, post(p)).status, 401U) << p;
    EXPECT_EQ(route(v, post(p, "Bearer tok-124")).status, 401U) << p;
    EXPECT_EQ(route(v, get(p)).status, 405U) << p;
  }
  // A capture names its channel; an unknown one is 404.
  EXPECT_EQ(route(v, post("/api/v1/capture", "Bearer tok-123")).status, 400U);
  EXPECT_EQ(route(v, post("/api/v1/capture?channel=nope", "Bearer tok-123")).status, 404U);
  outputs::Event e;
  EXPECT_FALSE(reader.next(e)) << "a refused request reached the bus";

  EXPECT_EQ(route(v, post("/api/v1/baselines/relearn", "Bearer tok-123")).status, 202U);
  ASSERT_TRUE(reader.next(e));
  EXPECT_EQ(e.kind, outputs::EventKind::kRelearn);
  EXPECT_EQ(e.channel, outputs::kAllChannels);
  EXPECT_EQ(route(v, post("/api/v1/baselines/relearn?channel=mill.nde.y", "Bearer tok-123")).status,
            202U);
  ASSERT_TRUE(reader.next(e));
  EXPECT_EQ(e.kind, outputs::EventKind::kRelearn);
  EXPECT_EQ(e.channel, 1U);
  const Reply cap = route(v, post("/api/v1/capture?channel=mill.de.x", "Bearer tok-123"));
  EXPECT_EQ(cap.status, 202U) << cap.body;
  ASSERT_TRUE(reader.next(e));
  EXPECT_EQ(e.kind, outputs::EventKind::kManual);
  EXPECT_EQ(e.channel, 0U);
  EXPECT_EQ(e.sample_index, -1);  // from the recorder's next sample
}

TEST(WebRoutes, OverviewJoinsLabelsAndSeries) {
  Fixture f;
  const Reply r = route(f.view(), get("/api/v1/overview"));
  ASSERT_EQ(r.status, 200U);
  const json j = json::parse(r.body);
  ASSERT_EQ(j["channels"].size(), 2U);
  const json& a = j["channels"][0];
  EXPECT_EQ(a["name"], "mill.de.x");
  EXPECT_EQ(a["labels"]["point"], "de");
  EXPECT_DOUBLE_EQ(a["indicators"]["velocity_rms_mm_s"].get<double>(), 3.25);
  ASSERT_EQ(a["alarms"].size(), 1U);
  EXPECT_EQ(a["alarms"][0]["level"], 2.0);
  EXPECT_TRUE(a["degraded"].is_null());
  EXPECT_DOUBLE_EQ(a["bearing_defects_hz"]["bpfo"].get<double>(), 6.1);
  EXPECT_TRUE(a["bearing_defects_hz"]["bpfi"].is_null());  // NaN: not known yet
  EXPECT_TRUE(j["channels"][1]["bearing_defects_hz"].empty());
  EXPECT_EQ(j["channels"][1]["degraded"], 1.0);
}

TEST(WebRoutes, TrendsKeepTheLastPoints) {
  Fixture f;
  TrendStore small(3);
  auto& g = prometheus::BuildGauge()
                .Name("vibfuse_velocity_rms_meters_per_second")
                .Help("h")
                .Register(f.registry);
  for (int i = 0; i < 5; ++i) {
    g.Add({{"channel", "mill.de.x"}}).Set(i * 1e-3);  // i mm/s
    small.sample(f.registry.Collect(), 100.0 + i);
  }
  const json j = json::parse(small.reply("mill.de.x").body);
  EXPECT_EQ(j["time_s"], json({102.0, 103.0, 104.0}));
  EXPECT_EQ(j["series"]["velocity_rms_mm_s"], json({2.0, 3.0, 4.0}));
  EXPECT_EQ(j["series"]["kurtosis"], json({2.5, 2.5, 2.5}));
  EXPECT_TRUE(j["series"]["envelope_rms_m_s2"][0].is_null());  // never exported: NaN -> null
  EXPECT_EQ(small.reply("nope").status, 404U);
  EXPECT_EQ(route(f.view(), get("/api/v1/trends")).status, 400U);
}

TEST(WebRoutes, TokenComparison) {
  EXPECT_TRUE(token_matches("abc", "abc"));
  EXPECT_FALSE(token_matches("abd", "abc"));
  EXPECT_FALSE(token_matches("ab", "abc"));
  EXPECT_FALSE(token_matches("", ""));
}

}  // namespace
}  // namespace vibfuse::web
