#include "vibfuse/web/adopt.hpp"

#include <sys/socket.h>

#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <memory>

namespace vibfuse::web {

namespace beast = boost::beast;
namespace http = beast::http;
using tcp = boost::asio::ip::tcp;

std::optional<tcp::socket> adopt(boost::asio::io_context& io, Handoff& h) {
  sockaddr_storage sa{};
  socklen_t len = sizeof sa;
  if (h.fd < 0 || ::getsockname(h.fd, reinterpret_cast<sockaddr*>(&sa), &len) != 0) {
    return std::nullopt;
  }
  tcp::socket sock(io);
  boost::system::error_code ec;
  sock.assign(sa.ss_family == AF_INET6 ? tcp::v6() : tcp::v4(), h.fd, ec);
  if (ec) return std::nullopt;
  h.fd = -1;  // the socket owns it now
  return sock;
}

Request to_request(const Handoff& h) {
  const auto& req = h.request;
  auto field = [&](http::field f) {
    const auto it = req.find(f);
    return it == req.end() ? std::string() : std::string(it->value());
  };
  Request r;
  r.method = std::string(req.method_string());
  r.target = std::string(req.target());
  r.authorization = field(http::field::authorization);
  r.origin = field(http::field::origin);
  r.host = field(http::field::host);
  r.body = req.body();
  return r;
}

void write_and_close(tcp::socket sock, Reply r, ConnectionTicket ticket, unsigned version,
                     std::chrono::steady_clock::duration timeout) {
  struct Writer {
    beast::tcp_stream stream;
    http::response<http::string_body> res;
    ConnectionTicket ticket;
  };
  auto w =
      std::make_shared<Writer>(Writer{beast::tcp_stream(std::move(sock)),
                                      to_beast(std::move(r), version, false), std::move(ticket)});
  w->stream.expires_after(timeout);
  http::async_write(w->stream, w->res, [w](beast::error_code, std::size_t) {
    beast::error_code ec;
    w->stream.socket().shutdown(tcp::socket::shutdown_both, ec);
    w->stream.close();
  });
}

}  // namespace vibfuse::web
