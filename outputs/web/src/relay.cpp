#include "relay.hpp"

#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <boost/asio/local/stream_protocol.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/write.hpp>
#include <memory>
#include <optional>

namespace vibfuse::web {

namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
using Clock = std::chrono::steady_clock;

class Relay : public std::enable_shared_from_this<Relay> {
 public:
  Relay(TlsStream tls, asio::local::stream_protocol::socket local, Clock::duration write_timeout)
      : tls_(std::move(tls)),
        local_(std::move(local)),
        watchdog_(local_.get_executor()),
        write_timeout_(write_timeout) {}

  void start(beast::flat_buffer pending) {
    beast::get_lowest_layer(tls_).expires_never();
    if (pending.size() > 0) {
      pending_ = std::move(pending);
      asio::async_write(local_, pending_.data(),
                        [self = shared_from_this()](beast::error_code ec, std::size_t) {
                          if (ec) return self->stop();
                          self->tls_to_local();
                        });
    } else {
      tls_to_local();
    }
    local_to_tls();
    watch();
  }

 private:
  void tls_to_local() {
    tls_.async_read_some(asio::buffer(up_),
                         [self = shared_from_this()](beast::error_code ec, std::size_t n) {
                           if (ec) return self->stop();
                           asio::async_write(self->local_, asio::buffer(self->up_, n),
                                             [self](beast::error_code e, std::size_t) {
                                               if (e) return self->stop();
                                               self->tls_to_local();
                                             });
                         });
  }

  void local_to_tls() {
    local_.async_read_some(asio::buffer(down_),
                           [self = shared_from_this()](beast::error_code ec, std::size_t n) {
                             if (ec) return self->stop();
                             self->writing_since_ = Clock::now();
                             asio::async_write(self->tls_, asio::buffer(self->down_, n),
                                               [self](beast::error_code e, std::size_t) {
                                                 self->writing_since_.reset();
                                                 if (e) return self->stop();
                                                 self->local_to_tls();
                                               });
                           });
  }

  /// A TLS peer that stops reading would hold the relay (and its socket) forever: cut it off.
  void watch() {
    watchdog_.expires_after(std::chrono::seconds(1));
    watchdog_.async_wait([self = shared_from_this()](beast::error_code ec) {
      if (ec || self->stopped_) return;
      if (self->writing_since_ && Clock::now() - *self->writing_since_ > self->write_timeout_) {
        return self->stop();
      }
      self->watch();
    });
  }

  void stop() {
    if (stopped_) return;
    stopped_ = true;
    beast::error_code ec;
    watchdog_.cancel();
    local_.close(ec);
    auto& tcp = beast::get_lowest_layer(tls_);
    tcp.socket().shutdown(asio::ip::tcp::socket::shutdown_both, ec);
    tcp.close();
  }

  TlsStream tls_;
  asio::local::stream_protocol::socket local_;
  asio::steady_timer watchdog_;
  Clock::duration write_timeout_;
  beast::flat_buffer pending_;
  std::array<char, 16384> up_{};
  std::array<char, 16384> down_{};
  std::optional<Clock::time_point> writing_since_;
  bool stopped_ = false;
};

}  // namespace

int start_relay(TlsStream tls, beast::flat_buffer pending, Clock::duration write_timeout) {
  int fds[2] = {-1, -1};
  if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, fds) != 0) return -1;
  asio::local::stream_protocol::socket local(tls.get_executor());
  beast::error_code ec;
  local.assign(asio::local::stream_protocol(), fds[0], ec);
  if (ec) {
    ::close(fds[0]);
    ::close(fds[1]);
    return -1;
  }
  std::make_shared<Relay>(std::move(tls), std::move(local), write_timeout)
      ->start(std::move(pending));
  return fds[1];
}

}  // namespace vibfuse::web
