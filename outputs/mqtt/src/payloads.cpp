#include "vibfuse/mqtt/payloads.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <ctime>
#include <nlohmann/json.hpp>

namespace vibfuse::mqtt {

using nlohmann::json;

namespace {
json number(double v) {
  return std::isfinite(v) ? json(v) : json(nullptr);
}
std::string dump(const json& j) {
  return j.dump(-1, ' ', false, json::error_handler_t::replace);
}
const char* level_name(int l) {
  return l >= 2 ? "danger" : l == 1 ? "alert" : "normal";
}
}  // namespace

std::string topic_level(std::string_view name) {
  std::string out = name.empty() ? std::string("_") : std::string(name);
  for (auto& ch : out) {
    const bool ok = (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') ||
                    (ch >= '0' && ch <= '9') || ch == '.' || ch == '_' || ch == '-';
    if (!ok) ch = '_';
  }
  return out;
}

std::string channel_topic(const std::string& base, std::string_view channel,
                          std::string_view kind) {
  return base + "/" + topic_level(channel) + "/" + std::string(kind);
}

std::string indicator_unit(std::string_view n) {
  if (n.ends_with("_m_s2")) return "m/s^2";
  if (n.ends_with("_mm_s")) return "mm/s";
  if (n.ends_with("_um")) return "um";
  if (n.ends_with("_hz")) return "Hz";
  return "";
}

std::string utc_iso(std::int64_t ns) {
  const auto secs = static_cast<std::time_t>(ns / 1'000'000'000);
  const auto ms = static_cast<int>((ns / 1'000'000) % 1000);
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char buf[96];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, ms);
  return buf;
}

std::string indicators_json(std::uint64_t seq, std::int64_t time_ns, const IndicatorSnapshot& s) {
  json j;
  j["seq"] = seq;
  j["time"] = utc_iso(time_ns);
  j["time_ns"] = time_ns;
  j["channel"] = s.channel;
  j["labels"] = s.labels;
  json ind = json::object();
  for (const auto& [name, v] : s.values) {
    ind[name] = {{"value", number(v)}, {"unit", indicator_unit(name)}};
  }
  j["indicators"] = std::move(ind);
  if (s.machine_running >= 0) j["machine_running"] = s.machine_running > 0.5;
  return dump(j);
}

std::string alarm_json(std::uint64_t seq, std::int64_t time_ns, const AlarmMessage& a) {
  json j;
  j["seq"] = seq;
  j["time"] = utc_iso(time_ns);
  j["time_ns"] = time_ns;
  j["channel"] = a.channel;
  j["labels"] = a.labels;
  j["alarm"] = a.alarm;
  j["kind"] = a.sensor_health ? "sensor_health" : "vibration";
  j["from"] = level_name(a.from);
  j["to"] = level_name(a.to);
  if (a.sample_index >= 0) j["sample_index"] = a.sample_index;
  return dump(j);
}

std::vector<std::string> capture_chunks(std::uint64_t first_seq, const CaptureMessage& c,
                                        std::span<const float> samples, std::size_t max_bytes) {
  json h;
  h["capture_id"] = c.capture_id;
  h["channel"] = c.channel;
  h["labels"] = c.labels;
  h["file"] = c.file;
  h["rate_hz"] = c.rate_hz;
  h["unit"] = "m/s^2";
  h["format"] = "float32le";
  h["first_index"] = c.first_index;
  h["first_time"] = utc_iso(c.first_time_ns);
  h["first_time_ns"] = c.first_time_ns;
  h["total_samples"] = samples.size();
  h["trigger"] = {{"reason", c.reason},
                  {"index", c.trigger_index},
                  {"time", utc_iso(c.trigger_time_ns)},
                  {"time_ns", c.trigger_time_ns}};
  // Room for the header: measured with the largest values the per-chunk fields can take.
  json probe = h;
  probe["seq"] = first_seq + samples.size();
  probe["chunk"] = samples.size();
  probe["chunks"] = samples.size();
  probe["chunk_first_index"] = c.first_index + static_cast<std::int64_t>(samples.size());
  probe["count"] = samples.size();
  const std::size_t head = 4 + dump(probe).size();
  const std::size_t per =
      max_bytes > head + 4 ? std::max<std::size_t>(1, (max_bytes - head) / 4) : 1;
  const std::size_t chunks = std::max<std::size_t>(1, (samples.size() + per - 1) / per);
  std::vector<std::string> out;
  out.reserve(chunks);
  for (std::size_t k = 0; k < chunks; ++k) {
    const std::size_t from = k * per;
    const std::size_t n = std::min(per, samples.size() - std::min(samples.size(), from));
    json j = h;
    j["seq"] = first_seq + k;
    j["chunk"] = k;
    j["chunks"] = chunks;
    j["chunk_first_index"] = c.first_index + static_cast<std::int64_t>(from);
    j["count"] = n;
    const std::string text = dump(j);
    std::string p(4 + text.size() + 4 * n, '\0');
    const auto len = static_cast<std::uint32_t>(text.size());
    p[0] = static_cast<char>(len >> 24);
    p[1] = static_cast<char>(len >> 16);
    p[2] = static_cast<char>(len >> 8);
    p[3] = static_cast<char>(len);
    std::memcpy(p.data() + 4, text.data(), text.size());
    // float32 little-endian: the host order on every platform vibfuse builds for (x86-64, arm64).
    if (n > 0) std::memcpy(p.data() + 4 + text.size(), samples.data() + from, 4 * n);
    out.push_back(std::move(p));
  }
  return out;
}

}  // namespace vibfuse::mqtt
