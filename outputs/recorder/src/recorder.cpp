// The recorder's core: channels set up, each block handed to recording and capture, ticks.
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>

#include "recorder_internal.hpp"

namespace vibfuse::recorder {
namespace fs = std::filesystem;

const char* reason_name(TriggerReason r) {
  switch (r) {
    case TriggerReason::kAlarm:
      return "alarm";
    case TriggerReason::kManual:
      return "manual";
    case TriggerReason::kThreshold:
      return "threshold";
    case TriggerReason::kInterval:
      return "interval";
    case TriggerReason::kStateChange:
      return "state_change";
    case TriggerReason::kIndicatorChange:
      return "indicator_change";
  }
  return "unknown";
}

TriggerReason reason_from_name(std::string_view n) {
  if (n == "interval") return TriggerReason::kInterval;
  if (n == "state_change") return TriggerReason::kStateChange;
  if (n == "indicator_change") return TriggerReason::kIndicatorChange;
  if (n == "alarm") return TriggerReason::kAlarm;
  if (n == "threshold") return TriggerReason::kThreshold;
  return TriggerReason::kManual;
}

namespace {

/// Channel names become file-name prefixes: anything outside [A-Za-z0-9._-] becomes '_'.
std::string safe_name(const std::string& n) {
  std::string out = n.empty() ? std::string("channel") : n;
  for (auto& ch : out) {
    const bool ok = (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') ||
                    (ch >= '0' && ch <= '9') || ch == '.' || ch == '_' || ch == '-';
    if (!ok) ch = '_';
  }
  if (out[0] == '.') out[0] = '_';
  return out;
}

}  // namespace

std::string utc_stamp(std::int64_t realtime_ns) {
  const std::time_t secs = static_cast<std::time_t>(realtime_ns / 1'000'000'000);
  const auto ms = static_cast<int>((realtime_ns / 1'000'000) % 1000);
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char buf[40];
  std::snprintf(buf, sizeof buf, "%04d%02d%02dT%02d%02d%02d.%03dZ", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, ms);
  return buf;
}

std::size_t Recorder::history_samples(const RecorderSettings& s, const outputs::ChannelInfo& ci) {
  if (!s.channels.empty() &&
      std::find(s.channels.begin(), s.channels.end(), ci.name) == s.channels.end()) {
    return 0;
  }
  return static_cast<std::size_t>(std::llround(s.event_pre_s * ci.fs_hz)) +
         static_cast<std::size_t>(std::llround(s.event_max_delay_s * ci.fs_hz));
}

Recorder::Recorder(RecorderSettings s, std::vector<outputs::ChannelInfo> channels,
                   prometheus::Registry* registry, FileOps* ops,
                   const outputs::SampleHistory* shared)
    : s_(std::move(s)), info_(std::move(channels)), ops_(ops), history_(shared) {
  if (registry == nullptr) {
    own_registry_ = std::make_shared<prometheus::Registry>();
    registry = own_registry_.get();
  }
  m_ = std::make_unique<Metrics>(*registry);
  realtime_offset_ns_ = clock_ns(CLOCK_REALTIME) - clock_ns(CLOCK_MONOTONIC);
  for (const auto& n : s_.channels) {
    if (std::none_of(info_.begin(), info_.end(), [&](const auto& c) { return c.name == n; })) {
      spdlog::error("recorder: settings.channels names unknown channel '{}'; ignored", n);
    }
  }
  std::vector<std::size_t> own_cap;  // indexed by ChannelInfo::id like info_
  for (const auto& ci : info_) {
    auto c = std::make_unique<Channel>();
    c->id = ci.id;
    c->enabled = s_.channels.empty() ||
                 std::find(s_.channels.begin(), s_.channels.end(), ci.name) != s_.channels.end();
    c->fs_hz = ci.fs_hz;
    c->rate_hz = static_cast<std::uint32_t>(std::lround(ci.fs_hz));
    c->name = safe_name(ci.name);
    c->channel_name = ci.name;
    c->labels = ci.labels;
    c->max_samples =
        std::max<std::uint64_t>(1, static_cast<std::uint64_t>(s_.rotate_period_s * ci.fs_hz));
    c->pre_n = static_cast<std::size_t>(std::llround(s_.event_pre_s * ci.fs_hz));
    c->pre_cap = c->enabled ? history_samples(s_, ci) : 0;
    own_cap.push_back(c->pre_cap);
    if (ops_ != nullptr) {
      c->rec.use(*ops_);
      c->ev.use(*ops_);
    }
    ch_.push_back(std::move(c));
  }
  if (history_ == nullptr) {
    own_history_ = std::make_unique<outputs::SampleHistory>(own_cap);
    history_ = own_history_.get();
  }
  // Retention acts on closed files; the open ones (one per channel) must fit beside them.
  std::uint64_t open_max = 0;
  for (const auto& c : ch_) {
    if (c->enabled) open_max += std::min(s_.rotate_bytes, kWavHeaderBytes + 4 * c->max_samples);
  }
  if (s_.continuous && open_max > s_.retention_bytes) {
    spdlog::warn(
        "recorder: retention_bytes {} is below the {} bytes the open files can reach; "
        "the budget cannot be held",
        s_.retention_bytes, open_max);
  }
  std::error_code ec;
  fs::create_directories(fs::path(s_.dir) / "events", ec);
  if (ec) {
    // The first open() reports it again and counts it; the daemon keeps running.
    spdlog::error("recorder: cannot create {}: {}", s_.dir, ec.message());
  }
  scan_existing();
  enforce_retention();
}

Recorder::~Recorder() {
  close();
}

void Recorder::consume(const outputs::FusedBlock& b) {
  if (b.channel >= ch_.size() || b.count > acquisition::kBlockCapacity) return;
  Channel& c = *ch_[b.channel];
  if (!c.enabled || b.count == 0) return;
  const bool gap = (c.have_index && b.first_index != c.next_index) ||
                   (b.flags & (static_cast<std::uint32_t>(outputs::kFusedGapBefore) |
                               static_cast<std::uint32_t>(acquisition::kBlockGapBefore))) != 0;
  c.next_index = b.first_index + b.count;
  c.have_index = true;
  if (s_.continuous) record_block(c, b, gap);
  capture_block(c, b, gap);
}

void Recorder::tick() {
  const auto now = clock_ns(CLOCK_MONOTONIC);
  if (static_cast<double>(now - last_header_update_ns_) < s_.header_update_period_s * 1e9) return;
  last_header_update_ns_ = now;
  realtime_offset_ns_ = clock_ns(CLOCK_REALTIME) - now;
  for (auto& c : ch_) {
    if (c->rec.is_open() && !c->rec.update_header()) count_error(c->rec.last_errno(), false);
    if (c->ev.is_open() && !c->ev.update_header()) count_error(c->ev.last_errno(), false);
  }
  enforce_retention();
}

void Recorder::close() {
  for (auto& c : ch_) {
    close_recording(*c);
    finish_event(*c);
  }
}

}  // namespace vibfuse::recorder
