#pragma once
// The daemon's one table from pipeline atomics (engine, channel, stream, source and publisher
// counters) to Prometheus families. Private to daemon/src.

#include <prometheus/counter.h>
#include <prometheus/family.h>
#include <prometheus/gauge.h>
#include <prometheus/histogram.h>
#include <prometheus/registry.h>

#include <functional>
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
#include "vibfuse/metrics/source_metrics.hpp"

namespace vibfuse::daemon {

using Labels = std::map<std::string, std::string>;

/// Turns the pipeline's atomics into Prometheus metrics (called from housekeeping).
/// Thread-safety: controlling thread only; prometheus-cpp handles concurrent scrapes.
class MetricsBridge {
 public:
  explicit MetricsBridge(prometheus::Registry& r)
      : reg_(r),
        drift_(gauge("vibfuse_channel_drift_meters_per_second_squared",
                     "Stage-1 drift estimate of the high-rate sensor.")),
        drift_rate_(gauge("vibfuse_channel_drift_rate_meters_per_second_cubed",
                          "Time derivative of the drift estimate.")),
        innovation_(gauge("vibfuse_channel_innovation_rms_meters_per_second_squared",
                          "RMS of the stage-1 innovations (exponential window).")),
        noise_(gauge("vibfuse_channel_sensor_noise_density",
                     "White-noise density of each sensor estimated by the joint fusion from its "
                     "innovations over fusion.noise_window_s, (m/s^2)/sqrt(Hz), one-sided; NaN "
                     "until the first window.")),
        rms_(gauge("vibfuse_channel_fused_rms_meters_per_second_squared",
                   "RMS of the fused signal over the last metrics window.")),
        peak_(gauge("vibfuse_channel_fused_peak_meters_per_second_squared",
                    "Largest absolute fused value over the last metrics window.")),
        degraded_(gauge("vibfuse_channel_degraded",
                        "1 while the low-rate stream is missing and the last drift model is "
                        "used.")),
        samples_in_(counter("vibfuse_channel_samples_in_total",
                            "Samples received by the channel, by stream role.")),
        fused_(counter("vibfuse_channel_samples_fused_total", "Fused samples output.")),
        dropped_(counter("vibfuse_channel_samples_dropped_total",
                         "Samples lost by the channel, by reason.")),
        gaps_(
            counter("vibfuse_channel_gaps_total", "Jumps in the sample indices, by stream role.")),
        gap_samples_(counter("vibfuse_channel_gap_samples_total",
                             "Samples missing in those jumps, by stream role.")),
        low_updates_(counter("vibfuse_channel_low_updates_total",
                             "Stage-1 updates applied (paired low-rate samples).")),
        degraded_events_(
            counter("vibfuse_channel_degraded_events_total", "Transitions into degraded mode.")),
        fill_(gauge("vibfuse_stream_queue_fill_ratio",
                    "Fill of the stream's ring to the fusion thread (0..1).")),
        overflows_(counter("vibfuse_stream_queue_overflows_total",
                           "Blocks dropped because the stream's ring was full.")),
        stream_dropped_(counter("vibfuse_stream_dropped_samples_total",
                                "Samples dropped before the fusion thread (ring full or no "
                                "free block).")),
        src_restarts_(
            counter("vibfuse_source_restarts_total", "Source plugin restarts after a failure.")),
        src_errors_(counter("vibfuse_source_errors_total", "Recoverable source errors.")),
        src_bad_(counter("vibfuse_source_bad_input_total", "Malformed input skipped.")),
        src_connected_(gauge("vibfuse_source_connected", "1 while the device is connected.")),
        pub_blocks_(counter("vibfuse_publisher_blocks_total", "Fused blocks handed over.")),
        pub_dropped_(counter("vibfuse_publisher_dropped_blocks_total",
                             "Fused blocks dropped because the publisher's ring was full (or, "
                             "for a header-only ring, the shared history no longer held their "
                             "samples).")),
        pub_restarts_(counter("vibfuse_publisher_restarts_total", "Publisher restarts.")),
        pub_errors_(counter("vibfuse_publisher_errors_total", "Recoverable publisher errors.")),
        pub_fill_(
            gauge("vibfuse_publisher_queue_fill_ratio", "Fill of the publisher's ring (0..1).")),
        loop_time_(prometheus::BuildHistogram()
                       .Name("vibfuse_fusion_block_duration_seconds")
                       .Help("Time the fusion thread spends on one high-rate block.")
                       .Register(reg_)),
        delay_(gauge("vibfuse_fusion_delay_seconds",
                     "Acquisition to fused delay of the newest block (from its last sample).")),
        loops_(counter("vibfuse_fusion_loops_total", "Passes of the fusion loop (heartbeat).")),
        reloads_(counter("vibfuse_config_reloads_total", "Configuration reloads, by result.")),
        build_info_(gauge("vibfuse_build_info", "Build information; the value is always 1.")) {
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
    for (auto& f : removers_) f();
    removers_.clear();
    plugin_series_.clear();
    channels_.clear();
    tacho_.clear();
    streams_.clear();
    sources_.clear();
    pubs_.clear();
    for (std::size_t i = 0; i < engine.channels().size(); ++i) {
      const auto& ec = engine.channels()[i];
      Labels l = ec.info.labels;
      l["channel"] = ec.info.name;
      auto with = [&](const char* k, const char* v) {
        Labels x = l;
        x[k] = v;
        return x;
      };
      ChannelMetrics m;
      m.status = ec.status;
      m.drift = &add(drift_, l);
      m.drift_rate = &add(drift_rate_, l);
      m.innovation = &add(innovation_, l);
      m.noise_piezo = &add(noise_, with("sensor", "piezo"));
      m.noise_quartz = &add(noise_, with("sensor", "quartz"));
      m.rms = &add(rms_, l);
      m.peak = &add(peak_, l);
      m.degraded = &add(degraded_, l);
      m.in_high = &add(samples_in_, with("stream", "high"));
      m.in_low = &add(samples_in_, with("stream", "low"));
      m.fused = &add(fused_, l);
      m.drop_overlap = &add(dropped_, with("reason", "overlap"));
      m.drop_rejected = &add(dropped_, with("reason", "non_finite"));
      m.drop_unpaired = &add(dropped_, with("reason", "unpaired_low"));
      m.drop_lag_gap = &add(dropped_, with("reason", "lag_gap"));
      m.gaps_high = &add(gaps_, with("stream", "high"));
      m.gaps_low = &add(gaps_, with("stream", "low"));
      m.gap_samples_high = &add(gap_samples_, with("stream", "high"));
      m.gap_samples_low = &add(gap_samples_, with("stream", "low"));
      m.low_updates = &add(low_updates_, l);
      m.degraded_events = &add(degraded_events_, l);
      channels_.push_back(m);
      if (ec.tacho) tacho_.bind(*ec.tacho, l);
    }
    for (std::size_t i = 0; i < cfg.streams.size() && i < queues.size(); ++i) {
      const Labels l{{"stream", cfg.streams[i].name}};
      streams_.push_back(
          {queues[i].get(), &add(fill_, l), &add(overflows_, l), &add(stream_dropped_, l)});
    }
    for (const auto& s : sources) {
      const Labels l{{"source", s->name()}};
      sources_.push_back({s.get(), &add(src_restarts_, l), &add(src_errors_, l), &add(src_bad_, l),
                          &add(src_connected_, l)});
      plugin_series_.bind(s->name(), s->metrics());
    }
    for (const auto& p : pubs) {
      const Labels l{{"publisher", p->name()}, {"type", p->type()}};
      pubs_.push_back({p.get(), &add(pub_blocks_, l), &add(pub_dropped_, l), &add(pub_restarts_, l),
                       &add(pub_errors_, l), &add(pub_fill_, l)});
    }
  }

  void update(const Engine& engine) {
    using metrics::sync_counter;
    auto d = [](const std::atomic<std::uint64_t>& a) { return static_cast<double>(a.load()); };
    tacho_.update();
    for (auto& m : channels_) {
      const ChannelStatus& s = *m.status;
      m.drift->Set(s.drift.load());
      m.drift_rate->Set(s.drift_rate.load());
      m.innovation->Set(s.innovation_rms.load());
      m.noise_piezo->Set(s.noise_piezo.load());
      m.noise_quartz->Set(s.noise_quartz.load());
      m.rms->Set(s.fused_rms.load());
      m.peak->Set(s.fused_peak.load());
      m.degraded->Set(s.degraded.load());
      sync_counter(*m.in_high, d(s.high_in));
      sync_counter(*m.in_low, d(s.low_in));
      sync_counter(*m.fused, d(s.fused));
      sync_counter(*m.drop_overlap, d(s.overlap));
      sync_counter(*m.drop_rejected, d(s.rejected));
      sync_counter(*m.drop_unpaired, d(s.unpaired));
      sync_counter(*m.drop_lag_gap, d(s.lag_lost));
      sync_counter(*m.gaps_high, d(s.high_gaps));
      sync_counter(*m.gaps_low, d(s.low_gaps));
      sync_counter(*m.gap_samples_high, d(s.high_gap_samples));
      sync_counter(*m.gap_samples_low, d(s.low_gap_samples));
      sync_counter(*m.low_updates, d(s.low_updates));
      sync_counter(*m.degraded_events, d(s.degraded_events));
    }
    for (auto& m : streams_) {
      const auto& c = m.queue->counters();
      m.fill->Set(static_cast<double>(m.queue->fill()) /
                  static_cast<double>(std::max<std::size_t>(1, m.queue->capacity())));
      sync_counter(*m.overflows, d(c.dropped_full));
      sync_counter(*m.dropped, d(c.dropped_samples));
    }
    for (auto& m : sources_) {
      sync_counter(*m.restarts, static_cast<double>(m.host->restarts()));
      sync_counter(*m.errors, d(m.host->counters().errors));
      sync_counter(*m.bad, d(m.host->counters().bad_input));
      m.connected->Set(m.host->counters().connected.load());
    }
    plugin_series_.update();  // the plugins' own labelled series (docs/metrics.md)
    for (auto& m : pubs_) {
      sync_counter(*m.blocks, static_cast<double>(m.host->ring().pushed()));
      sync_counter(*m.dropped, static_cast<double>(m.host->ring().dropped()));
      sync_counter(*m.restarts, d(m.host->supervisor().restarts));
      sync_counter(*m.errors, static_cast<double>(m.host->errors()));
      m.fill->Set(static_cast<double>(m.host->ring().fill()));
    }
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
    sync_counter(loops_.Add({}), static_cast<double>(es.heartbeat.load()) + loops_base_);
  }

  /// A new engine restarts its own counters from zero; keep the exported ones monotonic.
  void new_engine() {
    last_buckets_.assign(last_buckets_.size(), 0);
    last_sum_ = 0.0;
    loops_base_ = loops_.Add({}).Value();
  }

 private:
  struct ChannelMetrics {
    std::shared_ptr<ChannelStatus> status;
    prometheus::Gauge *drift, *drift_rate, *innovation, *noise_piezo, *noise_quartz, *rms, *peak,
        *degraded;
    prometheus::Counter *in_high, *in_low, *fused, *drop_overlap, *drop_rejected, *drop_unpaired,
        *drop_lag_gap, *gaps_high, *gaps_low, *gap_samples_high, *gap_samples_low, *low_updates,
        *degraded_events;
  };
  struct StreamMetrics {
    const acquisition::StreamQueue* queue;
    prometheus::Gauge* fill;
    prometheus::Counter *overflows, *dropped;
  };
  struct SourceMetrics {
    const acquisition::SourceHost* host;
    prometheus::Counter *restarts, *errors, *bad;
    prometheus::Gauge* connected;
  };
  struct PubMetrics {
    const PublisherHost* host;
    prometheus::Counter *blocks, *dropped, *restarts, *errors;
    prometheus::Gauge* fill;
  };

  prometheus::Family<prometheus::Gauge>& gauge(const char* name, const char* help) {
    return prometheus::BuildGauge().Name(name).Help(help).Register(reg_);
  }
  prometheus::Family<prometheus::Counter>& counter(const char* name, const char* help) {
    // prometheus-cpp appends nothing: the name is exported as given.
    return prometheus::BuildCounter().Name(name).Help(help).Register(reg_);
  }
  template <class M>
  M& add(prometheus::Family<M>& f, const Labels& l) {
    M& m = f.Add(l);
    // Counters of objects that survive a reload keep their value: only remove what the next
    // bind does not re-add. Removing and re-adding would restart them at zero, which sync
    // then repairs in one step, so removal of everything is simple and safe.
    removers_.push_back([&f, &m]() { f.Remove(&m); });
    return m;
  }

  prometheus::Registry& reg_;
  prometheus::Family<prometheus::Gauge>&drift_, &drift_rate_, &innovation_, &noise_, &rms_, &peak_,
      &degraded_;
  prometheus::Family<prometheus::Counter>&samples_in_, &fused_, &dropped_, &gaps_, &gap_samples_,
      &low_updates_, &degraded_events_;
  prometheus::Family<prometheus::Gauge>& fill_;
  prometheus::Family<prometheus::Counter>&overflows_, &stream_dropped_;
  prometheus::Family<prometheus::Counter>&src_restarts_, &src_errors_, &src_bad_;
  prometheus::Family<prometheus::Gauge>& src_connected_;
  prometheus::Family<prometheus::Counter>&pub_blocks_, &pub_dropped_, &pub_restarts_, &pub_errors_;
  prometheus::Family<prometheus::Gauge>& pub_fill_;
  prometheus::Family<prometheus::Histogram>& loop_time_;
  prometheus::Family<prometheus::Gauge>& delay_;
  prometheus::Family<prometheus::Counter>& loops_;
  prometheus::Family<prometheus::Counter>& reloads_;
  prometheus::Family<prometheus::Gauge>& build_info_;
  TachoMetrics tacho_{reg_};
  prometheus::Histogram* hist_ = nullptr;
  std::vector<std::uint64_t> last_buckets_;
  double last_sum_ = 0.0;
  double loops_base_ = 0.0;
  std::vector<std::function<void()>> removers_;
  std::vector<ChannelMetrics> channels_;
  std::vector<StreamMetrics> streams_;
  std::vector<SourceMetrics> sources_;
  std::vector<PubMetrics> pubs_;
  metrics::SourceMetricsExporter plugin_series_{reg_};
};

}  // namespace vibfuse::daemon
