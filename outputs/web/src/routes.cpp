#include "vibfuse/web/routes.hpp"

#include <prometheus/text_serializer.h>

#include <algorithm>
#include <sstream>

namespace vibfuse::web {

namespace {
constexpr std::string_view kAckPath = "/api/v1/alarms/ack";
constexpr std::string_view kRelearnPath = "/api/v1/baselines/relearn";
constexpr std::string_view kCapturePath = "/api/v1/capture";

Reply method_not_allowed(const char* allow) {
  auto r = json_error(405, std::string("use ") + allow, "method");
  r.headers.emplace_back("Allow", allow);
  return r;
}
}  // namespace

bool needs_families(std::string_view path) {
  return path == "/metrics" || path == "/api/v1/overview";
}

bool token_matches(std::string_view presented, std::string_view expected) {
  // Length is not secret (tokens are long and random); the bytes are compared without early exit.
  if (expected.empty() || presented.size() != expected.size()) return false;
  unsigned diff = 0;
  for (std::size_t i = 0; i < expected.size(); ++i) {
    diff |= static_cast<unsigned>(static_cast<unsigned char>(presented[i]) ^
                                  static_cast<unsigned char>(expected[i]));
  }
  return diff == 0;
}

Reply metrics_reply(const std::vector<prometheus::MetricFamily>& families) {
  Reply r;
  r.content_type = "text/plain; version=0.0.4; charset=utf-8";
  r.body = prometheus::TextSerializer().Serialize(families);
  return r;
}

Reply static_reply(const std::vector<Asset>& assets, std::string_view raw_path) {
  std::string path = url_decode(raw_path);
  // The assets are a fixed table looked up by exact name, so nothing can be read beyond it; a
  // climbing path is still refused loudly (and counted) as the probe it is.
  if (path.find("..") != std::string::npos || path.find('\\') != std::string::npos ||
      path.find('\0') != std::string::npos) {
    return json_error(400, "path may not contain '..'", "path_traversal");
  }
  if (path == "/" || path == "/ui" || path == "/ui/") path = "/ui/index.html";
  const auto it =
      std::find_if(assets.begin(), assets.end(), [&](const Asset& a) { return path == a.path; });
  if (it == assets.end()) return json_error(404, "no such file: " + path);
  Reply r;
  r.content_type = it->content_type;
  r.body.assign(reinterpret_cast<const char*>(it->data), it->size);
  return r;
}

Reply ack_reply(const RouteView& v, const Request& r) {
  return command_reply(v, r, outputs::EventKind::kAcknowledge);
}

Reply command_reply(const RouteView& v, const Request& r, outputs::EventKind kind) {
  const bool ack = kind == outputs::EventKind::kAcknowledge;
  const char* what = ack                                    ? "acknowledging"
                     : kind == outputs::EventKind::kRelearn ? "relearning baselines"
                                                            : "requesting a capture";
  if (v.token.empty()) {
    return json_error(403, "writes are disabled: no http.auth.token_file configured", "forbidden");
  }
  constexpr std::string_view kBearer = "Bearer ";
  const std::string_view auth = r.authorization;
  if (auth.size() <= kBearer.size() || auth.substr(0, kBearer.size()) != kBearer ||
      !token_matches(auth.substr(kBearer.size()), v.token)) {
    auto e =
        json_error(401, std::string(what) + " needs Authorization: Bearer <token>", "unauthorized");
    e.headers.emplace_back("WWW-Authenticate", "Bearer realm=\"vibfuse\"");
    return e;
  }
  if (!same_origin(r)) return json_error(403, "cross-origin write refused", "forbidden");
  // The channel goes in the query. A body (a form's `channel=x`) is not read, and ignoring it
  // would acknowledge every channel: refuse it instead.
  if (!r.body.empty()) {
    return json_error(400,
                      std::string(ack ? "the acknowledge" : "the command") +
                          " takes no body; name the channel as ?channel=NAME",
                      "bad_query");
  }
  const auto q = parse_query(r.target);
  for (const auto& [k, val] : q) {
    if (k != "channel")
      return json_error(400, "unknown parameter '" + k + "'; only channel=NAME", "bad_query");
  }
  // A capture is of one channel; acknowledge and relearn default to every channel.
  if (kind == outputs::EventKind::kManual && q.find("channel") == q.end())
    return json_error(400, "missing channel=NAME", "bad_query");
  outputs::Event e;
  e.kind = kind;
  e.channel = outputs::kAllChannels;
  std::string which = "null";
  if (const auto it = q.find("channel"); it != q.end()) {
    const auto& chans = *v.channels;
    const auto c = std::find_if(chans.begin(), chans.end(),
                                [&](const auto& x) { return x.name == it->second; });
    if (c == chans.end())
      return json_error(404, "unknown channel '" + it->second + "'", "bad_query");
    e.channel = c->id;
    which = json_quote(c->name);
  }
  if (v.events == nullptr) return json_error(503, "no event bus to carry the command");
  v.events->publish(e);
  const char* note = ack ? "latched alarms whose condition is gone are released by the monitoring "
                           "publisher"
                     : kind == outputs::EventKind::kRelearn
                         ? "the monitoring publisher forgets the learned baselines and relearns"
                         : "the recorder captures the channel from its next sample (GET "
                           "/api/v1/captures lists it when written)";
  return json_reply(
      "{\"status\":\"accepted\",\"channel\":" + which + ",\"note\":\"" + note + "\"}\n", 202);
}

Reply route(const RouteView& v, const Request& r) {
  const std::string_view path = path_of(r.target);
  const bool get = r.method == "GET";
  if (url_decode(path).find("..") != std::string::npos) {
    return json_error(400, "path may not contain '..'", "path_traversal");
  }
  if (path == kAckPath) {
    if (r.method != "POST") return method_not_allowed("POST");
    return ack_reply(v, r);
  }
  if (path == kRelearnPath || path == kCapturePath) {
    if (r.method != "POST") return method_not_allowed("POST");
    return command_reply(
        v, r, path == kRelearnPath ? outputs::EventKind::kRelearn : outputs::EventKind::kManual);
  }
  if (!get) return method_not_allowed("GET");
  if (path == "/metrics") return metrics_reply(*v.families);
  if (path == "/api/v1/overview") return overview_reply(*v.families, *v.channels);
  if (path == "/api/v1/trends") {
    const auto q = parse_query(r.target);
    const auto it = q.find("channel");
    if (it == q.end()) return json_error(400, "missing channel=NAME", "bad_query");
    return v.trends->reply(it->second);
  }
  if (path == "/" || path.substr(0, 3) == "/ui") return static_reply(*v.assets, path);
  return json_error(404, "unknown path; see docs/http.md");
}

}  // namespace vibfuse::web
