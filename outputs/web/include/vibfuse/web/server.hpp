#pragma once
// The daemon's one HTTP server (Boost.Beast on its own thread): /metrics from the daemon's
// prometheus-cpp registry, the alarm acknowledgement, the overview and trends, the embedded web
// UI, and the routes mounted by publishers (the stream publisher's JSON API and WebSocket), all
// under one set of limits (settings.hpp). Every refusal is answered with its status and counted in
// vibfuse_http_rejected_total{reason}.

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "vibfuse/outputs/events.hpp"
#include "vibfuse/outputs/publisher.hpp"
#include "vibfuse/web/mount.hpp"
#include "vibfuse/web/settings.hpp"

namespace prometheus {
class Registry;
}

namespace vibfuse::web {

/// What the server serves besides /metrics: the channel table and the publishers' mounts. The
/// controlling thread replaces it as a whole (an immutable snapshot) on start and reload.
struct Site {
  std::vector<outputs::ChannelInfo> channels;
  std::vector<std::shared_ptr<Mount>> mounts;
};

class ServerCore;

/// Owns the listening sockets and the server thread.
/// Thread-safety: start()/stop()/set_site() from one controlling thread; ports, gauge() and the
/// registry it serves from any thread.
class HttpServer {
 public:
  /// `registry` must outlive the server; `events` carries acknowledgements (may be null).
  HttpServer(std::shared_ptr<prometheus::Registry> registry, outputs::EventBus* events);
  ~HttpServer();
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  /// Binds, reads the token file and starts the thread. Throws std::runtime_error with a clear
  /// message (address busy, token file unreadable).
  void start(const HttpSettings& s);
  /// Closes every connection and joins the thread (bounded: no handler blocks).
  void stop();
  [[nodiscard]] bool running() const { return core_ != nullptr; }
  /// Replaces the site (channels and mounts); safe while running.
  void set_site(Site site);
  /// Bound ports (useful with port 0); 0 when not running / no alias.
  [[nodiscard]] std::uint16_t port() const { return port_; }
  [[nodiscard]] std::uint16_t alias_port() const { return alias_port_; }
  [[nodiscard]] const std::string& listen() const { return listen_; }
  /// The open-connection count shared with mounts (their handoffs keep their place).
  [[nodiscard]] const std::shared_ptr<ConnectionGauge>& gauge() const { return gauge_; }

 private:
  std::shared_ptr<prometheus::Registry> registry_;
  outputs::EventBus* events_;
  std::shared_ptr<ConnectionGauge> gauge_;
  std::shared_ptr<const Site> pending_site_;
  std::unique_ptr<ServerCore> core_;
  std::thread thread_;
  std::uint16_t port_ = 0;
  std::uint16_t alias_port_ = 0;
  std::string listen_;
};

/// Reads a token file: its first line without surrounding whitespace. Throws std::runtime_error
/// when it cannot be read or the token is empty.
std::string read_token_file(const std::string& path);

}  // namespace vibfuse::web
