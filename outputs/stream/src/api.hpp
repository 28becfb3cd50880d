#pragma once
// The stream publisher's HTTP API (docs/streaming.md) as pure functions of a request and a const
// view of the publisher's state, tested without sockets. Publisher thread only.

#include <cstdint>
#include <string>
#include <vector>

#include "core.hpp"
#include "vibfuse/web/http.hpp"

namespace vibfuse::stream::detail {

/// What a TCP stream client looks like from the API. Plain data.
struct ClientSummary {
  std::string peer;
  std::uint64_t queued = 0;
  std::uint64_t dropped = 0;
};

/// Read-only view of the publisher's state for one request.
struct ApiView {
  const std::vector<outputs::ChannelInfo>* channels = nullptr;
  const std::vector<History>* histories = nullptr;
  std::vector<ClientSummary> clients;
};

/// The routes this publisher mounts on the daemon's HTTP server.
const std::vector<std::string>& api_prefixes();

/// GET /api/v1/channels, /clients, /waveform, /spectrum (the live WebSocket is separate).
web::Reply handle_api(const ApiView& v, const web::Request& r);

/// The channel named by `channel=` in `target`: its index, or an error reply in `err`.
bool find_channel(const std::vector<outputs::ChannelInfo>& chans, const std::string& target,
                  std::size_t& index, web::Reply& err);

}  // namespace vibfuse::stream::detail
