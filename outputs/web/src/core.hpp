#pragma once
// Internals of the HTTP server: the io_context and its acceptors, the per-connection sessions and
// the server's counters. Everything here runs on the server thread, except what is said otherwise.

#include <prometheus/counter.h>
#include <prometheus/family.h>
#include <prometheus/gauge.h>
#include <prometheus/registry.h>

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/ssl/context.hpp>
#include <boost/asio/steady_timer.hpp>
#include <list>
#include <memory>
#include <optional>
#include <string>

#include "vibfuse/web/routes.hpp"
#include "vibfuse/web/server.hpp"

namespace vibfuse::web {

namespace asio = boost::asio;
using tcp = asio::ip::tcp;

/// The server's own series (docs/http.md). prometheus-cpp counters are atomic: any thread.
struct ServerMetrics {
  explicit ServerMetrics(prometheus::Registry& r);
  void request(unsigned status) { requests->Add({{"status", std::to_string(status)}}).Increment(); }
  void rejected(const std::string& reason) { rejects->Add({{"reason", reason}}).Increment(); }
  prometheus::Family<prometheus::Counter>* requests;
  prometheus::Family<prometheus::Counter>* rejects;
  prometheus::Counter* accepted;
  prometheus::Counter* refused;
  prometheus::Counter* handoff_queued;
  prometheus::Counter* handoff_refused;
  prometheus::Gauge* open;
};

/// The server proper: built and destroyed by HttpServer on the controlling thread, run on the
/// server thread. Holds the io_context first so that it outlives every socket it serves.
class ServerCore {
 public:
  ServerCore(const HttpSettings& s, std::shared_ptr<prometheus::Registry> registry,
             outputs::EventBus* events, std::shared_ptr<ConnectionGauge> gauge, std::string token);
  /// Binds `where`; returns the bound port. Controlling thread, before run().
  std::uint16_t bind(const std::string& where);
  void run();
  /// From any thread: makes run() return at once; the sessions die with the io_context.
  void stop() { io_.stop(); }
  void set_site(std::shared_ptr<const Site> s) { site_.store(std::move(s)); }

  // ----- used by sessions (server thread) -----
  [[nodiscard]] const HttpSettings& settings() const { return s_; }
  ServerMetrics& metrics() { return m_; }
  /// Answers a request of the server's own routes.
  Reply answer(const Request& r);
  /// The mount serving `path`, or null.
  [[nodiscard]] std::shared_ptr<Mount> mount_for(std::string_view path) const;
  [[nodiscard]] const std::shared_ptr<ConnectionGauge>& gauge() const { return gauge_; }
  /// The TLS context when http.tls is set, else null.
  boost::asio::ssl::context* tls_context() { return tls_ ? &*tls_ : nullptr; }

 private:
  void accept(tcp::acceptor& acc);
  void refuse(tcp::socket& sock);
  void sample_trends();

  asio::io_context io_{1};
  HttpSettings s_;
  std::shared_ptr<prometheus::Registry> registry_;
  outputs::EventBus* events_;
  std::shared_ptr<ConnectionGauge> gauge_;
  std::string token_;
  std::optional<boost::asio::ssl::context> tls_;
  ServerMetrics m_;
  std::atomic<std::shared_ptr<const Site>> site_;
  std::list<tcp::acceptor> acceptors_;
  asio::steady_timer retry_{io_};
  asio::steady_timer trend_timer_{io_};
  TrendStore trends_;
};

/// Answers 503 with `json_body` on a socket this thread is about to close: one small non-blocking
/// send into an empty socket buffer, so a refused peer can hold nothing, not even a write.
void send_refusal(int fd, std::string_view json_body);

/// Starts serving one accepted connection under `ticket`.
void start_session(ServerCore& core, tcp::socket sock, ConnectionTicket ticket);

}  // namespace vibfuse::web
