#include <spdlog/spdlog.h>

#include "sink.hpp"
#include "vibfuse/can/plugin.hpp"
#include "vibfuse/can/replay.hpp"
#include "vibfuse/can/settings.hpp"

namespace vibfuse::can {
namespace {

/// The `candump` replay source instance. Thread-safety: SourcePlugin's (host thread only).
class CandumpSource final : public acquisition::SourcePlugin {
 public:
  explicit CandumpSource(CandumpSettings s) : s_(std::move(s)) {
    layouts_ = to_layouts(s_.layouts, names_);
  }
  [[nodiscard]] std::vector<std::string> stream_names() const override { return names_; }

  void run(acquisition::SourceContext& ctx) override {
    FrameDecoder decoder(layouts_);
    ReplayConfig rc;
    rc.file = s_.file;
    rc.speed = s_.speed;
    rc.loop = s_.loop;
    rc.interface = s_.interface;
    rc.flush_period_s = s_.flush_period_s;
    for (auto* w : ctx.writers) rc.nominal_rate_hz.push_back(w ? w->binding().nominal_rate_hz : 0);
    ReplayCounters rcount;
    acquisition::SourceMetrics local_metrics;  // without a host (tests) the series go nowhere
    CanMetrics cm(ctx.metrics != nullptr ? *ctx.metrics : local_metrics, {{"file", s_.file}},
                  rcount.errors, decoder.counters());
    cm.link("vibfuse_source_candump_lines_total", "Log lines read.", rcount.lines);
    cm.link("vibfuse_source_candump_malformed_lines_total",
            "Log lines skipped as truncated or malformed.", rcount.malformed);
    cm.link("vibfuse_source_candump_passes_total", "Completed passes over the log file.",
            rcount.passes);
    acquisition::MetricCell& state = cm.connection_state();
    acquisition::SourceCounters* sc = ctx.counters;
    WriterSink sink(ctx, [&] {
      // "connected" while frames are being replayed; the file ended or is missing otherwise.
      acquisition::set_state(state, rcount.active.load(std::memory_order_relaxed) != 0
                                        ? acquisition::ConnectionState::connected
                                        : acquisition::ConnectionState::disconnected);
      cm.sync();
      if (sc == nullptr) return;
      const auto& d = decoder.counters();
      sc->connected.store(rcount.active.load(std::memory_order_relaxed));
      sc->errors.store(load(d.error_frames), std::memory_order_relaxed);
      sc->bad_input.store(load(rcount.malformed) + load(d.unknown_id) + load(d.wrong_length) +
                              load(d.fd_mismatch) + load(d.duplicate) + load(d.backward) +
                              load(d.pulse_reverse) + load(d.bad_value),
                          std::memory_order_relaxed);
      sc->gaps.store(load(d.lost_samples), std::memory_order_relaxed);
    });
    const std::string name = ctx.source_name;
    CandumpReplay replay(rc, decoder, sink, rcount,
                         [&name](std::string_view m) { spdlog::info("[{}] {}", name, m); });
    replay.run(ctx.stop);
    sink.flush();
    spdlog::info("[{}] candump stopped: {} lines, {} malformed, {} frames decoded, {} rejected",
                 name, load(rcount.lines), load(rcount.malformed), load(rcount.frames),
                 decoder.counters().rejected());
  }

 private:
  CandumpSettings s_;
  std::vector<std::string> names_;
  std::vector<Layout> layouts_;
};

}  // namespace

const acquisition::SourceDescriptor& candump_source_descriptor() {
  static const acquisition::SourceDescriptor d{
      .type = "candump",
      .summary = "Replay of a `candump -l` log through the CAN frame decoder",
      .settings_markdown = [] { return CandumpSettings::schema().markdown(); },
      .create = [](const config::RawNode& settings,
                   const config::Context& ctx) -> std::unique_ptr<acquisition::SourcePlugin> {
        auto s = CandumpSettings::schema().parse(settings.node, ctx);
        if (!s) return nullptr;
        return std::make_unique<CandumpSource>(std::move(*s));
      }};
  return d;
}

}  // namespace vibfuse::can
