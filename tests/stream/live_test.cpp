// The live waveform view: min/max decimation and its frame encoding as pure functions, then the
// real WebSocket on the daemon's HTTP server (a Beast client), with its refusals.
#include <gtest/gtest.h>

#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/read_until.hpp>
#include <boost/asio/streambuf.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>
#include <cmath>
#include <cstring>
#include <istream>
#include <numbers>

#include "../../outputs/stream/src/live.hpp"
#include "harness.hpp"

using namespace vibfuse;
using vibfuse::test::PublisherHarness;

namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;

template <class T>
T get(const std::vector<std::uint8_t>& f, std::size_t at) {
  T v;
  std::memcpy(&v, f.data() + at, sizeof v);
  return v;
}

TEST(LiveView, DecimationKeepsEveryBucketsExtremes) {
  std::vector<double> x(1000);
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = static_cast<double>(i % 10) - 4.5;
  x[537] = 100.0;  // a spike must survive decimation
  x[12] = -50.0;
  std::vector<float> lo, hi;
  stream::decimate_minmax(x, 100, lo, hi);
  ASSERT_EQ(lo.size(), 100U);
  EXPECT_FLOAT_EQ(hi[53], 100.0F);
  EXPECT_FLOAT_EQ(lo[1], -50.0F);
  EXPECT_FLOAT_EQ(hi[0], 4.5F);
  EXPECT_FLOAT_EQ(lo[99], -4.5F);
  // More points than samples is not asked for; equal counts are the samples themselves.
  stream::decimate_minmax(std::span<const double>(x).first(7), 7, lo, hi);
  for (std::size_t i = 0; i < 7; ++i) EXPECT_FLOAT_EQ(lo[i], hi[i]);
  // Uneven buckets (1000 / 300) still cover every sample once.
  stream::decimate_minmax(x, 300, lo, hi);
  EXPECT_FLOAT_EQ(*std::max_element(hi.begin(), hi.end()), 100.0F);
  EXPECT_FLOAT_EQ(*std::min_element(lo.begin(), lo.end()), -50.0F);
}

TEST(LiveView, FrameLayout) {
  const std::vector<float> lo{-1.0F, -2.0F}, hi{1.0F, 2.0F};
  const auto f = stream::encode_live_frame(3, 25600.0, 12345, 1.5e9, 4096, lo, hi);
  ASSERT_EQ(f.size(), stream::kLiveHeaderBytes + 16);
  EXPECT_EQ(get<std::uint32_t>(f, 0), stream::kLiveMagic);
  EXPECT_EQ(get<std::uint16_t>(f, 4), 1U);
  EXPECT_EQ(get<std::uint16_t>(f, 6), 3U);
  EXPECT_EQ(get<double>(f, 8), 25600.0);
  EXPECT_EQ(get<std::int64_t>(f, 16), 12345);
  EXPECT_EQ(get<std::uint32_t>(f, 24), 4096U);
  EXPECT_EQ(get<std::uint32_t>(f, 28), 2U);
  EXPECT_EQ(get<double>(f, 32), 1.5e9);
  EXPECT_EQ(get<float>(f, 44), -2.0F);
  EXPECT_EQ(get<float>(f, 52), 2.0F);
}

/// Sends a WebSocket upgrade request by hand and returns the status of the answer (101 = upgraded).
unsigned upgrade_status(std::uint16_t port, const std::string& target, const std::string& origin) {
  asio::io_context io;
  tcp::socket sock(io);
  sock.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port));
  std::string req = "GET " + target + " HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(port) +
                    "\r\nConnection: Upgrade\r\nUpgrade: websocket\r\nSec-WebSocket-Version: 13\r\n"
                    "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n";
  if (!origin.empty()) req += "Origin: " + origin + "\r\n";
  req += "\r\n";
  asio::write(sock, asio::buffer(req));
  asio::streambuf buf;
  asio::read_until(sock, buf, "\r\n");
  std::istream in(&buf);
  std::string version;
  unsigned status = 0;
  in >> version >> status;
  return status;
}

double sine(std::uint32_t, std::int64_t idx) {
  return 2.5 * std::sin(2.0 * std::numbers::pi * 160.0 * static_cast<double>(idx) / 25600.0);
}

TEST(LiveView, WebSocketStreamsDecimatedFramesAtTheConfiguredRate) {
  stream::StreamSettings s;
  s.listen = "127.0.0.1:0";
  s.live_rate_hz = 20;
  s.live_max_clients = 1;
  PublisherHarness h(s, {{0, "sine", 25600.0, {}}});
  for (int k = 0; k < 16; ++k) h.feed(0, k * 512, 512, sine);
  ASSERT_TRUE(h.wait_processed());

  asio::io_context io;
  tcp::socket sock(io);
  sock.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), h.http_port()));
  websocket::stream<tcp::socket> ws(std::move(sock));
  ws.handshake("127.0.0.1", "/api/v1/live?channel=sine&points=256&window=4096");
  beast::flat_buffer buf;
  const auto t0 = std::chrono::steady_clock::now();
  std::size_t frames = 0;
  std::vector<std::uint8_t> f;
  while (frames < 6) {
    buf.clear();
    ws.read(buf);
    ASSERT_TRUE(ws.got_binary());
    f.assign(static_cast<const std::uint8_t*>(buf.data().data()),
             static_cast<const std::uint8_t*>(buf.data().data()) + buf.size());
    ++frames;
  }
  const double took_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  // 6 frames at 20/s: at least 5 periods (0.25 s) apart from the first; a loose upper bound only.
  EXPECT_GT(took_s, 0.2);
  ASSERT_EQ(get<std::uint32_t>(f, 0), stream::kLiveMagic);
  EXPECT_EQ(get<std::uint32_t>(f, 24), 4096U);
  EXPECT_EQ(get<std::int64_t>(f, 16), 16 * 512 - 4096);
  const std::uint32_t points = get<std::uint32_t>(f, 28);
  ASSERT_EQ(points, 256U);
  ASSERT_EQ(f.size(), stream::kLiveHeaderBytes + 8 * points);
  float peak = 0.0F;
  for (std::uint32_t i = 0; i < points; ++i) {
    peak = std::max(peak, get<float>(f, stream::kLiveHeaderBytes + 4 * (points + i)));
  }
  // 16 samples per bucket at 160 Hz / 25.6 kHz: each bucket spans 36 degrees, so the largest
  // maximum is within cos(18 deg) of the amplitude and never above it.
  EXPECT_LE(peak, 2.5F + 1e-5F);
  EXPECT_GT(peak, 2.5F * std::cos(18.0F * std::numbers::pi_v<float> / 180.0F) - 1e-4F);
  // Counted when a write completes; the last one read may still be finishing on the server.
  EXPECT_GE(h.metric("vibfuse_live_frames_total", "sent"), 5.0);

  // A second live client is over live_max_clients=1: refused with 503 and counted.
  EXPECT_EQ(upgrade_status(h.http_port(), "/api/v1/live?channel=sine", ""), 503U);
  EXPECT_EQ(h.metric("vibfuse_live_connections_total", "refused"), 1.0);
  ws.close(websocket::close_code::normal);
}

TEST(LiveView, RefusalsAnswerWithTheirStatus) {
  stream::StreamSettings s;
  s.listen = "127.0.0.1:0";
  PublisherHarness h(s, {{0, "sine", 25600.0, {}}});
  auto try_handshake = [&](const std::string& target, const std::string& origin) {
    return upgrade_status(h.http_port(), target, origin);
  };
  EXPECT_EQ(try_handshake("/api/v1/live?channel=nope", ""), 404U);
  EXPECT_EQ(try_handshake("/api/v1/live", ""), 400U);
  EXPECT_EQ(try_handshake("/api/v1/live?channel=sine&points=0", ""), 400U);
  EXPECT_EQ(try_handshake("/api/v1/live?channel=sine", "http://evil.example"), 403U);
  EXPECT_EQ(try_handshake("/api/v1/live?channel=sine",
                          "http://127.0.0.1:" + std::to_string(h.http_port())),
            101U);
}

}  // namespace
