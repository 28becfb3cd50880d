// The capture sidecar: its JSON document and its atomic write through the recorder's FileOps.
#include "vibfuse/recorder/sidecar.hpp"

#include <fcntl.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <nlohmann/json.hpp>

namespace vibfuse::recorder {

namespace {
std::string rfc3339_ns(std::int64_t ns) {
  const std::time_t secs = static_cast<std::time_t>(ns / 1'000'000'000);
  const auto frac = static_cast<long>(ns % 1'000'000'000);
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char buf[48];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%09ldZ", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, frac);
  return buf;
}
// JSON has no NaN: an unknown value is null.
nlohmann::json number(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json();
}
}  // namespace

void CaptureFacts::apply(const outputs::Event& e) {
  if (e.sample_index != index) {
    *this = CaptureFacts{};
    index = e.sample_index;
  }
  const std::string_view n = e.name_view();
  if (n.starts_with("state=")) {
    state = std::string(n.substr(6));
  } else if (n == "speed_hz") {
    speed_hz = e.value;
    has_speed = true;
  } else {
    for (auto& [k, v] : indicators) {
      if (k == n) {
        v = e.value;
        return;
      }
    }
    indicators.emplace_back(std::string(n), e.value);
  }
}

std::string sidecar_path(const std::string& wav) {
  const auto dot = wav.rfind(".wav");
  return (dot == std::string::npos ? wav : wav.substr(0, dot)) + ".json";
}

std::string sidecar_json(const SidecarData& d) {
  nlohmann::json j;
  j["format"] = "vibfuse-capture";
  j["version"] = 1;
  j["wav"] = d.wav;
  j["channel"] = d.channel;
  j["labels"] = d.labels;
  j["unit"] = "m/s^2";
  j["sample_format"] = "float32";
  j["sample_rate_hz"] = d.sample_rate_hz;
  j["first_index"] = d.first_index;
  j["first_time"] = rfc3339_ns(d.first_time_ns);
  j["first_time_unix_s"] = static_cast<double>(d.first_time_ns) * 1e-9;
  j["samples"] = d.samples;
  j["pre_s"] = d.pre_s;
  j["post_s"] = d.post_s;
  j["trigger"] = {{"reason", d.trigger},
                  {"index", d.trigger_index},
                  {"time", rfc3339_ns(d.trigger_time_ns)},
                  {"time_unix_s", static_cast<double>(d.trigger_time_ns) * 1e-9}};
  const auto& f = d.facts;
  j["state"] = f.state.empty() ? nlohmann::json() : nlohmann::json(f.state);
  j["speed_hz"] = f.has_speed ? number(f.speed_hz) : nlohmann::json();
  j["indicators"] = nlohmann::json::object();
  for (const auto& [k, v] : f.indicators) j["indicators"][k] = number(v);
  // The facts are those of the latest window before the trigger: where they hold.
  j["indicators_index"] = f.index >= 0 ? nlohmann::json(f.index) : nlohmann::json();
  return j.dump(1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
}

bool write_sidecar(const std::string& wav, const SidecarData& d, std::string& error, FileOps& ops) {
  const std::string path = sidecar_path(wav);
  const std::string tmp = path + ".tmp";
  const std::string body = sidecar_json(d);
  const int fd = ops.open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) {
    error = tmp + ": " + std::strerror(errno);
    return false;
  }
  bool ok = write_all(ops, fd, body.data(), body.size());
  int err = errno;
  if (ops.close(fd) != 0 && ok) {
    ok = false;
    err = errno;
  }
  if (ok && ops.rename(tmp.c_str(), path.c_str()) != 0) {
    ok = false;
    err = errno;
  }
  if (ok) return true;
  // What a full disk let through is no sidecar: remove it rather than leave one per capture.
  (void)ops.unlink(tmp.c_str());
  error = path + ": " + std::strerror(err);
  errno = err;
  return false;
}

}  // namespace vibfuse::recorder
