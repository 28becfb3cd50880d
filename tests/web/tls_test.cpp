// The HTTP server with TLS, on a self-signed certificate made by the test (openssl CLI): /metrics
// over HTTPS (curl, an independent client), plain HTTP refused, a publisher route through the
// relay (the handoff is a socket pair; the TLS session stays on the server thread), and a
// configuration with a bad key refused at start.
#include <gtest/gtest.h>
#include <prometheus/registry.h>

#include <boost/asio/io_context.hpp>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <future>
#include <string>
#include <thread>

#include <unistd.h>

#include "vibfuse/web/adopt.hpp"
#include "vibfuse/web/server.hpp"

namespace vibfuse::web {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

std::string run(const std::string& cmd) {
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (p == nullptr) return out;
  char buf[4096];
  std::size_t n = 0;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  pclose(p);
  return out;
}

struct Tls : ::testing::Test {
  // One directory per test and process: ctest runs these tests in parallel.
  fs::path dir = fs::path(::testing::TempDir()) /
                 ("vibfuse-tls-" +
                  std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) +
                  "-" + std::to_string(::getpid()));
  std::shared_ptr<prometheus::Registry> registry = std::make_shared<prometheus::Registry>();
  outputs::EventBus bus;
  HttpServer server{registry, &bus};
  HttpSettings s;
  void SetUp() override {
    fs::remove_all(dir);
    fs::create_directories(dir);
    const std::string cmd =
        "openssl req -x509 -newkey rsa:2048 -nodes -days 1 -subj /CN=127.0.0.1 "
        "-addext subjectAltName=IP:127.0.0.1 "
        "-keyout " +
        (dir / "key.pem").string() + " -out " + (dir / "cert.pem").string() + " 2>&1";
    run(cmd);
    ASSERT_TRUE(fs::exists(dir / "cert.pem")) << cmd;
    s.listen = "127.0.0.1:0";
    s.tls.cert_file = (dir / "cert.pem").string();
    s.tls.key_file = (dir / "key.pem").string();
  }
  void TearDown() override {
    server.stop();
    fs::remove_all(dir);
  }
  std::string url(const std::string& path) const {
    return "https://127.0.0.1:" + std::to_string(server.port()) + path;
  }
  std::string curl(const std::string& args) const {
    return run("curl -s -m 10 --cacert " + (dir / "cert.pem").string() + " " + args);
  }
};

TEST_F(Tls, MetricsOverHttpsAndPlainHttpRefused) {
  server.start(s);
  const std::string out = curl("-w '\\n%{http_code}' '" + url("/metrics") + "'");
  EXPECT_EQ(out.substr(out.rfind('\n') + 1), "200") << out;
  EXPECT_NE(out.find("vibfuse_http_connections_total"), std::string::npos);
  // The certificate is checked against the test's own CA file: a real TLS handshake.
  EXPECT_NE(curl("-I '" + url("/") + "'").find("Content-Security-Policy"), std::string::npos);
  const std::string plain =
      run("curl -s -m 5 -w '%{http_code}' 'http://127.0.0.1:" + std::to_string(server.port()) +
          "/metrics'");
  EXPECT_NE(plain, "200") << plain;
  const auto until = std::chrono::steady_clock::now() + 5s;
  double failed = 0;
  while (failed == 0 && std::chrono::steady_clock::now() < until) {
    for (const auto& f : registry->Collect()) {
      if (f.name != "vibfuse_http_rejected_total") continue;
      for (const auto& m : f.metric) {
        for (const auto& l : m.label) failed += l.value == "tls_handshake" ? m.counter.value : 0;
      }
    }
    if (failed == 0) std::this_thread::sleep_for(10ms);
  }
  EXPECT_EQ(failed, 1.0);
}

TEST_F(Tls, PublisherRoutesGoThroughTheRelay) {
  auto mount = std::make_shared<Mount>(std::vector<std::string>{"/api/v1/waveform"});
  mount->set_open(true);
  server.start(s);
  server.set_site({{}, {mount}});
  auto answer = std::async(std::launch::async, [&] {
    return curl("-w '\\n%{http_code}' '" + url("/api/v1/waveform?channel=x") + "'");
  });
  // The publisher's side, as the stream publisher does it: take, adopt, answer, close.
  std::unique_ptr<Handoff> h;
  const auto until = std::chrono::steady_clock::now() + 10s;
  while (!(h = mount->take()) && std::chrono::steady_clock::now() < until) {
    std::this_thread::sleep_for(2ms);
  }
  ASSERT_NE(h, nullptr);
  EXPECT_EQ(h->request.target(), "/api/v1/waveform?channel=x");
  boost::asio::io_context io;
  auto sock = adopt(io, *h);
  ASSERT_TRUE(sock.has_value());
  write_and_close(std::move(*sock), json_reply("{\"from\":\"publisher\"}\n"), std::move(h->ticket),
                  h->request.version());
  io.run();
  const std::string out = answer.get();
  EXPECT_EQ(out, "{\"from\":\"publisher\"}\n\n200");
}

TEST_F(Tls, AMissingKeyIsRefusedAtStart) {
  s.tls.key_file = (dir / "nope.pem").string();
  EXPECT_THROW(server.start(s), std::runtime_error);
  EXPECT_FALSE(server.running());
}

}  // namespace
}  // namespace vibfuse::web
