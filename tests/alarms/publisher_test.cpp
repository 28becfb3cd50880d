// The monitoring publisher end to end: a fake host context feeds fused blocks of a vibration
// above ISO 10816-3 group 2 rigid danger (4.5 mm/s); the registry must show the indicator and the
// alarm state 2, and the webhook receiver (python3 http.server-free: a raw Beast listener) must
// get a firing alert.
#include <gtest/gtest.h>

#include "test_support.hpp"

#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <numbers>
#include <thread>

#include "vibfuse/alarms/publisher.hpp"

namespace vibfuse::alarms {
namespace {

using namespace test;  // NOLINT: http, asio, tcp, metric
using namespace std::chrono_literals;

TEST(MonitoringPublisher, IndicatorsAlarmsMetricsAndWebhook) {
  asio::io_context ioc;
  tcp::acceptor acceptor(ioc, tcp::endpoint(asio::ip::make_address("127.0.0.1"), 0));
  const auto port = acceptor.local_endpoint().port();
  std::mutex mu;
  std::vector<std::string> bodies;
  std::atomic<bool> done{false};
  std::thread rx([&] {
    while (!done) {
      tcp::socket s(ioc);
      boost::system::error_code ec;
      acceptor.accept(s, ec);
      if (ec || done) break;
      boost::beast::flat_buffer buf;
      http::request<http::string_body> req;
      http::read(s, buf, req, ec);
      if (ec) continue;
      {
        std::lock_guard<std::mutex> l(mu);
        bodies.push_back(req.body());
      }
      http::response<http::string_body> res{http::status::ok, 11};
      res.prepare_payload();
      http::write(s, res, ec);
    }
  });

  config::Diagnostics d;
  const std::string yaml =
      "alarms:\n  iso_10816_3: {group: 2, foundation: rigid}\n"
      "webhook: {url: \"http://127.0.0.1:" +
      std::to_string(port) + "/api/v2/alerts\", backoff_s: 0.05}\n";
  const auto node = config::load_string(yaml, d);
  auto pub = monitoring_publisher_descriptor().create(config::RawNode{node, "settings"},
                                                      config::Context{d, "settings"});
  ASSERT_NE(pub, nullptr) << d.to_string();

  const double fs = 5120;
  prometheus::Registry registry;
  outputs::PublisherContext ctx;
  ctx.channels = {outputs::ChannelInfo{0, "pump1", fs, {{"machine", "pump"}}}};
  ctx.registry = &registry;
  std::atomic<std::uint64_t> errors{0};
  ctx.errors = &errors;
  // 80 Hz, 5 m/s^2 amplitude: velocity RMS = 5 / (2 pi 80) / sqrt2 = 7.03 mm/s > 4.5 (danger).
  const double amp = 5.0, f = 80.0;
  const double v_rms_mm_s = amp / (2 * std::numbers::pi * f) / std::sqrt(2.0) * 1e3;
  outputs::FusedBlock blk;
  std::int64_t idx = 0;
  const std::int64_t total = static_cast<std::int64_t>(fs * 12);  // 1 s window + 5 s on-delay
  outputs::FusedBlock bad;
  bad.channel = 7;  // no such channel: rejected and counted
  bool sent_bad = false;
  ctx.next = [&]() -> const outputs::FusedBlock* {
    if (!sent_bad) {
      sent_bad = true;
      return &bad;
    }
    if (idx >= total) {
      return nullptr;
    }
    blk.channel = 0;
    blk.count = acquisition::kBlockCapacity;
    blk.first_index = idx;
    for (std::uint32_t i = 0; i < blk.count; ++i) {
      blk.samples[i] = amp * std::sin(2 * std::numbers::pi * f * static_cast<double>(idx + i) / fs);
    }
    idx += blk.count;
    // Paced at 50x real time; alarm delays run on signal time, so pacing does not matter to
    // them, it only gives the test time to see the state before the stream stalls at its end.
    std::this_thread::sleep_for(
        std::chrono::microseconds(static_cast<long>(1e6 * acquisition::kBlockCapacity / fs / 50)));
    return &blk;
  };
  std::stop_source stop;
  ctx.stop = stop.get_token();
  std::thread host([&] { pub->run(ctx); });

  // Wait (bounded) until the alarm reaches danger and its alert has been posted. The on-delay
  // (5 s) runs on signal time. Once the feed ends the stream stalls (2 s, host clock) and the
  // alarm is inhibited, as it should be, so everything is read while it is up.
  const std::map<std::string, std::string> alarm{{"channel", "pump1"},
                                                 {"alarm", "velocity_rms_mm_s"}};
  double state = 0, transitions = 0, velocity = 0;
  bool posted = false;
  const auto until = std::chrono::steady_clock::now() + 20s;
  while (std::chrono::steady_clock::now() < until && !(state == 2.0 && posted)) {
    if (metric(registry, "vibfuse_alarm_state", alarm) == 2.0) {
      state = 2.0;
      transitions = metric(registry, "vibfuse_alarm_transitions_total", alarm);
      // Exported in m/s (docs/metrics.md, "Indicator families").
      velocity =
          1e3 * metric(registry, "vibfuse_velocity_rms_meters_per_second", {{"channel", "pump1"}});
    }
    {
      std::lock_guard<std::mutex> l(mu);
      for (const auto& body : bodies) {
        posted = posted || body.find("vibfuse_velocity_rms_mm_s") != std::string::npos;
      }
    }
    std::this_thread::sleep_for(5ms);
  }
  stop.request_stop();
  host.join();
  done = true;
  try {
    tcp::socket s(ioc);
    s.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port));
  } catch (...) {
  }
  rx.join();

  EXPECT_NEAR(velocity, v_rms_mm_s, 0.01 * v_rms_mm_s);
  EXPECT_EQ(state, 2.0);
  EXPECT_GE(transitions, 1.0);
  EXPECT_TRUE(posted);
  EXPECT_EQ(metric(registry, "vibfuse_monitoring_blocks_total", {{"result", "rejected"}}), 1.0);
  EXPECT_EQ(errors.load(), 1U);
  std::lock_guard<std::mutex> l(mu);
  std::string firing;
  for (const auto& body : bodies) {
    if (body.find("vibfuse_velocity_rms_mm_s") != std::string::npos) firing = body;
  }
  EXPECT_NE(firing.find("\"severity\":\"critical\""), std::string::npos) << firing;
  EXPECT_NE(firing.find("\"machine\":\"pump\""), std::string::npos) << firing;
}

}  // namespace
}  // namespace vibfuse::alarms
