// The recorder: continuous WAV rotation, the pre-trigger rings and event captures with their
// sidecars, and the publisher loop. Over 400 lines because the capture state machine (ring,
// pending trigger, running capture) is one piece that does not split cleanly; the settings
// (settings.cpp), retention and the disk-error state (storage.cpp), the capture routes
// (captures.cpp), the sidecar (sidecar.cpp) and WAV I/O (wav.cpp) are apart.
#include "vibfuse/recorder/recorder.hpp"

#include "recorder_internal.hpp"
#include "vibfuse/web/adopt.hpp"

#include <prometheus/counter.h>
#include <prometheus/family.h>
#include <prometheus/gauge.h>
#include <prometheus/registry.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <boost/asio/io_context.hpp>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <map>
#include <optional>
#include <thread>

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

/// UTC time as 20261214T153000.123Z (sortable, no characters special to shells).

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

}  // namespace

/// Per-channel state: the open recording and the event capture machinery.
struct Recorder::Channel {
  std::uint32_t id = 0;  // ChannelInfo::id
  bool enabled = false;
  double fs_hz = 0.0;
  std::uint32_t rate_hz = 0;
  std::string name;
  WavWriter rec;
  std::int64_t next_index = 0;    // expected first_index of the next block
  std::uint64_t max_samples = 0;  // per file, from rotate_period_s
  // Event capture: the pre-trigger samples are read from the history (the daemon's shared one,
  // or the recorder's own), which holds the pre_filled contiguous samples that end at the
  // current position; pre_cap = pre_n + the allowed event delay is the most it may look back.
  std::size_t pre_n = 0;  // samples of event_pre_s
  std::size_t pre_cap = 0;
  std::size_t pre_filled = 0;
  WavWriter ev;
  std::uint64_t post_left = 0;
  // The running capture, for its announcement on the bus: first sample, trigger, reason.
  std::int64_t ev_first_index = 0;
  std::int64_t ev_trigger_index = 0;
  std::int64_t ev_trigger_time_ns = 0;  // CLOCK_REALTIME
  TriggerReason ev_reason = TriggerReason::kManual;
  bool have_index = false;
  // A trigger waiting for its sample position (or for the next block).
  bool pending = false;
  std::int64_t pending_index = -1;  // -1: at the next sample
  TriggerReason pending_reason = TriggerReason::kAlarm;
  // Sidecar: the latest facts from the monitoring publisher, those of the pending trigger and
  // those of the running capture with where it starts.
  CaptureFacts facts;
  CaptureFacts pending_facts;
  SidecarData side;
  std::map<std::string, std::string> labels;
  std::string channel_name;

  // Samples [index, index + n) passed: own history (if any) takes them, the look-back grows.
  void push_pre(outputs::SampleHistory* own, std::int64_t index, const double* x, std::size_t n) {
    if (pre_cap == 0 || n == 0) return;
    if (own != nullptr) own->write(id, index, x, n);
    pre_filled = std::min(pre_cap, pre_filled + n);
  }
};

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

void Recorder::open_recording(Channel& c, const outputs::FusedBlock& b) {
  const std::string path =
      (fs::path(s_.dir) / (c.name + "-" + utc_stamp(b.mono_time_ns + realtime_offset_ns_) + "-" +
                           std::to_string(b.first_index) + ".wav"))
          .string();
  std::string err;
  if (!c.rec.open(path, c.rate_hz, err)) {
    if (!degraded_) spdlog::error("recorder: cannot create {}", err);
    count_error(c.rec.last_errno(), true);
    return;
  }
  open_rec_bytes_ += c.rec.file_bytes();
  ++stats_.files_opened;
  m_->opened->Increment();
}

void Recorder::close_recording(Channel& c) {
  if (!c.rec.is_open()) return;
  const std::string path = c.rec.path();
  const auto bytes = c.rec.file_bytes();
  open_rec_bytes_ -= bytes;
  if (c.rec.samples() == 0) {
    c.rec.discard();  // a header alone (its first write failed) is no recording
    return;
  }
  c.rec.close();
  closed_recordings_.push_back({path, bytes});
  closed_rec_bytes_ += bytes;
  enforce_retention();
}

bool Recorder::start_event(Channel& c, std::int64_t trigger_index, std::int64_t position,
                           std::int64_t trigger_time_ns, TriggerReason why) {
  auto failed = [&] {
    if (why != TriggerReason::kThreshold) {  // threshold captures are no bus trigger
      ++stats_.triggers_failed;
      m_->trig_failed->Increment();
    }
    return false;
  };
  if (!may_write()) return failed();
  const std::string path = (fs::path(s_.dir) / "events" /
                            (c.name + "-" + utc_stamp(trigger_time_ns + realtime_offset_ns_) + "-" +
                             std::to_string(trigger_index) + "-" + reason_name(why) + ".wav"))
                               .string();
  std::string err;
  if (!c.ev.open(path, c.rate_hz, err)) {
    if (!degraded_) spdlog::error("recorder: event capture: {}", err);
    count_error(c.ev.last_errno(), true);
    return failed();
  }
  ++stats_.events_started;
  m_->events->Increment();
  spdlog::info("recorder: event capture ({}) on {} -> {}", reason_name(why), c.name, path);
  c.ev_trigger_index = trigger_index;
  c.ev_trigger_time_ns = trigger_time_ns + realtime_offset_ns_;
  c.ev_reason = why;
  c.side = SidecarData{};
  c.side.channel = c.channel_name;
  c.side.labels = c.labels;
  c.side.sample_rate_hz = c.fs_hz;
  c.side.trigger = reason_name(why);
  c.side.trigger_index = trigger_index;
  c.side.trigger_time_ns = trigger_time_ns + realtime_offset_ns_;
  c.side.pre_s = s_.event_pre_s;
  c.side.post_s = s_.event_post_s;
  c.side.wav = fs::path(path).filename().string();
  c.side.facts = c.pending_facts;
  // The ring holds [position - pre_filled, position); the capture wants
  // [trigger_index - pre_n, trigger_index + post_n). The trigger may lie behind `position` when
  // the alarm reached the recorder late: the ring's extra event_max_delay_s covers that.
  const auto post_n = static_cast<std::int64_t>(std::llround(s_.event_post_s * c.fs_hz));
  const auto oldest = position - static_cast<std::int64_t>(c.pre_filled);
  const auto from = std::max(oldest, trigger_index - static_cast<std::int64_t>(c.pre_n));
  const auto to = std::min(position, trigger_index + post_n);
  const std::int64_t first = from < to && c.pre_cap > 0 ? from : std::max(position, trigger_index);
  c.side.first_index = first;
  c.side.first_time_ns =
      c.side.trigger_time_ns -
      static_cast<std::int64_t>(static_cast<double>(trigger_index - first) / c.fs_hz * 1e9);
  c.ev_first_index = first;
  if (from < to && c.pre_cap > 0) {
    // In slices through a small buffer: the history is read where it is, never copied whole.
    std::array<float, 4096> buf{};
    bool ok = true;
    bool lost = false;
    for (std::int64_t at = from; at < to && ok; at += static_cast<std::int64_t>(buf.size())) {
      const auto k = static_cast<std::size_t>(
          std::min<std::int64_t>(to - at, static_cast<std::int64_t>(buf.size())));
      lost = !history_->read(c.id, at, k, buf.data());
      ok = !lost && c.ev.write(buf.data(), k);
    }
    if (!ok) {
      // Without its pre-trigger part the capture is not what it says: remove it.
      if (lost) {
        // The daemon's history moved past the pre-trigger (this thread fell behind): counted
        // (stats, the publisher's error counter) and, for a bus trigger, as a failed one.
        spdlog::error("recorder: event capture {}: pre-trigger samples no longer held", path);
        ++stats_.history_lost;
      } else {
        if (!degraded_) spdlog::error("recorder: event capture {}: write failed", path);
        count_error(c.ev.last_errno(), true);
      }
      c.ev.discard();
      return failed();
    }
    write_ok();
  }
  open_ev_bytes_ += c.ev.file_bytes();
  c.post_left = static_cast<std::uint64_t>(
      std::max<std::int64_t>(0, trigger_index + post_n - std::max(position, trigger_index)));
  if (c.post_left == 0) finish_event(c);
  return true;
}

void Recorder::on_event(const outputs::Event& e) {
  auto count = [](std::uint64_t& stat, prometheus::Counter* m) {
    ++stat;
    m->Increment();
  };
  if (e.kind == outputs::EventKind::kCaptureInfo) {
    if (e.channel < ch_.size()) ch_[e.channel]->facts.apply(e);
    return;
  }
  // Commands to the alarms, or our own announcements: no trigger.
  if (e.kind == outputs::EventKind::kAcknowledge || e.kind == outputs::EventKind::kRelearn ||
      e.kind == outputs::EventKind::kCaptureWritten) {
    return;
  }
  TriggerReason why = TriggerReason::kManual;
  bool wanted = false;
  if (e.kind == outputs::EventKind::kManual) {
    wanted = true;
  } else if (e.kind == outputs::EventKind::kCaptureRequest) {
    wanted = true;
    why = reason_from_name(e.name_view());
  } else if (e.kind == outputs::EventKind::kAlarm && e.to > e.from) {
    why = TriggerReason::kAlarm;
    if (e.health != 0) {
      wanted = s_.event_on_sensor_health;
    } else {
      wanted = (s_.event_on_alarm == "alert" && e.to >= 1) ||
               (s_.event_on_alarm == "danger" && e.to >= 2);
    }
  }
  if (!wanted || e.channel >= ch_.size() || !ch_[e.channel]->enabled) {
    count(stats_.triggers_ignored, m_->trig_ignored);
    return;
  }
  Channel& c = *ch_[e.channel];
  if (c.ev.is_open() || c.pending) {  // that capture already covers this moment
    count(stats_.triggers_absorbed, m_->trig_absorbed);
    return;
  }
  count(stats_.triggers_accepted, m_->trig_accepted);
  c.pending = true;
  c.pending_index = e.sample_index;
  c.pending_reason = why;
  c.pending_facts = c.facts;
}

void Recorder::add_lost_triggers(std::uint64_t n) {
  stats_.triggers_lost += n;
  m_->trig_lost->Increment(static_cast<double>(n));
}

void Recorder::finish_event(Channel& c) {
  if (!c.ev.is_open()) return;
  const std::string path = c.ev.path();
  auto bytes = c.ev.file_bytes();
  open_ev_bytes_ -= bytes;
  if (c.ev.samples() == 0) {  // nothing was captured (its first write failed)
    c.ev.discard();
    c.post_left = 0;
    return;
  }
  c.side.samples = c.ev.samples();
  c.ev.close();
  c.post_left = 0;
  ++stats_.events_written;
  std::string err;
  const bool side_ok = write_sidecar(path, c.side, err);
  const int side_errno = errno;
  if (side_ok) {
    ++stats_.sidecars_written;
    std::error_code none;
    const auto side = fs::file_size(sidecar_path(path), none);
    if (!none) bytes += side;
  } else {
    spdlog::error("recorder: capture sidecar: {}", err);
    count_error(side_errno, false);
  }
  closed_events_.push_back({path, bytes});
  closed_ev_bytes_ += bytes;
  announce_capture(c, path);
  enforce_retention();
}

void Recorder::announce_capture(const Channel& c, const std::string& path) {
  if (events_ == nullptr) return;
  outputs::Event e;
  e.kind = outputs::EventKind::kCaptureWritten;
  e.channel = c.id;
  e.sample_index = c.ev_first_index;
  e.trigger_index = c.ev_trigger_index;
  e.trigger_time_ns = c.ev_trigger_time_ns;
  e.set_name(reason_name(c.ev_reason));
  if (!e.set_path(path)) {
    spdlog::warn("recorder: capture path {} too long for the event bus; not announced", path);
  }
  events_->publish(e);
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

  // Continuous recording: a WAV file has no timestamps, so a gap starts a new file.
  if (s_.continuous) {
    if (c.rec.is_open() && (gap || c.rec.samples() + b.count > c.max_samples ||
                            c.rec.file_bytes() + 4ULL * b.count > s_.rotate_bytes)) {
      close_recording(c);
    }
    // While degraded, nothing is tried before the backoff has passed: one failure per retry,
    // not one per block and channel.
    bool wrote = false;
    if (!may_write()) {
      // These samples will be missing, and a WAV file has no timestamps: the file ends here.
      close_recording(c);
    } else {
      if (!c.rec.is_open()) open_recording(c, b);
      if (c.rec.is_open()) {
        if (c.rec.write(b.samples.data(), b.count)) {
          wrote = true;
          stats_.samples_written += b.count;
          m_->samples->Increment(b.count);
          open_rec_bytes_ += 4ULL * b.count;
          write_ok();
          if (closed_rec_bytes_ + open_rec_bytes_ > s_.retention_bytes) enforce_retention();
        } else {
          if (!degraded_) spdlog::error("recorder: write to {} failed", c.rec.path());
          count_error(c.rec.last_errno(), true);
          close_recording(c);  // keeps the samples written so far (a header alone is removed)
        }
      }
    }
    if (!wrote) {
      stats_.samples_lost += b.count;
      m_->lost->Increment(b.count);
    }
  }

  // Event capture. A gap ends a running capture and empties the pre-trigger ring, because both
  // must hold contiguous signal.
  if (gap) {
    finish_event(c);
    c.pre_filled = 0;
  }
  outputs::SampleHistory* own = own_history_.get();
  const double* x = b.samples.data();
  const std::size_t n = b.count;
  std::size_t i = 0;
  while (i < n) {
    if (c.ev.is_open()) {
      const auto k = static_cast<std::size_t>(std::min<std::uint64_t>(n - i, c.post_left));
      // The captured samples also feed the ring so back-to-back events keep their pre-trigger.
      c.push_pre(own, b.first_index + static_cast<std::int64_t>(i), x + i, k);
      i += k;
      const bool can = may_write();
      if (!can || !c.ev.write(x + i - k, k)) {
        // An incomplete capture is removed, never left short on disk.
        if (can) count_error(c.ev.last_errno(), true);
        spdlog::error("recorder: event capture {} could not be completed; removed", c.ev.path());
        open_ev_bytes_ -= c.ev.file_bytes();
        c.ev.discard();
        c.post_left = 0;
        if (c.ev_reason != TriggerReason::kThreshold) {
          ++stats_.triggers_failed;
          m_->trig_failed->Increment();
        }
        continue;
      }
      open_ev_bytes_ += 4ULL * k;
      write_ok();
      c.post_left -= k;
      if (closed_ev_bytes_ + open_ev_bytes_ > s_.event_retention_bytes) enforce_retention();
      if (c.post_left == 0) finish_event(c);
      continue;
    }
    // The next trigger in [i, n): a pending event (its sample position, or now when that has
    // passed or is unknown), or the first sample over the threshold before it.
    const std::int64_t here = b.first_index + static_cast<std::int64_t>(i);
    std::size_t t = n;
    std::int64_t trigger_index = 0;
    TriggerReason why = TriggerReason::kThreshold;
    if (c.pending) {
      const std::int64_t at = c.pending_index < 0 ? here : c.pending_index;
      if (at < b.first_index + static_cast<std::int64_t>(n)) {
        t = at <= here ? i : static_cast<std::size_t>(at - b.first_index);
        trigger_index = at;
        why = c.pending_reason;
      }
    }
    if (s_.trigger_abs_threshold_m_s2 > 0.0) {
      for (std::size_t j = i; j < t; ++j) {
        if (std::abs(x[j]) > s_.trigger_abs_threshold_m_s2) {
          t = j;
          trigger_index = b.first_index + static_cast<std::int64_t>(j);
          why = TriggerReason::kThreshold;
          break;
        }
      }
    }
    c.push_pre(own, here, x + i, t - i);
    i = t;
    if (t < n) {
      if (c.pending) {
        // A threshold capture starting first covers the pending alarm's moment too.
        if (why == TriggerReason::kThreshold) {
          ++stats_.triggers_absorbed;
          m_->trig_absorbed->Increment();
        }
        c.pending = false;
      }
      const std::int64_t position = b.first_index + static_cast<std::int64_t>(t);
      const auto trig_ns =
          b.mono_time_ns + static_cast<std::int64_t>(
                               static_cast<double>(trigger_index - b.first_index) / c.fs_hz * 1e9);
      if (!start_event(c, trigger_index, position, trig_ns, why)) {
        // Could not create the file: keep the ring contiguous and resume at the next block.
        c.push_pre(own, b.first_index + static_cast<std::int64_t>(i), x + i, n - i);
        break;
      }
    }
  }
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

void RecorderPublisher::run(outputs::PublisherContext& ctx) {
  Recorder r(settings_, ctx.channels, ctx.registry, nullptr, ctx.history);
  r.announce_captures_on(ctx.events);
  // Capture downloads are written asynchronously and progressed by poll() in this loop, so a
  // slow browser never holds up recording.
  boost::asio::io_context io(1);
  const std::string events_dir = (fs::path(settings_.dir) / "events").string();
  if (ctx.http != nullptr) ctx.http->set_open(true);
  std::optional<outputs::EventBus::Reader> events;
  if (ctx.events != nullptr) events.emplace(*ctx.events);
  std::uint64_t lost_seen = 0;
  std::uint64_t history_lost_seen = 0;
  while (!ctx.stop.stop_requested()) {
    if (events) {
      outputs::Event e;
      while (events->next(e)) r.on_event(e);
      if (events->lost() != lost_seen) {
        r.add_lost_triggers(events->lost() - lost_seen);
        lost_seen = events->lost();
      }
    }
    std::size_t n = 0;
    while (n < 256) {
      const outputs::FusedBlock* b = ctx.next();
      if (b == nullptr) break;
      r.consume(*b);
      ++n;
    }
    if (r.stats().history_lost != history_lost_seen && ctx.errors != nullptr) {
      ctx.errors->fetch_add(r.stats().history_lost - history_lost_seen, std::memory_order_relaxed);
    }
    history_lost_seen = r.stats().history_lost;
    r.tick();
    if (ctx.http != nullptr) {
      for (int k = 0; k < 8; ++k) {
        auto h = ctx.http->take();
        if (!h) break;
        auto sock = web::adopt(io, *h);
        if (!sock) continue;
        web::write_and_close(std::move(*sock), captures_reply(events_dir, web::to_request(*h)),
                             std::move(h->ticket), h->request.version());
      }
      io.restart();
      io.poll();
    }
    if (n == 0) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  if (ctx.http != nullptr) ctx.http->set_open(false);
  r.close();
}

outputs::PublisherDescriptor recorder_publisher_descriptor() {
  outputs::PublisherDescriptor d;
  d.type = "recorder";
  d.summary = "rotating float32 WAV recordings per channel, and event captures on triggers";
  d.settings_markdown = [] { return RecorderSettings::schema().markdown(); };
  d.http_prefixes = capture_prefixes();
  d.float32_samples = true;  // its recordings and captures are float32 WAV
  d.history_samples = [](const config::RawNode& settings, const outputs::ChannelInfo& ci) {
    RecorderSettings s;
    config::Diagnostics diag("recorder");
    if (settings.present() && !RecorderSettings::schema().parse_into(
                                  settings.node, s, config::Context{diag, settings.path})) {
      return std::size_t{0};  // invalid settings build no recorder (create() reports why)
    }
    return Recorder::history_samples(s, ci);
  };
  d.create = [](const config::RawNode& settings,
                const config::Context& c) -> std::unique_ptr<outputs::Publisher> {
    RecorderSettings s;
    if (settings.present() && !RecorderSettings::schema().parse_into(settings.node, s, c)) {
      return nullptr;
    }
    return std::make_unique<RecorderPublisher>(std::move(s));
  };
  return d;
}

}  // namespace vibfuse::recorder
