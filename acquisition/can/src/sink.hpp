#pragma once
// Adapts the CAN receive loops' SampleSink to the host's StreamWriters, mirrors the CAN counters
// into the generic SourceCounters each flush period (the host exports those), and declares the
// CAN plugins' own labelled series (CanMetrics).

#include <functional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "vibfuse/acquisition/source.hpp"
#include "vibfuse/can/decoder.hpp"
#include "vibfuse/can/socket.hpp"

namespace vibfuse::can {

/// SampleSink writing into the plugin context's writers. Thread-safety: plugin thread only.
class WriterSink final : public SampleSink {
 public:
  WriterSink(acquisition::SourceContext& ctx, std::function<void()> mirror)
      : ctx_(ctx), mirror_(std::move(mirror)) {}
  void samples(std::uint32_t stream, std::int64_t first_index, std::span<const double> v,
               std::int64_t mono_time_ns, std::uint32_t flags) override {
    if (stream < ctx_.writers.size() && ctx_.writers[stream] != nullptr) {
      ctx_.writers[stream]->write(first_index, v, mono_time_ns, flags);
    }
  }
  void flush() override {
    for (auto* w : ctx_.writers) {
      if (w != nullptr) w->flush();
    }
    if (mirror_) mirror_();
  }

 private:
  acquisition::SourceContext& ctx_;
  std::function<void()> mirror_;
};

inline std::uint64_t load(const std::atomic<std::uint64_t>& a) {
  return a.load(std::memory_order_relaxed);
}

/// The series both CAN plugins declare in the host's table (docs/can.md, "Metrics"): error frames
/// by class, rejected frames by reason, decoded and lost frames; `labels` name the input
/// (interface or file). sync() carries the instance's counters into the persistent cells.
/// Thread-safety: plugin thread only (the cells are read by the exporter, lock-free).
class CanMetrics {
 public:
  CanMetrics(acquisition::SourceMetrics& t, const acquisition::MetricLabels& labels,
             const ErrorClassCounters& e, const DecoderCounters& d)
      : table_(t), labels_(labels) {
    const char* ef = "vibfuse_source_can_error_frames_total";
    const char* ef_help = "CAN error frames, by error class (one frame may carry several).";
    const std::pair<const char*, const std::atomic<std::uint64_t>*> classes[] = {
        {"tx_timeout", &e.tx_timeout},
        {"lost_arbitration", &e.lost_arbitration},
        {"controller", &e.controller},
        {"protocol", &e.protocol},
        {"transceiver", &e.transceiver},
        {"no_ack", &e.no_ack},
        {"bus_off", &e.bus_off},
        {"bus_error", &e.bus_error},
        {"restarted", &e.restarted},
        {"rx_overflow", &e.rx_overflow},
        {"error_warning", &e.error_warning},
        {"error_passive", &e.error_passive}};
    for (const auto& [cls, a] : classes) link(ef, ef_help, *a, {"class", cls});
    const char* rf = "vibfuse_source_can_rejected_frames_total";
    const char* rf_help = "Frames skipped without decoding, by reason.";
    const std::pair<const char*, const std::atomic<std::uint64_t>*> reasons[] = {
        {"unknown_id", &d.unknown_id},   {"wrong_length", &d.wrong_length},
        {"fd_mismatch", &d.fd_mismatch}, {"remote", &d.remote},
        {"duplicate", &d.duplicate},     {"backward", &d.backward},
        {"bad_value", &d.bad_value},     {"reverse", &d.pulse_reverse}};
    for (const auto& [why, a] : reasons) link(rf, rf_help, *a, {"reason", why});
    link("vibfuse_source_can_decoded_frames_total", "Frames decoded into samples.", d.ok);
    link("vibfuse_source_can_lost_frames_total",
         "Frames missing according to the senders' sequence counters.", d.lost_frames);
    link("vibfuse_source_can_resyncs_total", "Sender counter restarts accepted (resynchronised).",
         d.resyncs);
    link("vibfuse_source_can_pulse_repeats_total",
         "Pulse-counter frames with the counter unchanged (no new pulse).", d.pulse_repeats);
    link("vibfuse_source_can_pulse_wraps_total", "Pulse-counter wraps at 2^pulse_counter_bits.",
         d.pulse_wraps);
  }
  /// Declares one more counter with the input labels (plus `extra` when given).
  void link(const char* name, const char* help, const std::atomic<std::uint64_t>& from,
            std::pair<std::string, std::string> extra = {}) {
    acquisition::MetricLabels l = labels_;
    if (!extra.first.empty()) l.push_back(std::move(extra));
    mirror_.link(from, table_.counter(name, help, std::move(l)));
  }
  /// A gauge or state set with the input labels.
  acquisition::MetricCell& gauge(const char* name, const char* help) {
    return table_.gauge(name, help, labels_);
  }
  acquisition::MetricCell& state_set(const char* name, const char* help,
                                     std::vector<std::string> states) {
    return table_.state_set(name, help, labels_, std::move(states));
  }
  acquisition::MetricCell& connection_state() {
    return acquisition::declare_connection_state(table_, labels_);
  }
  acquisition::BehindSeries behind() { return acquisition::declare_behind(table_, labels_); }
  /// Mirrors `from` into a cell declared elsewhere (e.g. BehindSeries::windows).
  void mirror(const std::atomic<std::uint64_t>& from, acquisition::MetricCell& to) {
    mirror_.link(from, to);
  }
  void sync() { mirror_.sync(); }

 private:
  acquisition::SourceMetrics& table_;
  acquisition::MetricLabels labels_;
  acquisition::CounterMirror mirror_;
};

}  // namespace vibfuse::can
