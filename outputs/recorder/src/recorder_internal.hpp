#pragma once
// Shared by the recorder's source files (recorder.cpp, continuous.cpp, event_capture.cpp,
// storage.cpp, publisher.cpp): its per-channel state, its Prometheus families, the clocks and the
// file-name time stamp. Not installed.
#include <prometheus/counter.h>
#include <prometheus/family.h>
#include <prometheus/gauge.h>
#include <prometheus/registry.h>

#include <algorithm>
#include <cstdint>
#include <ctime>
#include <map>
#include <string>

#include "vibfuse/recorder/recorder.hpp"

namespace vibfuse::recorder {

inline std::int64_t clock_ns(clockid_t id) {
  timespec ts{};
  clock_gettime(id, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

/// UTC time as 20261214T153000.123Z (sortable, no characters special to shells), for file names.
std::string utc_stamp(std::int64_t realtime_ns);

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

/// The `reason` label values of vibfuse_recorder_write_errors_total.
inline constexpr const char* kErrorReasons[] = {"no_space",       "quota",      "io",
                                                "file_too_large", "permission", "other"};
/// The `reason` label of a failed file operation's errno.
const char* error_reason(int err);

/// Prometheus families of the recorder.
struct Recorder::Metrics {
  prometheus::Counter* samples;
  prometheus::Counter* opened;
  prometheus::Counter* deleted;
  prometheus::Counter* repaired;
  prometheus::Counter* invalid;
  prometheus::Counter* events;
  prometheus::Counter* trig_accepted;
  prometheus::Counter* trig_absorbed;
  prometheus::Counter* trig_ignored;
  prometheus::Counter* trig_lost;
  prometheus::Counter* trig_failed;
  std::map<std::string, prometheus::Counter*> errors;  // by reason, all created up front
  prometheus::Counter* lost;
  prometheus::Gauge* bytes;
  prometheus::Gauge* event_bytes;
  prometheus::Gauge* degraded;
  explicit Metrics(prometheus::Registry& r) {
    samples = &prometheus::BuildCounter()
                   .Name("vibfuse_recorder_samples_total")
                   .Help("Samples written to continuous recordings")
                   .Register(r)
                   .Add({});
    auto& files = prometheus::BuildCounter()
                      .Name("vibfuse_recorder_files_total")
                      .Help("Recorder files by what happened to them")
                      .Register(r);
    opened = &files.Add({{"action", "opened"}});
    deleted = &files.Add({{"action", "deleted"}});
    repaired = &files.Add({{"action", "repaired"}});
    invalid = &files.Add({{"action", "invalid"}});
    events = &prometheus::BuildCounter()
                  .Name("vibfuse_recorder_events_total")
                  .Help("Event captures started")
                  .Register(r)
                  .Add({});
    auto& trig =
        prometheus::BuildCounter()
            .Name("vibfuse_recorder_triggers_total")
            .Help("Trigger events (alarm rises, manual) taken from the event bus, by outcome")
            .Register(r);
    trig_accepted = &trig.Add({{"outcome", "accepted"}});
    trig_absorbed = &trig.Add({{"outcome", "absorbed"}});
    trig_ignored = &trig.Add({{"outcome", "ignored"}});
    trig_lost = &trig.Add({{"outcome", "lost"}});
    trig_failed = &trig.Add({{"outcome", "failed"}});
    auto& err = prometheus::BuildCounter()
                    .Name("vibfuse_recorder_write_errors_total")
                    .Help("Failed file operations by reason (no_space, quota, io, ...)")
                    .Register(r);
    for (const char* why : kErrorReasons) errors[why] = &err.Add({{"reason", why}});
    lost = &prometheus::BuildCounter()
                .Name("vibfuse_recorder_lost_samples_total")
                .Help("Samples not recorded because of write errors")
                .Register(r)
                .Add({});
    bytes = &prometheus::BuildGauge()
                 .Name("vibfuse_recorder_bytes")
                 .Help("Bytes of continuous recordings on disk")
                 .Register(r)
                 .Add({});
    event_bytes = &prometheus::BuildGauge()
                       .Name("vibfuse_recorder_event_bytes")
                       .Help("Bytes of event captures (WAV and sidecar) on disk")
                       .Register(r)
                       .Add({});
    degraded = &prometheus::BuildGauge()
                    .Name("vibfuse_recorder_degraded")
                    .Help("1 while writes fail (disk full, ...) and recording waits to retry")
                    .Register(r)
                    .Add({});
  }
};

}  // namespace vibfuse::recorder
