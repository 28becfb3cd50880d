// Event captures: bus triggers, the per-channel capture state machine, sidecar, announcement.
#include <prometheus/counter.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <filesystem>

#include "recorder_internal.hpp"

namespace vibfuse::recorder {
namespace fs = std::filesystem;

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
  const bool side_ok = write_sidecar(path, c.side, err, ops_ != nullptr ? *ops_ : posix_file_ops());
  const int side_errno = errno;
  if (side_ok) {
    ++stats_.sidecars_written;
    std::error_code none;
    const auto side = fs::file_size(sidecar_path(path), none);
    if (!none) bytes += side;
  } else {
    // A full disk for the sidecar is a full disk: counted and paused like a failed WAV write.
    // The capture itself is whole and stays; its file name still says channel, time, trigger
    // index and reason.
    if (!degraded_) spdlog::error("recorder: capture sidecar: {}", err);
    count_error(side_errno, true);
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

void Recorder::capture_block(Channel& c, const outputs::FusedBlock& b, bool gap) {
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

}  // namespace vibfuse::recorder
