#pragma once
// Settings of the daemon's one HTTP server (section `http` of the configuration): where it
// listens, the limits that keep a slow or hostile client from starving a Prometheus scrape, and
// the bearer token that authorises writes. Plain data; validated by schema().

#include <cstdint>
#include <string>

#include "vibfuse/config/schema.hpp"

namespace vibfuse::web {

/// Default listen address. Port 9787 lies in the exporter range 9100-9999; see docs/metrics.md.
inline constexpr const char* kDefaultListen = "127.0.0.1:9787";

/// Who may write (acknowledge alarms). Plain data.
struct AuthSettings {
  /// File holding the bearer token (first line, surrounding whitespace trimmed); empty disables
  /// every write (403).
  std::string token_file;
  bool operator==(const AuthSettings&) const = default;
  static const config::Schema<AuthSettings>& schema();
};

/// Optional TLS (HTTPS, WSS) of the server. Plain data.
struct TlsSettings {
  std::string cert_file;  ///< PEM certificate chain; empty (with key_file) = plain HTTP
  std::string key_file;   ///< PEM private key
  bool operator==(const TlsSettings&) const = default;
  [[nodiscard]] bool enabled() const { return !cert_file.empty(); }
  static const config::Schema<TlsSettings>& schema();
};

/// The HTTP server's settings. Plain data.
struct HttpSettings {
  bool enabled = true;
  std::string listen = kDefaultListen;  ///< "address:port", port 0 = any free port
  /// A second address serving the same routes, e.g. the old waveform-API port 127.0.0.1:7879 for
  /// clients not yet moved; empty = none.
  std::string alias_listen;
  std::uint32_t max_connections = 256;    ///< open connections (HTTP and WebSocket)
  std::uint32_t max_header_bytes = 8192;  ///< request line + headers; more -> 431
  std::uint32_t max_body_bytes = 8192;    ///< request body; more -> 413
  double header_timeout_s = 5.0;          ///< a new connection's first request must arrive
  double idle_timeout_s = 15.0;           ///< a kept-alive connection's next request, s
  double write_timeout_s = 10.0;          ///< a reply must be taken by the peer within, s
  std::uint32_t max_requests_per_connection = 1000;  ///< then the connection is closed
  AuthSettings auth;
  TlsSettings tls;
  bool operator==(const HttpSettings&) const = default;
  static const config::Schema<HttpSettings>& schema();
};

/// Splits "host:port" (IPv6 in brackets); false on a malformed text.
bool parse_host_port(const std::string& text, std::string& host, std::uint16_t& port);

}  // namespace vibfuse::web
