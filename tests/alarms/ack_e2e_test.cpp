// Acknowledging a latched alarm end to end: the monitoring publisher and the daemon's HTTP server
// each run on their own thread, sharing one event bus, as in the daemon. A vibration
// above the alert level latches the alarm; after the vibration has dropped, the state must stay
// raised well past the off-delay (the latch), until POST /api/v1/alarms/ack releases it: the
// state returns to 0, the acknowledgement counter counts it, and the falling transition is
// published on the bus. The HTTP side's refusals (no or a wrong bearer token, GET, unknown channel,
// cross-origin) are checked on the same server.
#include <gtest/gtest.h>

#include "test_support.hpp"

#include <atomic>
#include <chrono>
#include <cmath>
#include <functional>
#include <map>
#include <numbers>
#include <string>
#include <thread>
#include <vector>

#include <fstream>
#include "vibfuse/alarms/publisher.hpp"

#include "vibfuse/web/server.hpp"

namespace vibfuse::alarms {
namespace {

using namespace test;  // NOLINT: http, asio, tcp, metric
using namespace std::chrono_literals;

struct HttpAnswer {
  unsigned status = 0;
  std::string body;
  std::string allow;
};

// A plain blocking Beast client: one request, one answer.
HttpAnswer request(std::uint16_t port, http::verb verb, const std::string& target,
                   const std::map<std::string, std::string>& headers = {}) {
  asio::io_context io;
  tcp::socket s(io);
  s.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port));
  http::request<http::string_body> req{verb, target, 11};
  req.set(http::field::host, "127.0.0.1");
  for (const auto& [k, v] : headers) req.set(k, v);
  req.prepare_payload();
  http::write(s, req);
  boost::beast::flat_buffer buf;
  http::response<http::string_body> res;
  http::read(s, buf, res);
  HttpAnswer a;
  a.status = res.result_int();
  a.body = res.body();
  if (const auto it = res.find(http::field::allow); it != res.end())
    a.allow = std::string(it->value());
  return a;
}

bool wait_for(const std::function<bool()>& cond, std::chrono::seconds timeout = 20s) {
  const auto until = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < until) {
    if (cond()) return true;
    std::this_thread::sleep_for(2ms);
  }
  return cond();
}

TEST(AlarmAcknowledge, HttpPostReleasesALatchedAlarmThroughTheEventBus) {
  constexpr double fs = 5120.0;
  constexpr double f_hz = 400.0;
  // Acceleration RMS of a sine is A/sqrt2: 2.0 -> 1.41 m/s^2 (>= alert 1.0), 0.5 -> 0.35 (below
  // alert x (1 - hysteresis) = 0.9, so the condition is gone). The running condition is a low
  // RMS, so the machine runs in both phases and nothing inhibits the rule.
  const char* yaml =
      "alarms:\n"
      "  rules:\n"
      "    - {indicator: acceleration_rms_m_s2, alert: 1.0, latch: true, on_delay_s: 0,\n"
      "       off_delay_s: 2}\n"
      "  running: {indicator: acceleration_rms_m_s2, threshold: 0.01}\n";
  config::Diagnostics d;
  const auto node = config::load_string(yaml, d);
  auto monitoring = monitoring_publisher_descriptor().create(config::RawNode{node, "settings"},
                                                             config::Context{d, "settings"});
  ASSERT_NE(monitoring, nullptr) << d.to_string();

  const std::vector<outputs::ChannelInfo> channels = {{0, "pump1", fs, {{"machine", "pump"}}},
                                                      {1, "pump2", fs, {{"machine", "pump"}}}};
  outputs::EventBus bus;
  outputs::EventBus::Reader observer(bus);  // the test's own cursor, from before anything runs
  auto registry_ptr = std::make_shared<prometheus::Registry>();
  prometheus::Registry& registry = *registry_ptr;
  std::stop_source stop;

  // Monitoring feed: pump1 only, paced at 20x real time so the stream never stalls (2 s on the
  // host clock) while the test talks HTTP; the amplitude is switched by the test thread.
  std::atomic<double> amplitude{2.0};
  std::atomic<std::int64_t> fed_samples{0};
  outputs::FusedBlock blk;
  const auto t0 = std::chrono::steady_clock::now();
  outputs::PublisherContext mctx;
  mctx.channels = channels;
  mctx.registry = &registry;
  mctx.events = &bus;
  mctx.stop = stop.get_token();
  mctx.next = [&]() -> const outputs::FusedBlock* {
    const double elapsed_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const std::int64_t idx = fed_samples.load();
    if (static_cast<double>(idx) >= 20.0 * fs * elapsed_s) return nullptr;
    blk.channel = 0;
    blk.count = acquisition::kBlockCapacity;
    blk.first_index = idx;
    const double a = amplitude.load();
    for (std::uint32_t i = 0; i < blk.count; ++i) {
      blk.samples[i] =
          a * std::sin(2 * std::numbers::pi * f_hz * static_cast<double>(idx + i) / fs);
    }
    fed_samples.store(idx + blk.count);
    return &blk;
  };
  std::thread mon_thread([&] { monitoring->run(mctx); });
  struct Joiner {
    std::stop_source& s;
    std::thread& a;
    ~Joiner() {
      s.request_stop();
      a.join();
    }
  } joiner{stop, mon_thread};
  const std::string token_file = ::testing::TempDir() + "/ack_e2e_token";
  std::ofstream(token_file) << "  s3cret-token-1234\n";
  web::HttpServer http(registry_ptr, &bus);
  web::HttpSettings hs;
  hs.listen = "127.0.0.1:0";
  hs.auth.token_file = token_file;
  http.start(hs);
  http.set_site({channels, {}});
  const std::uint16_t port = http.port();
  ASSERT_NE(port, 0);
  const std::map<std::string, std::string> auth{{"Authorization", "Bearer s3cret-token-1234"}};

  const std::map<std::string, std::string> rule{{"channel", "pump1"},
                                                {"alarm", "acceleration_rms_m_s2"}};
  const std::map<std::string, std::string> rms{{"channel", "pump1"}};
  const std::string rms_family = "vibfuse_acceleration_rms_meters_per_second_squared";
  const std::map<std::string, std::string> pump1{{"channel", "pump1"}};
  ASSERT_TRUE(wait_for([&] { return metric(registry, "vibfuse_alarm_state", rule) == 1.0; }))
      << "the alarm never rose";
  EXPECT_NEAR(metric(registry, rms_family, rms), 2.0 / std::sqrt(2.0), 0.01);

  // Vibration drops; the indicator follows, the latched state does not, even 6 s of signal (3x
  // the off-delay) later.
  amplitude = 0.5;
  ASSERT_TRUE(wait_for(
      [&] { return std::abs(metric(registry, rms_family, rms) - 0.5 / std::sqrt(2.0)) < 0.01; }));
  const std::int64_t low_from = fed_samples.load();
  ASSERT_TRUE(
      wait_for([&] { return fed_samples.load() > low_from + static_cast<std::int64_t>(6 * fs); }));
  EXPECT_EQ(metric(registry, "vibfuse_alarm_state", rule), 1.0) << "the latch let go by itself";
  const double transitions_before = metric(registry, "vibfuse_alarm_transitions_total", rule);

  // The HTTP side's refusals first: none of them may acknowledge anything.
  const auto anonymous = request(port, http::verb::post, "/api/v1/alarms/ack?channel=pump1");
  EXPECT_EQ(anonymous.status, 401U) << anonymous.body;
  const auto wrong = request(port, http::verb::post, "/api/v1/alarms/ack?channel=pump1",
                             {{"Authorization", "Bearer s3cret-token-1235"}});
  EXPECT_EQ(wrong.status, 401U) << wrong.body;
  const auto get = request(port, http::verb::get, "/api/v1/alarms/ack?channel=pump1", auth);
  EXPECT_EQ(get.status, 405U) << get.body;
  EXPECT_EQ(get.allow, "POST");
  const auto unknown = request(port, http::verb::post, "/api/v1/alarms/ack?channel=nope", auth);
  EXPECT_EQ(unknown.status, 404U) << unknown.body;
  const auto typo = request(port, http::verb::post, "/api/v1/alarms/ack?chanel=pump1", auth);
  EXPECT_EQ(typo.status, 400U) << typo.body;
  auto cross = auth;
  cross["Origin"] = "http://evil.example";
  const auto browser = request(port, http::verb::post, "/api/v1/alarms/ack?channel=pump1", cross);
  EXPECT_EQ(browser.status, 403U) << browser.body;
  EXPECT_EQ(metric(registry, "vibfuse_http_rejected_total", {{"reason", "unauthorized"}}), 2.0);
  const auto other_post = request(port, http::verb::post, "/api/v1/channels");
  EXPECT_EQ(other_post.status, 405U);
  EXPECT_EQ(other_post.allow, "GET");
  std::this_thread::sleep_for(100ms);  // give a wrongly sent command time to act
  EXPECT_EQ(metric(registry, "vibfuse_alarm_state", rule), 1.0);
  EXPECT_EQ(metric(registry, "vibfuse_alarm_acknowledgements_total", pump1), 0.0);

  const auto ack = request(port, http::verb::post, "/api/v1/alarms/ack?channel=pump1", auth);
  EXPECT_EQ(ack.status, 202U) << ack.body;
  EXPECT_NE(ack.body.find("\"status\":\"accepted\""), std::string::npos) << ack.body;
  EXPECT_NE(ack.body.find("\"channel\":\"pump1\""), std::string::npos) << ack.body;
  ASSERT_TRUE(wait_for([&] { return metric(registry, "vibfuse_alarm_state", rule) == 0.0; }))
      << "the acknowledgement did not release the alarm";
  EXPECT_EQ(metric(registry, "vibfuse_alarm_acknowledgements_total", pump1), 1.0);
  EXPECT_EQ(metric(registry, "vibfuse_alarm_acknowledgements_total",
                   {{"channel", "pump1"}, {"machine", "pump"}}),
            1.0);
  EXPECT_EQ(metric(registry, "vibfuse_alarm_acknowledgements_total", {{"channel", "pump2"}}), 0.0);
  EXPECT_EQ(metric(registry, "vibfuse_alarm_transitions_total", rule), transitions_before + 1);
  EXPECT_EQ(metric(registry, "vibfuse_http_requests_total", {{"status", "202"}}), 1.0);

  // Without a channel: every channel is acknowledged (nothing left to release).
  const auto all = request(port, http::verb::post, "/api/v1/alarms/ack", auth);
  EXPECT_EQ(all.status, 202U) << all.body;
  EXPECT_NE(all.body.find("\"channel\":null"), std::string::npos) << all.body;
  ASSERT_TRUE(wait_for([&] {
    return metric(registry, "vibfuse_alarm_acknowledgements_total", {{"channel", "pump2"}}) == 1.0;
  }));
  EXPECT_EQ(metric(registry, "vibfuse_alarm_acknowledgements_total", pump1), 2.0);
  EXPECT_EQ(metric(registry, "vibfuse_alarm_state", rule), 0.0);

  // On the bus, in order: the rise, the two commands (pump1's id, then "all"), and between them
  // the release of the latched alarm: from alert to normal, at a sample position after the drop.
  std::vector<outputs::Event> seen;
  outputs::Event e;
  while (observer.next(e)) seen.push_back(e);
  std::vector<std::string> order;
  for (const auto& x : seen) {
    if (x.kind == outputs::EventKind::kAcknowledge) {
      order.push_back(x.channel == outputs::kAllChannels ? "ack all"
                                                         : "ack " + std::to_string(x.channel));
    } else if (x.kind == outputs::EventKind::kAlarm && x.name_view() == "acceleration_rms_m_s2") {
      order.push_back("alarm " + std::to_string(x.from) + "->" + std::to_string(x.to));
      if (x.to == 0) {
        EXPECT_EQ(x.channel, 0U);
        EXPECT_GT(x.sample_index, low_from);
      }
    }
  }
  EXPECT_EQ(order, (std::vector<std::string>{"alarm 0->1", "ack 0", "alarm 1->0", "ack all"}));
  EXPECT_EQ(observer.lost(), 0U);
}

}  // namespace
}  // namespace vibfuse::alarms
