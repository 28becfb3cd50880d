#pragma once
// Routes owned by a publisher. The HTTP server's thread accepts and parses every request (one
// listener, one set of limits); a request under a mounted prefix is handed, with its socket, to the
// publisher's thread through the mount's SPSC ring, so the publisher answers from its own data
// (waveform histories, live WebSocket streams) without locks. A full ring refuses (503, counted)
// and never blocks the server.

#include <boost/beast/http/message.hpp>
#include <boost/beast/http/string_body.hpp>
#include <boost/lockfree/spsc_queue.hpp>

#include <atomic>
#include <memory>
#include <string>
#include <vector>

namespace vibfuse::web {

/// Counts open connections against the server's limit; shared by the server and every mount so a
/// connection handed to a publisher still counts. Thread-safety: atomics only.
struct ConnectionGauge {
  std::atomic<std::uint32_t> open{0};
};

/// One open connection's place under the limit; releases it when destroyed (on any thread).
class ConnectionTicket {
 public:
  ConnectionTicket() = default;
  explicit ConnectionTicket(std::shared_ptr<ConnectionGauge> g) : g_(std::move(g)) {
    if (g_) g_->open.fetch_add(1, std::memory_order_relaxed);
  }
  ConnectionTicket(ConnectionTicket&&) noexcept = default;
  ConnectionTicket& operator=(ConnectionTicket&& o) noexcept {
    release();
    g_ = std::move(o.g_);
    return *this;
  }
  ConnectionTicket(const ConnectionTicket&) = delete;
  ConnectionTicket& operator=(const ConnectionTicket&) = delete;
  ~ConnectionTicket() { release(); }

 private:
  void release() {
    if (g_) g_->open.fetch_sub(1, std::memory_order_relaxed);
    g_.reset();
  }
  std::shared_ptr<ConnectionGauge> g_;
};

/// A parsed request and its connection, moving from the server's thread to a publisher's.
/// Closes the socket when destroyed unless the publisher took it (fd = -1).
struct Handoff {
  int fd = -1;  ///< connected TCP socket, released from the server's io_context
  boost::beast::http::request<boost::beast::http::string_body> request;
  ConnectionTicket ticket;
  Handoff() = default;
  Handoff(const Handoff&) = delete;
  Handoff& operator=(const Handoff&) = delete;
  ~Handoff();
};

/// The prefixes a publisher answers and the ring that carries their requests to it.
/// Thread-safety: offer() from the server's thread only, take()/set_open() from the publisher's
/// thread only (SPSC), matches() from any thread (immutable prefixes).
class Mount {
 public:
  explicit Mount(std::vector<std::string> prefixes, std::size_t capacity = 64)
      : prefixes_(std::move(prefixes)), ring_(capacity) {}
  Mount(const Mount&) = delete;
  Mount& operator=(const Mount&) = delete;
  ~Mount();

  /// True when `path` equals a prefix or lies under it ("/api/v1/stream" or ".../x").
  [[nodiscard]] bool matches(std::string_view path) const;
  /// Queues a handoff; false (and `h` left with the caller) when the publisher is not running or
  /// its ring is full.
  bool offer(std::unique_ptr<Handoff>& h);
  /// The next handoff, or nullptr.
  std::unique_ptr<Handoff> take();
  /// The publisher says it is (not) taking handoffs; closed mounts refuse with 503.
  void set_open(bool open) { open_.store(open, std::memory_order_release); }
  [[nodiscard]] bool open() const { return open_.load(std::memory_order_acquire); }
  [[nodiscard]] const std::vector<std::string>& prefixes() const { return prefixes_; }

 private:
  std::vector<std::string> prefixes_;
  boost::lockfree::spsc_queue<Handoff*> ring_;
  std::atomic<bool> open_{false};
};

}  // namespace vibfuse::web
