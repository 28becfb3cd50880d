#pragma once
// The daemon's binding of its pipeline's declared series to the metrics registry: every channel
// (and its tacho), stream queue, source host (and its plugin) and publisher host declares its
// series in a metrics::SeriesTable (declare_series next to each component), and one SeriesExporter
// exports them (docs/metrics.md, "How a component declares its series"). Kept here is only what is
// not a per-object atomic: the fusion loop's histogram, delay and heartbeat (one engine at a time,
// with the heartbeat kept monotonic across engines), reload results and build info. The tacho
// series are declared in tacho_metrics.hpp. Private to daemon/src.

#include <prometheus/counter.h>
#include <prometheus/family.h>
#include <prometheus/gauge.h>
#include <prometheus/histogram.h>
#include <prometheus/registry.h>

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "publisher_host.hpp"
#include "tacho_metrics.hpp"
#include "vibfuse/acquisition/host.hpp"
#include "vibfuse/daemon/config.hpp"
#include "vibfuse/daemon/engine.hpp"
#include "vibfuse/metrics/counters.hpp"
#include "vibfuse/metrics/series.hpp"
#include "vibfuse/metrics/series_exporter.hpp"

namespace vibfuse::daemon {

using Labels = std::map<std::string, std::string>;

/// Exports the pipeline's declared series and the engine-wide metrics (called from housekeeping).
/// Thread-safety: controlling thread only; prometheus-cpp handles concurrent scrapes.
class MetricsBridge {
 public:
  explicit MetricsBridge(prometheus::Registry& r)
      : reg_(r),
        loop_time_(prometheus::BuildHistogram()
                       .Name("vibfuse_fusion_block_duration_seconds")
                       .Help("Time the fusion thread spends on one high-rate block.")
                       .Register(reg_)),
        delay_(gauge("vibfuse_fusion_delay_seconds",
                     "Acquisition to fused delay of the newest block (from its last sample).")),
        loops_(counter("vibfuse_fusion_loops_total", "Passes of the fusion loop (heartbeat).")),
        reloads_(counter("vibfuse_config_reloads_total", "Configuration reloads, by result.")),
        build_info_(gauge("vibfuse_build_info", "Build information; the value is always 1.")) {
    gauge("vibfuse_shaft_speed_hz", kShaftSpeedHelp);  // first, so its help is the tacho's
    build_info_.Add({{"version", version()}}).Set(1);
    hist_ = &loop_time_.Add(
        {}, prometheus::Histogram::BucketBoundaries(EngineStatus::kBucketBounds.begin(),
                                                    EngineStatus::kBucketBounds.end()));
    reloads_.Add({{"result", "ok"}});
    reloads_.Add({{"result", "error"}});
  }

  void reload_result(bool ok) { reloads_.Add({{"result", ok ? "ok" : "error"}}).Increment(); }

  /// Rebinds the per-object metrics to a new pipeline.
  void bind(const DaemonConfig& cfg, const Engine& engine,
            const std::vector<std::unique_ptr<acquisition::SourceHost>>& sources,
            const std::vector<std::unique_ptr<PublisherHost>>& pubs,
            const std::vector<std::unique_ptr<acquisition::StreamQueue>>& queues) {
    series_.clear();  // before the tables (and the objects they read) go away
    tables_.clear();
    statuses_.clear();
    tacho_streams_.clear();
    for (const auto& ec : engine.channels()) {
      Labels l = ec.info.labels;
      l["channel"] = ec.info.name;
      statuses_.push_back(ec.status);  // the engine may go before the next bind
      declare(kChannelSeries, l, [&](metrics::SeriesTable& t) { declare_series(t, *ec.status); });
      if (ec.tacho) bind_tacho(*ec.tacho, l);
    }
    for (std::size_t i = 0; i < cfg.streams.size() && i < queues.size(); ++i) {
      declare(acquisition::kStreamQueueSeries, {{"stream", cfg.streams[i].name}},
              [&](metrics::SeriesTable& t) { acquisition::declare_series(t, *queues[i]); });
    }
    for (const auto& s : sources) {
      const Labels l{{"source", s->name()}};
      declare(acquisition::kSourceHostSeries, l,
              [&](metrics::SeriesTable& t) { acquisition::declare_series(t, *s); });
      series_.bind(s->metrics(), l);  // the plugin's own series (docs/metrics.md)
    }
    for (const auto& p : pubs) {
      declare(kPublisherHostSeries, {{"publisher", p->name()}, {"type", p->type()}},
              [&](metrics::SeriesTable& t) { declare_series(t, *p); });
    }
  }

  void update(const Engine& engine) {
    series_.update();
    // Histogram: feed the bucket increments since the last update.
    const EngineStatus& es = engine.status();
    std::vector<double> inc(EngineStatus::kBucketBounds.size() + 1);
    bool any = false;
    for (std::size_t i = 0; i < inc.size(); ++i) {
      const std::uint64_t v = es.buckets[i].load();
      if (i >= last_buckets_.size()) last_buckets_.resize(inc.size(), 0);
      inc[i] = static_cast<double>(v >= last_buckets_[i] ? v - last_buckets_[i] : v);
      any = any || inc[i] > 0;
      last_buckets_[i] = v;
    }
    const double sum = es.time_sum_s.load();
    if (any) hist_->ObserveMultiple(inc, std::max(0.0, sum - last_sum_));
    last_sum_ = sum;
    delay_.Add({}).Set(es.last_delay_s.load());
    metrics::sync_counter(loops_.Add({}), static_cast<double>(es.heartbeat.load()) + loops_base_);
  }

  /// A new engine restarts its own counters from zero; keep the exported ones monotonic.
  void new_engine() {
    last_buckets_.assign(last_buckets_.size(), 0);
    last_sum_ = 0.0;
    loops_base_ = loops_.Add({}).Value();
  }

 private:
  /// A table of `capacity` series filled by `fill` (a component's declare_series), exported
  /// with `labels`.
  template <class Fill>
  void declare(std::size_t capacity, const Labels& labels, Fill fill) {
    auto t = std::make_unique<metrics::SeriesTable>(capacity);
    fill(*t);
    series_.bind(*t, labels);
    tables_.push_back(std::move(t));
  }
  /// A channel's tacho series, and its pulse stream's once however many channels share it.
  void bind_tacho(const TachoLink& link, const Labels& channel_labels) {
    const std::shared_ptr<TachoStatus>& st = link.status();
    declare(kTachoChannelSeries, channel_labels,
            [&](metrics::SeriesTable& t) { declare_channel_series(t, st); });
    for (const auto& s : tacho_streams_) {
      if (s == st) return;
    }
    tacho_streams_.push_back(st);
    declare(kTachoStreamSeries, {{"stream", link.stream()}},
            [&](metrics::SeriesTable& t) { declare_stream_series(t, *st); });
  }
  prometheus::Family<prometheus::Gauge>& gauge(const char* name, const char* help) {
    return prometheus::BuildGauge().Name(name).Help(help).Register(reg_);
  }
  prometheus::Family<prometheus::Counter>& counter(const char* name, const char* help) {
    // prometheus-cpp appends nothing: the name is exported as given.
    return prometheus::BuildCounter().Name(name).Help(help).Register(reg_);
  }

  prometheus::Registry& reg_;
  prometheus::Family<prometheus::Histogram>& loop_time_;
  prometheus::Family<prometheus::Gauge>& delay_;
  prometheus::Family<prometheus::Counter>& loops_;
  prometheus::Family<prometheus::Counter>& reloads_;
  prometheus::Family<prometheus::Gauge>& build_info_;
  prometheus::Histogram* hist_ = nullptr;
  std::vector<std::uint64_t> last_buckets_;
  double last_sum_ = 0.0;
  double loops_base_ = 0.0;
  std::vector<std::shared_ptr<ChannelStatus>> statuses_;     ///< what the channel tables read
  std::vector<std::shared_ptr<TachoStatus>> tacho_streams_;  ///< what the stream tables read
  std::vector<std::unique_ptr<metrics::SeriesTable>> tables_;
  metrics::SeriesExporter series_{reg_};  ///< last member: cleared before the tables go
};

}  // namespace vibfuse::daemon
