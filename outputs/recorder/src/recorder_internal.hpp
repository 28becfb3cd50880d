#pragma once
// Shared by the recorder's source files (recorder.cpp, storage.cpp): its Prometheus families and
// the steady clock. Not installed.
#include <prometheus/counter.h>
#include <prometheus/family.h>
#include <prometheus/gauge.h>
#include <prometheus/registry.h>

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
