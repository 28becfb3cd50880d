#include "vibfuse/web/settings.hpp"

namespace vibfuse::web {

bool parse_host_port(const std::string& text, std::string& host, std::uint16_t& port) {
  const auto colon = text.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 >= text.size()) return false;
  host = text.substr(0, colon);
  if (host.size() > 2 && host.front() == '[' && host.back() == ']') {
    host = host.substr(1, host.size() - 2);
  }
  unsigned long v = 0;
  for (std::size_t i = colon + 1; i < text.size(); ++i) {
    if (text[i] < '0' || text[i] > '9') return false;
    v = v * 10 + static_cast<unsigned long>(text[i] - '0');
    if (v > 65535) return false;
  }
  port = static_cast<std::uint16_t>(v);
  return true;
}

const config::Schema<AuthSettings>& AuthSettings::schema() {
  static const auto s =
      config::Schema<AuthSettings>("http.auth")
          .field(
              "token_file", &AuthSettings::token_file,
              {.doc =
                   "file whose first line is the bearer token that writes (alarm acknowledge) must "
                   "carry as `Authorization: Bearer TOKEN`; empty disables writes (403)."});
  return s;
}

const config::Schema<TlsSettings>& TlsSettings::schema() {
  static const config::Schema<TlsSettings> s = [] {
    config::Schema<TlsSettings> sc("http.tls");
    sc.field("cert_file", &TlsSettings::cert_file,
             {.doc = "PEM certificate (chain) of the server; with key_file, the server speaks "
                     "only HTTPS and WSS. Empty = plain HTTP."})
        .field("key_file", &TlsSettings::key_file, {.doc = "PEM private key of cert_file."});
    sc.check([](const TlsSettings& v, const YAML::Node& map, const config::Context& c) {
      if (v.cert_file.empty() != v.key_file.empty()) {
        c.error(map, "cert_file and key_file go together (both set for TLS, or neither)");
      }
    });
    return sc;
  }();
  return s;
}

const config::Schema<HttpSettings>& HttpSettings::schema() {
  static const config::Schema<HttpSettings> s = [] {
    config::Schema<HttpSettings> sc("http");
    sc.field("enabled", &HttpSettings::enabled,
             {.doc = "serve /metrics, the JSON API, the WebSocket stream and the web UI."})
        .field("listen", &HttpSettings::listen,
               {.doc = "address:port of the one HTTP server (port 0 = any free port); loopback "
                       "by default."})
        .field("alias_listen", &HttpSettings::alias_listen,
               {.doc = "optional second address:port with the same routes (e.g. the old API "
                       "port 127.0.0.1:7879); empty = none."})
        .field("max_connections", &HttpSettings::max_connections,
               {.doc = "open connections (HTTP and WebSocket) at once; more are answered 503 "
                       "and closed, counted.",
                .min = 1,
                .max = 4096})
        .field("max_header_bytes", &HttpSettings::max_header_bytes,
               {.doc = "request line and headers, bytes; more is answered 431.",
                .min = 512,
                .max = 1 << 20})
        .field("max_body_bytes", &HttpSettings::max_body_bytes,
               {.doc = "request body, bytes; more is answered 413.", .max = 1 << 20})
        .field("header_timeout_s", &HttpSettings::header_timeout_s,
               {.doc = "a new connection's whole first request must arrive within this, s "
                       "(a slowloris client is cut off then).",
                .min = 0.05,
                .max = 600})
        .field("idle_timeout_s", &HttpSettings::idle_timeout_s,
               {.doc = "a kept-alive connection's next request must arrive within this, s.",
                .min = 0.05,
                .max = 3600})
        .field(
            "write_timeout_s", &HttpSettings::write_timeout_s,
            {.doc = "a reply must be taken by the peer within this, s.", .min = 0.05, .max = 600})
        .field("max_requests_per_connection", &HttpSettings::max_requests_per_connection,
               {.doc = "requests served on one kept-alive connection before it is closed.",
                .min = 1,
                .max = 1000000})
        .field("auth", &HttpSettings::auth, {.doc = "who may write."})
        .field("tls", &HttpSettings::tls, {.doc = "optional TLS (certificate and key files)."});
    sc.check([](const HttpSettings& v, const YAML::Node& map, const config::Context& c) {
      std::string h;
      std::uint16_t p = 0;
      if (!parse_host_port(v.listen, h, p)) {
        c.child("listen").error(
            map["listen"], "expected address:port (e.g. 127.0.0.1:9787), got '" + v.listen + "'");
      }
      if (!v.alias_listen.empty() && !parse_host_port(v.alias_listen, h, p)) {
        c.child("alias_listen")
            .error(map["alias_listen"],
                   "expected address:port or empty, got '" + v.alias_listen + "'");
      }
    });
    return sc;
  }();
  return s;
}

}  // namespace vibfuse::web
