#pragma once
// The HTTP server's request and reply as plain data, and the helpers every handler shares
// (query parsing, JSON error bodies, the security headers). Handlers are pure functions from a
// Request (and a read-only view of the data they answer from) to a Reply, so they are tested
// without sockets; the server (server.hpp) and the publishers that own routes turn them into
// Boost.Beast messages with to_beast().

#include <boost/beast/http/message.hpp>
#include <boost/beast/http/string_body.hpp>
#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace vibfuse::web {

/// What a handler sees of a request. Plain data.
struct Request {
  std::string method = "GET";  ///< upper case, as sent
  std::string target = "/";    ///< path and query, undecoded
  std::string authorization;   ///< Authorization header, "" when absent
  std::string origin;          ///< Origin header, "" when absent
  std::string host;            ///< Host header, "" when absent
  std::string body;
};

/// A handler's answer. Plain data.
struct Reply {
  unsigned status = 200;
  std::string content_type = "application/json";
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;  ///< extra headers (Allow, ...)
  /// Why a request was refused, the `reason` label of vibfuse_http_rejected_total; "" = none.
  std::string rejected;
};

/// The path of a target (before '?'), undecoded.
std::string_view path_of(std::string_view target);

/// Percent-decodes (and '+' -> ' '); invalid escapes are kept literally.
std::string url_decode(std::string_view s);

/// Decoded query parameters of a target (last occurrence wins).
std::map<std::string, std::string> parse_query(std::string_view target);

/// {"error": msg} with any invalid UTF-8 in msg replaced (U+FFFD), so the body is always valid
/// JSON whatever a client put in its query.
Reply json_error(unsigned status, std::string_view msg, std::string rejected = {});

/// A JSON reply of an already serialised document.
Reply json_reply(std::string body, unsigned status = 200);

/// Quotes a string as a JSON string literal (invalid UTF-8 replaced), for hand-built bodies.
std::string json_quote(std::string_view s);

/// Parses a positive decimal integer (no sign, no spaces) up to `max`; false otherwise.
bool parse_count(const std::string& text, std::uint64_t max, std::uint64_t& out);

/// The Content-Security-Policy of every reply: same-origin scripts, styles, images and
/// connections only; no framing.
inline constexpr const char* kContentSecurityPolicy =
    "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
    "connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'";

/// True when the request carries no Origin (not a browser's cross-site request) or one whose
/// host:port equals the Host header (the UI's own page).
bool same_origin(const Request& r);

/// A Beast response of `r` with the security headers (CSP, nosniff, no-store, no CORS).
boost::beast::http::response<boost::beast::http::string_body> to_beast(Reply r, unsigned version,
                                                                       bool keep_alive);

}  // namespace vibfuse::web
