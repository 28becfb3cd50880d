// libFuzzer target for the HTTP server's own request routing and query parsing (web::route over
// a small channel table, with writes enabled by a token): any method, target, Authorization and
// body must be answered without crashing, with a status in 200..599, a JSON body wherever the
// content type says JSON (valid UTF-8 included, whatever bytes the target carried), and an
// acknowledgement put on the bus only for a 202 carrying the right token.
#include <nlohmann/json.hpp>

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "vibfuse/web/http.hpp"
#include "vibfuse/web/routes.hpp"

namespace web = vibfuse::web;
namespace out = vibfuse::outputs;

namespace {
void check(bool ok) {
  if (!ok) __builtin_trap();
}

/// Splits the input at NUL bytes into up to `n` fields.
std::vector<std::string> fields(const std::uint8_t* data, std::size_t size, std::size_t n) {
  std::vector<std::string> f(n);
  std::size_t i = 0;
  for (std::size_t k = 0; k < size; ++k) {
    if (data[k] == 0 && i + 1 < n) {
      ++i;
    } else {
      f[i].push_back(static_cast<char>(data[k]));
    }
  }
  return f;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::vector<prometheus::MetricFamily> families;
  static const std::vector<out::ChannelInfo> channels = {
      {0, "mill_de", 25600.0, {{"machine", "mill"}}}, {1, "fan", 51200.0, {}}};
  static const web::TrendStore trends;
  static out::EventBus bus;

  auto f = fields(data, size, 4);
  static const char* const kMethods[] = {"GET", "POST", "PUT", "HEAD", "DELETE"};
  web::Request r;
  r.method = f[0].size() == 1 ? kMethods[static_cast<unsigned char>(f[0][0]) % 5] : f[0];
  r.target = f[1].empty() || f[1][0] != '/' ? "/" + f[1] : f[1];
  r.authorization = f[2];
  r.body = f[3];

  web::RouteView v;
  v.families = &families;
  v.channels = &channels;
  v.trends = &trends;
  v.assets = &web::embedded_assets();
  v.events = &bus;
  v.token = "s3cret-token";

  const auto before = bus.published();
  const web::Reply rep = web::route(v, r);
  check(rep.status >= 200 && rep.status <= 599);
  if (rep.content_type.rfind("application/json", 0) == 0) {
    check(nlohmann::json::accept(rep.body));
  }
  if (bus.published() != before) {
    check(rep.status == 202 && r.method == "POST" &&
          std::string_view(r.authorization).substr(0, 7) == "Bearer " &&
          web::token_matches(std::string_view(r.authorization).substr(7), v.token));
  }

  // Query parsing on its own: every decoded key and value is a decoding of part of the target.
  const auto q = web::parse_query(r.target);
  for (const auto& [k, val] : q)
    check(k.size() <= r.target.size() && val.size() <= r.target.size());
  return 0;
}
