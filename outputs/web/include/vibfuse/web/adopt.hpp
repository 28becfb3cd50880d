#pragma once
// The publisher side of a mount (mount.hpp): taking a handed-over connection into the
// publisher's own io_context and answering it there. Used by every publisher with routes, so
// they answer alike (the server's security headers, one reply, close).

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <chrono>
#include <optional>

#include "vibfuse/web/http.hpp"
#include "vibfuse/web/mount.hpp"

namespace vibfuse::web {

/// The handed-over socket as a socket of `io` (the handoff gives it up); nullopt when the
/// connection is already gone (the handoff then closes it).
std::optional<boost::asio::ip::tcp::socket> adopt(boost::asio::io_context& io, Handoff& h);

/// What a handler sees of a handed-over request.
Request to_request(const Handoff& h);

/// Writes `r` (to_beast: the server's headers, Connection: close) and closes, asynchronously on
/// the socket's io_context; `ticket` keeps the connection's place under the server's limit until
/// then. A peer that does not take the reply within `timeout` is dropped.
void write_and_close(boost::asio::ip::tcp::socket sock, Reply r, ConnectionTicket ticket,
                     unsigned version,
                     std::chrono::steady_clock::duration timeout = std::chrono::seconds(10));

}  // namespace vibfuse::web
