#pragma once
// Emulated browsers for `vibfuse-bench daemon --live-clients N`: N channel pages as the web UI
// opens them (docs/http.md): a WebSocket of the live waveform (/api/v1/live), the spectrum polled
// every second and the overview every 2 s, each page on one channel, all on one thread named
// "bench-live" so that their own CPU can be told apart from the daemon's.
// Thread-safety: constructor and destructor on one thread; frames() from any thread.

#include <pthread.h>

#include <atomic>
#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>
#include <vector>

namespace vibfuse::bench {

class LiveClients {
 public:
  LiveClients(std::uint16_t port, const std::vector<std::string>& channels, int points) {
    for (const auto& ch : channels) {
      auto c = std::make_unique<Client>(io_);
      c->target = "/api/v1/live?channel=" + ch + "&points=" + std::to_string(points);
      c->spectrum = "/api/v1/spectrum?channel=" + ch + "&samples=4096";
      c->port = port;
      clients_.push_back(std::move(c));
    }
    for (auto& c : clients_) start(*c);
    thread_ = std::thread([this] {
      pthread_setname_np(pthread_self(), "bench-live");
      io_.run();
    });
  }
  ~LiveClients() {
    io_.stop();
    thread_.join();
  }
  LiveClients(const LiveClients&) = delete;
  LiveClients& operator=(const LiveClients&) = delete;
  [[nodiscard]] std::uint64_t frames() const { return frames_.load(); }
  /// Spectrum and overview answers received (status 200).
  [[nodiscard]] std::uint64_t polls() const { return polls_.load(); }

 private:
  struct Client {
    explicit Client(boost::asio::io_context& io) : ws(io), timer(io) {}
    boost::beast::websocket::stream<boost::asio::ip::tcp::socket> ws;
    boost::asio::steady_timer timer;
    boost::beast::flat_buffer buf;
    std::string target;
    std::string spectrum;
    std::uint16_t port = 0;
    unsigned ticks = 0;
  };
  /// One GET on a fresh connection, as the page's fetch() does; blocking (loopback, small).
  void get(std::uint16_t port, const std::string& target) {
    namespace http = boost::beast::http;
    boost::beast::error_code ec;
    boost::asio::ip::tcp::socket s(io_);
    s.connect({boost::asio::ip::make_address("127.0.0.1"), port}, ec);
    if (ec) return;
    http::request<http::empty_body> req{http::verb::get, target, 11};
    req.set(http::field::host, "127.0.0.1");
    http::write(s, req, ec);
    boost::beast::flat_buffer b;
    http::response<http::string_body> res;
    if (!ec) http::read(s, b, res, ec);
    if (!ec && res.result_int() == 200) polls_.fetch_add(1, std::memory_order_relaxed);
  }
  void poll(Client& c) {
    c.timer.expires_after(std::chrono::seconds(1));
    c.timer.async_wait([this, &c](boost::beast::error_code e) {
      if (e) return;
      get(c.port, c.spectrum);
      if (++c.ticks % 2 == 0) get(c.port, "/api/v1/overview");
      poll(c);
    });
  }
  void start(Client& c) {
    boost::beast::error_code ec;
    c.ws.next_layer().connect({boost::asio::ip::make_address("127.0.0.1"), c.port},
                              ec);  // loopback: immediate
    if (ec) return;
    c.ws.async_handshake("127.0.0.1", c.target, [this, &c](boost::beast::error_code e) {
      if (!e) read(c);
    });
    poll(c);
  }
  void read(Client& c) {
    c.ws.async_read(c.buf, [this, &c](boost::beast::error_code e, std::size_t) {
      if (e) return;
      frames_.fetch_add(1, std::memory_order_relaxed);
      c.buf.clear();
      read(c);
    });
  }
  boost::asio::io_context io_{1};
  std::vector<std::unique_ptr<Client>> clients_;
  std::atomic<std::uint64_t> frames_{0};
  std::atomic<std::uint64_t> polls_{0};
  std::thread thread_;
};

}  // namespace vibfuse::bench
