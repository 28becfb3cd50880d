#include "vibfuse/web/http.hpp"

#include <nlohmann/json.hpp>

namespace vibfuse::web {

namespace http = boost::beast::http;

std::string_view path_of(std::string_view target) {
  return target.substr(0, target.find('?'));
}

std::string url_decode(std::string_view s) {
  auto hex = [](char c) -> int {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
  };
  std::string out;
  out.reserve(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '+') {
      out += ' ';
    } else if (s[i] == '%' && i + 2 < s.size() && hex(s[i + 1]) >= 0 && hex(s[i + 2]) >= 0) {
      out += static_cast<char>(hex(s[i + 1]) * 16 + hex(s[i + 2]));
      i += 2;
    } else {
      out += s[i];
    }
  }
  return out;
}

std::map<std::string, std::string> parse_query(std::string_view target) {
  std::map<std::string, std::string> out;
  const auto qpos = target.find('?');
  if (qpos == std::string_view::npos) return out;
  std::string_view q = target.substr(qpos + 1);
  while (!q.empty()) {
    const auto amp = q.find('&');
    const auto part = q.substr(0, amp);
    const auto eq = part.find('=');
    if (!part.empty()) {
      if (eq == std::string_view::npos) {
        out[url_decode(part)] = "";
      } else {
        out[url_decode(part.substr(0, eq))] = url_decode(part.substr(eq + 1));
      }
    }
    if (amp == std::string_view::npos) break;
    q.remove_prefix(amp + 1);
  }
  return out;
}

std::string json_quote(std::string_view s) {
  return nlohmann::json(std::string(s))
      .dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

Reply json_error(unsigned status, std::string_view msg, std::string rejected) {
  Reply r;
  r.status = status;
  r.body = "{\"error\":" + json_quote(msg) + "}\n";
  r.rejected = std::move(rejected);
  return r;
}

Reply json_reply(std::string body, unsigned status) {
  Reply r;
  r.status = status;
  r.body = std::move(body);
  return r;
}

bool parse_count(const std::string& text, std::uint64_t max, std::uint64_t& out) {
  if (text.empty() || text.size() > 19) return false;
  std::uint64_t v = 0;
  for (const char c : text) {
    if (c < '0' || c > '9') return false;
    v = v * 10 + static_cast<std::uint64_t>(c - '0');
  }
  if (v == 0 || v > max) return false;
  out = v;
  return true;
}

bool same_origin(const Request& r) {
  if (r.origin.empty()) return true;
  const auto scheme = r.origin.find("://");
  if (scheme == std::string::npos) return false;
  return !r.host.empty() && r.origin.substr(scheme + 3) == r.host;
}

http::response<http::string_body> to_beast(Reply r, unsigned version, bool keep_alive) {
  http::response<http::string_body> res;
  res.result(r.status);
  res.version(version);
  res.set(http::field::server, "vibfuse");
  res.set(http::field::content_type, r.content_type);
  res.set("Content-Security-Policy", kContentSecurityPolicy);
  res.set("X-Content-Type-Options", "nosniff");
  res.set(http::field::cache_control, "no-store");
  res.set("Referrer-Policy", "no-referrer");
  for (auto& [k, v] : r.headers) res.set(k, v);
  res.keep_alive(keep_alive);
  res.body() = std::move(r.body);
  res.prepare_payload();
  return res;
}

}  // namespace vibfuse::web
