// What a reload compares to keep things running (reload_diff.hpp).
#include "reload_diff.hpp"

#include <yaml-cpp/yaml.h>

#include <unordered_map>

namespace vibfuse::daemon {

namespace {
std::string dump(const config::RawNode& n) {
  return n.node.IsDefined() ? YAML::Dump(n.node) : std::string();
}
bool same_backoff(const acquisition::Backoff& a, const acquisition::Backoff& b) {
  return a.initial_s == b.initial_s && a.max_s == b.max_s && a.factor == b.factor &&
         a.healthy_s == b.healthy_s;
}
}  // namespace

bool same_stream(const StreamConfig& a, const StreamConfig& b) {
  return a.name == b.name && a.unit == b.unit && a.rate_hz == b.rate_hz &&
         a.calibration == b.calibration && a.queue_blocks == b.queue_blocks && a.kind == b.kind &&
         a.tacho == b.tacho;
}
bool same_publisher(const PublisherConfig& a, const PublisherConfig& b) {
  return a.name == b.name && a.type == b.type && a.queue_blocks == b.queue_blocks &&
         same_backoff(a.backoff, b.backoff) && dump(a.settings) == dump(b.settings);
}
int index_of_stream(const DaemonConfig& cfg, const std::string& name) {
  for (std::size_t i = 0; i < cfg.streams.size(); ++i) {
    if (cfg.streams[i].name == name) return static_cast<int>(i);
  }
  return -1;
}
bool same_source(const DaemonConfig& a_cfg, const SourceConfig& a, const DaemonConfig& b_cfg,
                 const SourceConfig& b) {
  if (a.name != b.name || a.type != b.type || !same_backoff(a.backoff, b.backoff) ||
      a.streams != b.streams || dump(a.settings) != dump(b.settings)) {
    return false;
  }
  for (const auto& sname : a.streams) {
    const int ia = index_of_stream(a_cfg, sname);
    const int ib = index_of_stream(b_cfg, sname);
    if (ia < 0 || ia != ib ||
        !same_stream(a_cfg.streams[static_cast<std::size_t>(ia)],
                     b_cfg.streams[static_cast<std::size_t>(ib)])) {
      return false;
    }
  }
  return true;
}
bool same_table(const std::vector<outputs::ChannelInfo>& a,
                const std::vector<outputs::ChannelInfo>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (a[i].id != b[i].id || a[i].name != b[i].name || a[i].fs_hz != b[i].fs_hz ||
        a[i].labels != b[i].labels) {
      return false;
    }
  }
  return true;
}
std::vector<outputs::ChannelInfo> channel_table(const DaemonConfig& cfg) {
  std::unordered_map<std::string, double> rate;
  for (const auto& st : cfg.streams) rate.emplace(st.name, st.rate_hz);
  std::vector<outputs::ChannelInfo> out;
  for (std::size_t i = 0; i < cfg.channels.size(); ++i) {
    const ChannelConfig& cc = cfg.channels[i];
    outputs::ChannelInfo info;
    info.id = static_cast<std::uint32_t>(i);
    info.name = cc.name;
    info.fs_hz = rate.at(cc.high);
    info.labels = cc.label_map;
    out.push_back(std::move(info));
  }
  return out;
}

}  // namespace vibfuse::daemon
