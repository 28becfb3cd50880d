#include <spdlog/spdlog.h>

#include "sink.hpp"
#include "vibfuse/can/plugin.hpp"
#include "vibfuse/can/settings.hpp"
#include "vibfuse/can/socket.hpp"

namespace vibfuse::can {
namespace {

/// The `socketcan` source instance. Thread-safety: SourcePlugin's (host thread only).
class SocketcanSource final : public acquisition::SourcePlugin {
 public:
  explicit SocketcanSource(SocketcanSettings s) : s_(std::move(s)) {
    layouts_ = to_layouts(s_.layouts, names_);
  }
  [[nodiscard]] std::vector<std::string> stream_names() const override { return names_; }

  void run(acquisition::SourceContext& ctx) override {
    FrameDecoder decoder(layouts_);
    ReaderConfig rc;
    rc.socket.interface = s_.interface;
    rc.socket.fd = decoder.any_fd();
    rc.socket.error_frames = s_.error_frames;
    rc.socket.receive_buffer_bytes = s_.receive_buffer_bytes;
    for (const auto& l : layouts_) rc.socket.ids.emplace_back(l.id, l.extended);
    for (auto* w : ctx.writers) rc.nominal_rate_hz.push_back(w ? w->binding().nominal_rate_hz : 0);
    rc.reconnect_min_s = s_.reconnect_min_s;
    rc.reconnect_max_s = s_.reconnect_max_s;
    rc.flush_period_s = s_.flush_period_s;
    rc.rate_check_period_s = s_.rate_check_period_s;
    rc.behind_tolerance = s_.behind_tolerance;
    rc.reopen_on_bus_off = s_.reopen_on_bus_off;

    ReaderCounters rcount;
    acquisition::SourceMetrics local_metrics;  // without a host (tests) the series go nowhere
    CanMetrics cm(ctx.metrics != nullptr ? *ctx.metrics : local_metrics,
                  {{"interface", s_.interface}}, rcount.errors, decoder.counters());
    cm.link("vibfuse_source_can_kernel_drops_total",
            "Frames the socket's receive queue dropped (SO_RXQ_OVFL).", rcount.kernel_drops);
    cm.link("vibfuse_source_can_truncated_reads_total", "Socket reads that were not one frame.",
            rcount.truncated);
    cm.link("vibfuse_source_can_read_errors_total", "Socket read failures (ENETDOWN, ...).",
            rcount.read_errors);
    cm.link("vibfuse_source_can_open_failures_total",
            "Failed socket opens (interface missing or down, ...).", rcount.open_failures);
    acquisition::MetricCell& state = cm.connection_state();
    acquisition::MetricCell& iface =
        cm.gauge("vibfuse_source_can_interface_up", "1 while the CAN interface is up and running.");
    acquisition::MetricCell& bus = cm.state_set(
        "vibfuse_source_can_bus_state",
        "Controller fault-confinement state reported by error frames; the current state reads 1.",
        {"error_active", "error_warning", "error_passive", "bus_off"});
    const acquisition::BehindSeries behind = cm.behind();
    cm.mirror(rcount.behind_events, behind.windows);  // the reader counts the windows itself
    acquisition::SourceCounters* sc = ctx.counters;
    WriterSink sink(ctx, [&] {
      // Every flush period, and right after each failed open: the metrics follow the reader.
      acquisition::set_state(state, rcount.connected.load(std::memory_order_relaxed) != 0
                                        ? acquisition::ConnectionState::connected
                                        : acquisition::ConnectionState::disconnected);
      iface.set(rcount.interface_up.load(std::memory_order_relaxed));
      bus.set(rcount.bus_state.load(std::memory_order_relaxed));
      behind.flag.set(rcount.behind.load(std::memory_order_relaxed));
      cm.sync();
      if (sc == nullptr) return;
      const auto& d = decoder.counters();
      sc->connected.store(rcount.connected.load(std::memory_order_relaxed));
      sc->reconnects.store(load(rcount.reconnects), std::memory_order_relaxed);
      sc->errors.store(load(d.error_frames) + load(rcount.read_errors) + load(rcount.open_failures),
                       std::memory_order_relaxed);
      sc->bad_input.store(load(d.unknown_id) + load(d.wrong_length) + load(d.fd_mismatch) +
                              load(d.duplicate) + load(d.backward) + load(d.pulse_reverse) +
                              load(d.bad_value) + load(rcount.truncated),
                          std::memory_order_relaxed);
      sc->gaps.store(load(d.lost_samples), std::memory_order_relaxed);
    });
    const std::string name = ctx.source_name;
    SocketCanReader reader(rc, decoder, sink, rcount,
                           [&name](std::string_view m) { spdlog::warn("[{}] {}", name, m); });
    reader.run(ctx.stop);
    sink.flush();  // the final state (disconnected) and counts
    const auto& e = rcount.errors;
    spdlog::info(
        "[{}] socketcan stopped: {} frames, {} rejected, {} lost samples, error frames: bus-off {} "
        "controller {} protocol {} no-ack {}, behind {} windows",
        name, load(rcount.frames), decoder.counters().rejected(),
        load(decoder.counters().lost_samples), load(e.bus_off), load(e.controller),
        load(e.protocol), load(e.no_ack), load(rcount.behind_events));
  }

 private:
  SocketcanSettings s_;
  std::vector<std::string> names_;
  std::vector<Layout> layouts_;
};

}  // namespace

const acquisition::SourceDescriptor& socketcan_source_descriptor() {
  static const acquisition::SourceDescriptor d{
      .type = "socketcan",
      .summary = "CAN / CAN FD frames from a SocketCAN interface (CAN_RAW), decoded by layouts",
      .settings_markdown = [] { return SocketcanSettings::schema().markdown(); },
      .create = [](const config::RawNode& settings,
                   const config::Context& ctx) -> std::unique_ptr<acquisition::SourcePlugin> {
        auto s = SocketcanSettings::schema().parse(settings.node, ctx);
        if (!s) return nullptr;
        return std::make_unique<SocketcanSource>(std::move(*s));
      }};
  return d;
}

}  // namespace vibfuse::can
