#include "vibfuse/alarms/baseline_store.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

namespace vibfuse::alarms {

namespace {
using nlohmann::json;
constexpr const char* kFormat = "vibfuse-baselines";
// Larger files are refused rather than parsed: 64 channels x 10 rules x 8 states x 512 samples
// is about 50 MB of JSON already.
constexpr std::uintmax_t kMaxFileBytes = 256ULL << 20;

json to_json(const BaselineRecord& r) {
  return json{{"indicator", r.indicator}, {"state", r.state}, {"fingerprint", r.fingerprint},
              {"learned_s", r.learned_s}, {"done", r.done},   {"median", r.median},
              {"spread", r.spread},       {"seen", r.seen},   {"stride", r.stride},
              {"samples", r.samples}};
}

BaselineRecord from_json(const json& j) {
  BaselineRecord r;
  r.indicator = j.at("indicator").get<std::string>();
  r.state = j.at("state").get<std::string>();
  r.fingerprint = j.at("fingerprint").get<std::string>();
  r.learned_s = j.at("learned_s").get<double>();
  r.done = j.at("done").get<bool>();
  r.median = j.at("median").get<double>();
  r.spread = j.at("spread").get<double>();
  r.seen = j.at("seen").get<std::uint64_t>();
  r.stride = j.at("stride").get<std::uint32_t>();
  r.samples = j.at("samples").get<std::vector<double>>();
  return r;
}

bool write_all(int fd, const std::string& s) {
  std::size_t off = 0;
  while (off < s.size()) {
    const ssize_t n = ::write(fd, s.data() + off, s.size() - off);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    off += static_cast<std::size_t>(n);
  }
  return true;
}
}  // namespace

BaselineLoad load_baselines(const std::string& path) {
  BaselineLoad out;
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return out;
  out.status = BaselineLoad::kRefused;
  const auto size = std::filesystem::file_size(path, ec);
  if (ec || !std::filesystem::is_regular_file(path, ec)) {
    out.error = path + ": not a readable regular file";
    return out;
  }
  if (size > kMaxFileBytes) {
    out.error = path + ": " + std::to_string(size) + " bytes is more than a baselines file holds";
    return out;
  }
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  if (!in && !in.eof()) {
    out.error = path + ": cannot read";
    return out;
  }
  const json j = json::parse(ss.str(), nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) {
    out.error = path + ": not valid JSON (corrupt or truncated)";
    return out;
  }
  if (!j.is_object() || j.value("format", std::string()) != kFormat) {
    out.error = path + ": not a vibfuse baselines file (no \"format\": \"" + kFormat + "\")";
    return out;
  }
  const auto v = j.find("version");
  if (v == j.end() || !v->is_number_integer()) {
    out.error = path + ": no integer \"version\"";
    return out;
  }
  if (v->get<long long>() > kBaselineFileVersion || v->get<long long>() < 1) {
    out.error = path + ": version " + std::to_string(v->get<long long>()) +
                " is not one this build reads (1.." + std::to_string(kBaselineFileVersion) + ")";
    return out;
  }
  try {
    out.data.relearn_id = j.value("relearn_id", std::string());
    for (const auto& [name, list] : j.at("channels").items()) {
      auto& recs = out.data.channels[name];
      for (const auto& e : list) recs.push_back(from_json(e));
    }
  } catch (const json::exception& e) {
    out.error = path + ": malformed entry: " + e.what();
    out.data = {};
    return out;
  }
  out.status = BaselineLoad::kLoaded;
  return out;
}

bool save_baselines(const std::string& path, const StoredBaselines& b, std::string& error) {
  json j;
  j["format"] = kFormat;
  j["version"] = kBaselineFileVersion;
  j["relearn_id"] = b.relearn_id;
  j["channels"] = json::object();
  for (const auto& [name, recs] : b.channels) {
    auto& list = j["channels"][name];
    list = json::array();
    for (const auto& r : recs) list.push_back(to_json(r));
  }
  const std::string body = j.dump(1) + "\n";
  const auto dir = std::filesystem::path(path).parent_path();
  std::error_code ec;
  if (!dir.empty()) std::filesystem::create_directories(dir, ec);
  const std::string tmp = path + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) {
    error = tmp + ": " + std::strerror(errno);
    return false;
  }
  const bool ok = write_all(fd, body) && ::fsync(fd) == 0;
  const int saved = errno;
  ::close(fd);
  if (!ok) {
    error = tmp + ": " + std::strerror(saved);
    ::unlink(tmp.c_str());
    return false;
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    error = path + ": rename: " + std::strerror(errno);
    ::unlink(tmp.c_str());
    return false;
  }
  return true;
}

}  // namespace vibfuse::alarms
