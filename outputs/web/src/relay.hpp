#pragma once
// Handoffs over TLS: the TLS session cannot move to a publisher's io_context, so the server keeps
// it and relays the plain bytes to and from one end of a socket pair; the publisher gets the
// other end as if it were the client's socket. Server thread only.

#include <boost/beast/core.hpp>
#include <boost/beast/ssl.hpp>
#include <chrono>

namespace vibfuse::web {

using TlsStream = boost::beast::ssl_stream<boost::beast::tcp_stream>;

/// Starts relaying between `tls` and a new socket pair on the stream's executor; returns the
/// pair's other end (for a Handoff), -1 on failure. `pending` holds bytes already read from `tls`
/// past the request; they are passed on first. A write to the TLS peer that makes no progress for
/// `write_timeout` ends the relay, and so does either side closing.
int start_relay(TlsStream tls, boost::beast::flat_buffer pending,
                std::chrono::steady_clock::duration write_timeout);

}  // namespace vibfuse::web
