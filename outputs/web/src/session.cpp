// One HTTP connection on the server thread: reads each request under the header deadline and the
// size limits, answers the server's own routes (keep-alive up to max_requests_per_connection), and
// hands requests under a publisher's mount (with the socket) to that publisher. Over TLS the
// handshake runs under the same deadline, and a handoff gets one end of a socket pair instead of
// the TCP socket: the TLS session stays here and a relay (relay.cpp) carries the plain bytes.
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/ssl.hpp>
#include <chrono>
#include <optional>
#include <type_traits>

#include "core.hpp"
#include "relay.hpp"

namespace vibfuse::web {

namespace {

namespace beast = boost::beast;
namespace http = beast::http;

std::chrono::steady_clock::duration seconds(double s) {
  return std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(s));
}

std::string header(const http::request<http::string_body>& req, http::field f) {
  const auto it = req.find(f);
  return it == req.end() ? std::string() : std::string(it->value());
}

template <class Stream>
class Session : public std::enable_shared_from_this<Session<Stream>> {
  static constexpr bool kTls = std::is_same_v<Stream, TlsStream>;

 public:
  Session(ServerCore& core, Stream stream, ConnectionTicket ticket)
      : core_(core), stream_(std::move(stream)), ticket_(std::move(ticket)) {}

  void start() {
    if constexpr (kTls) {
      // The handshake counts against the header deadline: a client that opens TLS and stalls
      // is cut off like one that stalls a request.
      lowest().expires_after(seconds(core_.settings().header_timeout_s));
      stream_.async_handshake(boost::asio::ssl::stream_base::server,
                              [self = this->shared_from_this()](beast::error_code ec) {
                                if (ec) {
                                  self->core_.metrics().rejected(ec == beast::error::timeout
                                                                     ? "header_timeout"
                                                                     : "tls_handshake");
                                  self->close();
                                  return;
                                }
                                self->read();
                              });
    } else {
      read();
    }
  }

  void read() {
    const auto& s = core_.settings();
    parser_.emplace();
    parser_->header_limit(s.max_header_bytes);
    parser_->body_limit(s.max_body_bytes);
    // The whole request (not each byte) must arrive by the deadline: a client trickling one
    // byte a second is cut off as surely as a silent one.
    lowest().expires_after(seconds(served_ == 0 ? s.header_timeout_s : s.idle_timeout_s));
    http::async_read(stream_, buf_, *parser_,
                     [self = this->shared_from_this()](beast::error_code ec, std::size_t) {
                       self->on_read(ec);
                     });
  }

 private:
  void on_read(beast::error_code ec) {
    auto& m = core_.metrics();
    if (ec == beast::error::timeout) {
      m.rejected(served_ == 0 ? "header_timeout" : "idle_timeout");
      close();
      return;
    }
    if (ec == http::error::end_of_stream || ec == asio::error::eof ||
        ec == asio::error::connection_reset || ec == asio::error::operation_aborted ||
        ec == boost::asio::ssl::error::stream_truncated) {
      close();
      return;
    }
    if (ec == http::error::header_limit) {
      fail(json_error(431, "request headers too large", "header_too_large"));
      return;
    }
    if (ec == http::error::body_limit) {
      fail(json_error(413, "request body too large", "body_too_large"));
      return;
    }
    if (ec) {
      fail(json_error(400, "malformed request", "bad_request"));
      return;
    }
    auto& req = parser_->get();
    ++served_;
    // Only `chunked` frames a request body besides Content-Length. Any other transfer coding
    // (`xchunked`, `chunked, identity`, ...) leaves the body's end unknown, which is how one
    // request is smuggled inside another: refuse it and close (RFC 9112 6.1).
    if (const auto te = req.find(http::field::transfer_encoding); te != req.end()) {
      if (!beast::iequals(te->value(), "chunked")) {
        fail(json_error(501, "unsupported transfer coding; only chunked", "bad_transfer_encoding"));
        return;
      }
    }
    const std::string_view target(req.target().data(), req.target().size());
    // Refused here, before any mount sees it: no route, the server's or a publisher's, takes a
    // climbing path.
    if (url_decode(path_of(target)).find("..") != std::string::npos) {
      fail(json_error(400, "path may not contain '..'", "path_traversal"));
      return;
    }
    if (auto mount = core_.mount_for(path_of(target))) {
      hand_off(*mount);
      return;
    }
    Request r;
    r.method = std::string(req.method_string());
    r.target = std::string(target);
    r.authorization = header(req, http::field::authorization);
    r.origin = header(req, http::field::origin);
    r.host = header(req, http::field::host);
    r.body = std::move(req.body());
    Reply reply = core_.answer(r);
    if (!reply.rejected.empty()) m.rejected(reply.rejected);
    const bool keep = req.keep_alive() && served_ < core_.settings().max_requests_per_connection;
    write(std::move(reply), req.version(), keep);
  }

  /// Moves the socket (over TLS: a socket-pair end behind a relay) and the parsed request to the
  /// mount's publisher thread.
  void hand_off(Mount& mount) {
    auto& m = core_.metrics();
    lowest().expires_never();
    auto h = std::make_unique<Handoff>();
    h->request = parser_->release();
    int fd = -1;
    if constexpr (kTls) {
      fd = start_relay(std::move(stream_), std::move(buf_),
                       seconds(core_.settings().write_timeout_s));
    } else {
      boost::system::error_code ec;
      fd = lowest().socket().release(ec);
      if (ec) fd = -1;
    }
    if (fd < 0) {
      close();
      return;
    }
    h->fd = fd;
    h->ticket = std::move(ticket_);
    if (mount.offer(h)) {
      m.handoff_queued->Increment();
      return;
    }
    // Publisher down or its ring full: say so on the raw socket (small, never blocks) and let
    // the handoff close it.
    m.handoff_refused->Increment();
    m.rejected("handoff_refused");
    m.request(503);
    send_refusal(fd, "{\"error\":\"publisher not available\"}\n");
  }

  void fail(Reply r) {
    core_.metrics().rejected(r.rejected);
    write(std::move(r), 11, false);
  }

  void write(Reply r, unsigned version, bool keep) {
    core_.metrics().request(r.status);
    res_ = to_beast(std::move(r), version, keep);
    lowest().expires_after(seconds(core_.settings().write_timeout_s));
    http::async_write(stream_, res_,
                      [self = this->shared_from_this(), keep](beast::error_code ec, std::size_t) {
                        if (ec || !keep) {
                          self->close();
                          return;
                        }
                        self->read();
                      });
  }

  /// Closes at once; over TLS without a close_notify (a peer that never reads could otherwise
  /// hold the connection).
  void close() {
    beast::error_code ec;
    lowest().socket().shutdown(tcp::socket::shutdown_both, ec);
    lowest().close();
  }

  beast::tcp_stream& lowest() { return beast::get_lowest_layer(stream_); }

  ServerCore& core_;
  Stream stream_;
  ConnectionTicket ticket_;
  beast::flat_buffer buf_;
  std::optional<http::request_parser<http::string_body>> parser_;
  http::response<http::string_body> res_;
  std::uint32_t served_ = 0;
};

}  // namespace

void start_session(ServerCore& core, tcp::socket sock, ConnectionTicket ticket) {
  if (auto* tls = core.tls_context()) {
    std::make_shared<Session<TlsStream>>(core, TlsStream(std::move(sock), *tls), std::move(ticket))
        ->start();
  } else {
    std::make_shared<Session<beast::tcp_stream>>(core, beast::tcp_stream(std::move(sock)),
                                                 std::move(ticket))
        ->start();
  }
}

}  // namespace vibfuse::web
