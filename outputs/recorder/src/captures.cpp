// The recorder's routes on the daemon's HTTP server: the list of event captures and their WAV
// files, answered on the recorder's thread from its own directory.
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "vibfuse/recorder/recorder.hpp"

namespace vibfuse::recorder {

namespace fs = std::filesystem;

namespace {
constexpr std::string_view kPrefix = "/api/v1/captures";
/// Larger files are refused rather than read into memory (a capture is event_pre_s +
/// event_post_s of one channel: about 1 MB at 25.6 kHz).
constexpr std::uintmax_t kMaxDownloadBytes = 64ULL << 20;

double unix_s(fs::file_time_type t) {
  const auto sys = std::chrono::file_clock::to_sys(t);
  return std::chrono::duration<double>(sys.time_since_epoch()).count();
}

struct Capture {
  std::string name;
  std::uintmax_t bytes = 0;
  double modified_s = 0.0;
};

std::vector<Capture> list(const std::string& dir) {
  std::vector<Capture> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (!e.is_regular_file(ec) || e.path().extension() != ".wav") continue;
    out.push_back({e.path().filename().string(), e.file_size(ec), unix_s(e.last_write_time(ec))});
  }
  std::sort(out.begin(), out.end(),
            [](const Capture& a, const Capture& b) { return a.modified_s > b.modified_s; });
  return out;
}
}  // namespace

const std::vector<std::string>& capture_prefixes() {
  static const std::vector<std::string> k = {std::string(kPrefix)};
  return k;
}

web::Reply captures_reply(const std::string& events_dir, const web::Request& r) {
  if (r.method != "GET") {
    auto e = web::json_error(405, "use GET", "method");
    e.headers.emplace_back("Allow", "GET");
    return e;
  }
  const std::string path(web::path_of(r.target));
  const auto captures = list(events_dir);
  if (path == kPrefix) {
    nlohmann::json out;
    out["captures"] = nlohmann::json::array();
    for (const auto& c : captures) {
      out["captures"].push_back({{"name", c.name},
                                 {"bytes", c.bytes},
                                 {"modified_s", c.modified_s},
                                 {"url", std::string(kPrefix) + "/" + c.name}});
    }
    return web::json_reply(out.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) +
                           "\n");
  }
  // Only a name of the listing is served: nothing outside the directory can be named.
  const std::string name = web::url_decode(path.substr(kPrefix.size() + 1));
  const auto it = std::find_if(captures.begin(), captures.end(),
                               [&](const Capture& c) { return c.name == name; });
  if (it == captures.end())
    return web::json_error(404, "no capture named '" + name + "'", "bad_query");
  if (it->bytes > kMaxDownloadBytes) return web::json_error(503, "capture too large to serve");
  std::ifstream in(fs::path(events_dir) / it->name, std::ios::binary);
  if (!in) return web::json_error(404, "capture '" + name + "' is gone");
  web::Reply rep;
  rep.content_type = "audio/wav";
  rep.body.resize(static_cast<std::size_t>(it->bytes));
  in.read(rep.body.data(), static_cast<std::streamsize>(rep.body.size()));
  rep.body.resize(static_cast<std::size_t>(in.gcount()));  // a capture still being written
  rep.headers.emplace_back("Content-Disposition", "attachment; filename=\"" + it->name + "\"");
  return rep;
}

}  // namespace vibfuse::recorder
