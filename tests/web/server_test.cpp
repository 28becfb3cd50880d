// The HTTP server on loopback under hostile and careless clients: oversized headers and bodies,
// too many connections, clients that send nothing or one byte at a time, a publisher that is not
// running. Each is answered with its status (or cut off) and counted, and /metrics keeps serving.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <prometheus/registry.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "vibfuse/web/server.hpp"

// Named per file: the test binary is one unity translation unit (tests/CMakeLists.txt).
namespace vibfuse::web::server_test {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

int connect_to(std::uint16_t port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(port);
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

/// Reads until the peer closes or `timeout` passes; what arrived.
std::string read_all(int fd, std::chrono::milliseconds timeout = 5000ms) {
  std::string out;
  const auto until = Clock::now() + timeout;
  char buf[4096];
  while (Clock::now() < until) {
    pollfd p{fd, POLLIN, 0};
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(until - Clock::now());
    if (::poll(&p, 1, static_cast<int>(std::max<long>(1, left.count()))) <= 0) break;
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    out.append(buf, static_cast<std::size_t>(n));
  }
  return out;
}

/// True when the server closed `fd` (EOF or reset) within `timeout`.
bool closed_by_peer(int fd, std::chrono::milliseconds timeout) {
  pollfd p{fd, POLLIN, 0};
  if (::poll(&p, 1, static_cast<int>(timeout.count())) <= 0) return false;
  char c;
  return ::recv(fd, &c, 1, MSG_DONTWAIT) <= 0;
}

/// One request on a fresh connection (Connection: close); the whole raw answer.
std::string exchange(std::uint16_t port, const std::string& raw) {
  const int fd = connect_to(port);
  if (fd < 0) return {};
  (void)::send(fd, raw.data(), raw.size(), MSG_NOSIGNAL);
  std::string out = read_all(fd);
  ::close(fd);
  return out;
}

int status_of(const std::string& response) {
  if (response.size() < 12 || response.compare(0, 5, "HTTP/") != 0) return 0;
  return std::stoi(response.substr(9, 3));
}

std::string body_of(const std::string& response) {
  const auto p = response.find("\r\n\r\n");
  return p == std::string::npos ? std::string() : response.substr(p + 4);
}

std::string get(const std::string& target) {
  return "GET " + target + " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n";
}

double metric(prometheus::Registry& r, const std::string& family, const std::string& label_value) {
  double v = 0.0;
  for (const auto& f : r.Collect()) {
    if (f.name != family) continue;
    for (const auto& m : f.metric) {
      for (const auto& l : m.label) {
        if (l.value == label_value) v += m.counter.value + m.gauge.value;
      }
    }
  }
  return v;
}

struct ServerFixture : ::testing::Test {
  std::shared_ptr<prometheus::Registry> registry = std::make_shared<prometheus::Registry>();
  outputs::EventBus bus;
  HttpServer server{registry, &bus};
  HttpSettings settings;
  void start() {
    settings.listen = "127.0.0.1:0";
    server.start(settings);
    server.set_site({{{0, "ch", 1000.0, {}}}, {}});
  }
  void TearDown() override { server.stop(); }
  int scrape() { return status_of(exchange(server.port(), get("/metrics"))); }
};

TEST_F(ServerFixture, OversizedHeadersAre431AndBodiesAre413) {
  settings.max_header_bytes = 1024;
  settings.max_body_bytes = 64;
  start();
  const std::string big =
      "GET /metrics HTTP/1.1\r\nHost: x\r\nX-Pad: " + std::string(4000, 'a') + "\r\n\r\n";
  const std::string r = exchange(server.port(), big);
  EXPECT_EQ(status_of(r), 431) << r;
  EXPECT_TRUE(nlohmann::json::accept(body_of(r)));
  const std::string body =
      "POST /api/v1/alarms/ack HTTP/1.1\r\nHost: x\r\nContent-Length: 1000\r\n\r\n" +
      std::string(1000, 'b');
  EXPECT_EQ(status_of(exchange(server.port(), body)), 413);
  EXPECT_EQ(metric(*registry, "vibfuse_http_rejected_total", "header_too_large"), 1.0);
  EXPECT_EQ(metric(*registry, "vibfuse_http_rejected_total", "body_too_large"), 1.0);
  EXPECT_EQ(scrape(), 200);
}

TEST_F(ServerFixture, ConnectionsBeyondTheLimitAre503AndTheSlotsComeBack) {
  settings.max_connections = 4;
  start();
  std::vector<int> held;
  for (int i = 0; i < 4; ++i) held.push_back(connect_to(server.port()));
  // The server counts a connection once it accepted it; wait until all four are in.
  const auto until = Clock::now() + 5s;
  while (server.gauge()->open.load() < 4 && Clock::now() < until) std::this_thread::sleep_for(2ms);
  ASSERT_EQ(server.gauge()->open.load(), 4U);
  const std::string r = exchange(server.port(), get("/metrics"));
  EXPECT_EQ(status_of(r), 503) << r;
  EXPECT_NE(r.find("Retry-After: 1"), std::string::npos);
  EXPECT_EQ(metric(*registry, "vibfuse_http_connections_total", "refused"), 1.0);
  EXPECT_EQ(metric(*registry, "vibfuse_http_rejected_total", "too_many_connections"), 1.0);
  for (const int fd : held) ::close(fd);
  const auto until2 = Clock::now() + 5s;
  while (server.gauge()->open.load() > 0 && Clock::now() < until2) std::this_thread::sleep_for(2ms);
  EXPECT_EQ(scrape(), 200);
}

TEST_F(ServerFixture, SilentAndSlowClientsAreCutOffAtTheHeaderDeadline) {
  settings.header_timeout_s = 0.3;
  start();
  const int silent = connect_to(server.port());
  const int slow = connect_to(server.port());
  std::atomic<bool> done{false};
  // One byte every 50 ms: each byte arrives well inside any per-read timeout, the request never
  // completes; only a deadline on the whole request stops it.
  std::thread trickler([&] {
    const std::string req = get("/metrics");
    for (std::size_t i = 0; i < req.size() && !done; ++i) {
      if (::send(slow, &req[i], 1, MSG_NOSIGNAL) != 1) break;
      std::this_thread::sleep_for(50ms);
    }
  });
  const auto t0 = Clock::now();
  EXPECT_TRUE(closed_by_peer(silent, 3000ms));
  EXPECT_TRUE(closed_by_peer(slow, 3000ms));
  const double took_s = std::chrono::duration<double>(Clock::now() - t0).count();
  done = true;
  trickler.join();
  EXPECT_LT(took_s, 2.5);  // the deadline is 0.3 s; generous for a loaded machine
  ::close(silent);
  ::close(slow);
  EXPECT_EQ(metric(*registry, "vibfuse_http_rejected_total", "header_timeout"), 2.0);
  EXPECT_EQ(scrape(), 200);
}

TEST_F(ServerFixture, ScrapeAnswersWhileFiftyIdleAndFiftySlowlorisConnectionsAreHeld) {
  start();  // default limits: 256 connections, 5 s header deadline
  std::vector<int> idle, slow;
  for (int i = 0; i < 50; ++i) idle.push_back(connect_to(server.port()));
  for (int i = 0; i < 50; ++i) slow.push_back(connect_to(server.port()));
  std::atomic<bool> done{false};
  std::thread trickler([&] {
    const std::string req = get("/metrics");
    for (std::size_t i = 0; i < req.size() && !done; ++i) {
      for (const int fd : slow) (void)::send(fd, &req[i], 1, MSG_NOSIGNAL);
      for (int k = 0; k < 10 && !done; ++k) std::this_thread::sleep_for(100ms);  // 1 byte/s
    }
  });
  std::this_thread::sleep_for(300ms);
  // Scrapes while all 100 are held: each must succeed. The latency is reported (bench/RESULTS.md
  // quotes it), not asserted against a tight bound.
  double worst_ms = 0.0;
  for (int i = 0; i < 10; ++i) {
    const auto t0 = Clock::now();
    const std::string r = exchange(server.port(), get("/metrics"));
    worst_ms =
        std::max(worst_ms, std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    ASSERT_EQ(status_of(r), 200) << r;
    EXPECT_NE(r.find("vibfuse_http_connections_total"), std::string::npos);
  }
  std::printf("scrape with 50 idle + 50 slowloris connections held: worst of 10 = %.2f ms\n",
              worst_ms);
  EXPECT_LT(worst_ms, 1000.0);
  done = true;
  trickler.join();
  for (const int fd : idle) ::close(fd);
  for (const int fd : slow) ::close(fd);
}

TEST_F(ServerFixture, KeepAliveServesSeveralRequestsOnOneConnection) {
  start();
  const int fd = connect_to(server.port());
  const std::string req = "GET /api/v1/overview HTTP/1.1\r\nHost: x\r\n\r\n";
  for (int i = 0; i < 3; ++i) {
    ASSERT_EQ(::send(fd, req.data(), req.size(), MSG_NOSIGNAL), static_cast<ssize_t>(req.size()));
    std::string got;
    const auto until = Clock::now() + 5s;
    while (got.find("\r\n\r\n") == std::string::npos && Clock::now() < until) {
      char buf[4096];
      const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
      if (n <= 0) break;
      got.append(buf, static_cast<std::size_t>(n));
    }
    EXPECT_EQ(status_of(got), 200) << got;
    // The body follows its headers in the same few segments; drain it.
    const auto cl = got.find("Content-Length: ");
    ASSERT_NE(cl, std::string::npos);
    const std::size_t len = std::stoul(got.substr(cl + 16));
    while (body_of(got).size() < len) {
      char buf[4096];
      const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
      if (n <= 0) break;
      got.append(buf, static_cast<std::size_t>(n));
    }
    EXPECT_EQ(nlohmann::json::parse(body_of(got))["channels"][0]["name"], "ch");
  }
  ::close(fd);
  EXPECT_EQ(metric(*registry, "vibfuse_http_connections_total", "accepted"), 1.0);
}

TEST_F(ServerFixture, TheAliasAddressServesTheSameRoutes) {
  settings.alias_listen = "127.0.0.1:0";
  start();
  ASSERT_NE(server.alias_port(), 0);
  ASSERT_NE(server.alias_port(), server.port());
  const std::string r = exchange(server.alias_port(), get("/api/v1/overview"));
  EXPECT_EQ(status_of(r), 200) << r;
  EXPECT_EQ(nlohmann::json::parse(body_of(r))["channels"][0]["name"], "ch");
  EXPECT_EQ(status_of(exchange(server.alias_port(), get("/metrics"))), 200);
}

TEST_F(ServerFixture, BadRequestsAndBadQueriesAreAnsweredAndCounted) {
  start();
  EXPECT_EQ(status_of(exchange(server.port(), "NONSENSE\r\n\r\n")), 400);
  const std::string r = exchange(server.port(), get("/api/v1/trends?channel=%ff%fe%00"));
  EXPECT_EQ(status_of(r), 404) << r;
  EXPECT_TRUE(nlohmann::json::accept(body_of(r))) << body_of(r);
  EXPECT_EQ(status_of(exchange(server.port(), get("/ui/%2e%2e/%2e%2e/etc/passwd"))), 400);
  EXPECT_EQ(metric(*registry, "vibfuse_http_rejected_total", "bad_request"), 1.0);
  EXPECT_EQ(metric(*registry, "vibfuse_http_rejected_total", "bad_query"), 1.0);
  EXPECT_EQ(metric(*registry, "vibfuse_http_rejected_total", "path_traversal"), 1.0);
  // Transfer codings other than plain chunked leave the body's end unknown (smuggling).
  for (const char* te : {"xchunked", "chunked, identity", "gzip"}) {
    const std::string req = std::string("POST /api/v1/alarms/ack HTTP/1.1\r\nHost: x\r\n") +
                            "Transfer-Encoding: " + te + "\r\n\r\n0\r\n\r\n";
    EXPECT_EQ(status_of(exchange(server.port(), req)), 501) << te;
  }
  EXPECT_EQ(metric(*registry, "vibfuse_http_rejected_total", "bad_transfer_encoding"), 3.0);
  const std::string chunked =
      "POST /metrics HTTP/1.1\r\nHost: x\r\nConnection: close\r\nTransfer-Encoding: chunked\r\n"
      "\r\n0\r\n\r\n";
  EXPECT_EQ(status_of(exchange(server.port(), chunked)), 405);  // parsed, then the method
  const std::string csp = exchange(server.port(), get("/"));
  EXPECT_EQ(status_of(csp), 200);
  EXPECT_NE(csp.find("Content-Security-Policy: default-src 'none'; script-src 'self'"),
            std::string::npos);
  EXPECT_EQ(csp.find("Access-Control-Allow-Origin"), std::string::npos);
  EXPECT_EQ(scrape(), 200);
}

TEST_F(ServerFixture, AMountWhosePublisherIsDownAnswers503) {
  start();
  auto mount = std::make_shared<Mount>(std::vector<std::string>{"/api/v1/waveform"});
  server.set_site({{{0, "ch", 1000.0, {}}}, {mount}});
  EXPECT_EQ(status_of(exchange(server.port(), get("/api/v1/waveform?channel=ch"))), 503);
  EXPECT_EQ(metric(*registry, "vibfuse_http_handoffs_total", "refused"), 1.0);
  // Open but nobody takes them: requests queue in the ring (bounded) and are handed over as is.
  mount->set_open(true);
  const int fd = connect_to(server.port());
  const std::string req = get("/api/v1/waveform/x?channel=ch");
  (void)::send(fd, req.data(), req.size(), MSG_NOSIGNAL);
  std::unique_ptr<Handoff> h;
  const auto until = Clock::now() + 5s;
  while (!(h = mount->take()) && Clock::now() < until) std::this_thread::sleep_for(2ms);
  ASSERT_NE(h, nullptr);
  EXPECT_EQ(h->request.target(), "/api/v1/waveform/x?channel=ch");
  EXPECT_GE(h->fd, 0);
  EXPECT_EQ(server.gauge()->open.load(), 1U);  // the handed-over connection keeps its place
  h.reset();                                   // closes it and frees the place
  EXPECT_EQ(server.gauge()->open.load(), 0U);
  EXPECT_TRUE(closed_by_peer(fd, 2000ms));
  ::close(fd);
}

}  // namespace
}  // namespace vibfuse::web::server_test
