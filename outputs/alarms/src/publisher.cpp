// The monitoring publisher's thread loop: setup of every channel's monitor and series, blocks in,
// transitions out (log, bus, webhook), operator commands in. Over 400 lines because it is the
// one place that wires all of them; the parts with their own state live elsewhere
// (states_support.cpp: states and baselines; monitor*.cpp: judging; webhook.cpp: delivery).
#include "vibfuse/alarms/publisher.hpp"

#include <prometheus/counter.h>
#include <prometheus/family.h>
#include <prometheus/gauge.h>
#include <prometheus/labels.h>
#include <prometheus/registry.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <map>
#include <memory>
#include <optional>
#include <string_view>
#include <thread>

#include "vibfuse/alarms/indicator_families.hpp"
#include "vibfuse/alarms/monitor.hpp"
#include "vibfuse/alarms/settings.hpp"
#include "vibfuse/alarms/states_support.hpp"
#include "vibfuse/alarms/webhook.hpp"

namespace vibfuse::alarms {

namespace {

using Clock = std::chrono::steady_clock;
// Rate at which settings are checked at configuration time (channel rates are only known when the
// publisher runs): high enough that no valid band exceeds its Nyquist frequency.
constexpr double kProbeRateHz = 204800.0;
using SysClock = std::chrono::system_clock;

// Label names this publisher sets itself. One set for every series, so a static label of one of
// these names yields everywhere (and every series of a channel carries the same static labels,
// which PromQL joins between them rely on).
constexpr std::array<std::string_view, 7> kOwnLabels = {"channel", "indicator", "alarm", "level",
                                                        "state",   "band",      "defect"};

bool valid_label_name(std::string_view n) {
  if (n.empty() || n.starts_with("__")) return false;
  for (std::size_t i = 0; i < n.size(); ++i) {
    const char c = n[i];
    const bool alpha = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_';
    if (!alpha && (i == 0 || c < '0' || c > '9')) return false;
  }
  return true;
}

// `channel` plus the channel's static labels (machine, point, axis, ...), the base of every
// per-channel series. The daemon validates static labels; names that would still make
// prometheus-cpp throw (a ChannelInfo built elsewhere) are skipped and reported in `skipped`.
prometheus::Labels channel_labels(const outputs::ChannelInfo& info,
                                  std::vector<std::string>& skipped) {
  prometheus::Labels out;
  for (const auto& [k, v] : info.labels) {
    if (std::find(kOwnLabels.begin(), kOwnLabels.end(), k) != kOwnLabels.end()) continue;
    if (!valid_label_name(k)) {
      skipped.push_back(k);
      continue;
    }
    out[k] = v;
  }
  out["channel"] = info.name;
  return out;
}

prometheus::Labels with(prometheus::Labels l, const std::string& name, const std::string& value) {
  l[name] = value;
  return l;
}

// Per-channel publishing state: the monitor plus its metric handles (prometheus-cpp metrics
// are atomics, so Set/Increment from this thread never blocks the scraper).
struct ChannelState {
  std::uint32_t id = 0;
  double fs_hz = 0.0;
  std::string name;
  std::map<std::string, std::string> labels;
  std::unique_ptr<ChannelMonitor> monitor;
  std::vector<IndicatorGauge> indicator;  // per indicator, base units (indicator_families.hpp)
  std::vector<IndicatorGauge> baseline;
  std::vector<prometheus::Gauge*> alarm_state;
  std::vector<prometheus::Counter*> alarm_transitions;
  prometheus::Gauge* running = nullptr;
  prometheus::Gauge* suppressed = nullptr;
  prometheus::Counter* acks = nullptr;
  prometheus::Gauge* shaft_speed = nullptr;       // only with indicators.shaft_speed_hz
  std::array<prometheus::Gauge*, 4> defect_hz{};  // bpfo, bpfi, bsf, ftf; only with a bearing
  std::vector<std::optional<SysClock::time_point>> active_since;  // per alarm
  std::vector<std::array<IndicatorGauge, 2>> thresholds;          // per alarm: alert, danger
  std::optional<CaptureTriggers> captures;
  std::uint64_t last_windows = 0;
  std::uint64_t last_history_lost = 0;  // engine history_lost_windows already counted
};

class MonitoringPublisher final : public outputs::Publisher {
 public:
  explicit MonitoringPublisher(MonitoringSettings s) : cfg_(std::move(s)) {}

  void run(outputs::PublisherContext& ctx) override {
    setup(ctx);
    if (webhook_) webhook_->start();
    auto last_tick = Clock::now();
    auto last_resend = Clock::now();
    while (!ctx.stop.stop_requested()) {
      bool busy = false;
      for (int i = 0; i < 256; ++i) {
        const outputs::FusedBlock* b = ctx.next ? ctx.next() : nullptr;
        if (b == nullptr) break;
        busy = true;
        handle(*b, ctx);
      }
      busy = take_commands() || busy;
      const auto now = Clock::now();
      if (now - last_tick >= std::chrono::milliseconds(100)) {
        last_tick = now;
        for (auto& ch : channels_) {
          if (!ch.monitor) continue;
          ch.monitor->tick(seconds(now));
          drain(ch);
        }
        sync_webhook_counters();
        if (states_) states_->maybe_save(false);
      }
      if (webhook_ &&
          now - last_resend >= std::chrono::duration<double>(cfg_.webhook->resend_period_s)) {
        last_resend = now;
        resend_active();
      }
      if (!busy) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    if (webhook_) webhook_->stop();
    if (states_) states_->maybe_save(true);
  }

 private:
  static double seconds(Clock::time_point t) {
    return std::chrono::duration<double>(t.time_since_epoch()).count();
  }

  void setup(outputs::PublisherContext& ctx) {
    channels_.clear();
    if (cfg_.webhook) webhook_ = std::make_unique<WebhookSender>(*cfg_.webhook);
    std::optional<IndicatorFamilies> f_ind;  // the per-indicator families, base units
    prometheus::Family<prometheus::Gauge>* f_state = nullptr;
    prometheus::Family<prometheus::Counter>* f_trans = nullptr;
    prometheus::Family<prometheus::Gauge>* f_run = nullptr;
    prometheus::Family<prometheus::Gauge>* f_supp = nullptr;
    prometheus::Family<prometheus::Counter>* f_ack = nullptr;
    prometheus::Family<prometheus::Gauge>* f_speed = nullptr;
    prometheus::Family<prometheus::Gauge>* f_defect = nullptr;
    events_ = ctx.events;
    // Our own cursor on the bus, for operator commands (acknowledge) sent by other publishers.
    if (events_ != nullptr) commands_.emplace(*events_);
    states_.emplace(cfg_.alarms, ctx.registry);
    if (ctx.registry != nullptr) {
      auto& r = *ctx.registry;
      f_ind.emplace(&r);
      f_state = &prometheus::BuildGauge()
                     .Name("vibfuse_alarm_state")
                     .Help("Alarm state: 0 normal, 1 alert, 2 danger")
                     .Register(r);
      f_trans = &prometheus::BuildCounter()
                     .Name("vibfuse_alarm_transitions_total")
                     .Help("Alarm state changes")
                     .Register(r);
      f_run = &prometheus::BuildGauge()
                   .Name("vibfuse_machine_running")
                   .Help("1 when the running condition holds on this channel")
                   .Register(r);
      f_supp = &prometheus::BuildGauge()
                    .Name("vibfuse_alarms_suppressed")
                    .Help("1 when a sensor fault holds this channel's vibration alarms")
                    .Register(r);
      if (cfg_.indicators.shaft_speed_hz) {
        f_speed = &prometheus::BuildGauge()
                       .Name("vibfuse_shaft_speed_hz")
                       .Help(
                           "Shaft speed of the latest window: configured, or measured from the "
                           "spectrum near it (speed_search; NaN when no line was found)")
                       .Register(r);
      }
      if (cfg_.indicators.envelope.enabled && cfg_.indicators.envelope.bearing) {
        // For spectrum markers (the web UI): the frequencies the envelope analysis looks at.
        f_defect = &prometheus::BuildGauge()
                        .Name("vibfuse_bearing_defect_hz")
                        .Help(
                            "Bearing defect frequency in use (bpfo, bpfi, bsf, ftf): configured, "
                            "or from the geometry at the latest shaft speed")
                        .Register(r);
      }
      f_ack = &prometheus::BuildCounter()
                   .Name("vibfuse_alarm_acknowledgements_total")
                   .Help("Operator acknowledgements applied to this channel's latched alarms")
                   .Register(r);
      events_published_ = &prometheus::BuildCounter()
                               .Name("vibfuse_monitoring_events_total")
                               .Help("Alarm transitions published to the other publishers")
                               .Register(r)
                               .Add({});
      auto& f_block = prometheus::BuildCounter()
                          .Name("vibfuse_monitoring_blocks_total")
                          .Help("Fused blocks taken by the monitoring publisher")
                          .Register(r);
      blocks_ok_ = &f_block.Add({{"result", "ok"}});
      blocks_bad_ = &f_block.Add({{"result", "rejected"}});
      if (webhook_) {
        auto& f_wh = prometheus::BuildCounter()
                         .Name("vibfuse_webhook_alerts_total")
                         .Help("Webhook alerts by outcome")
                         .Register(r);
        for (const char* o : {"queued", "dropped", "sent", "given_up"}) {
          wh_counters_.push_back(&f_wh.Add({{"outcome", o}}));
        }
        auto& f_att = prometheus::BuildCounter()
                          .Name("vibfuse_webhook_attempts_total")
                          .Help("Webhook POST attempts by result")
                          .Register(r);
        wh_counters_.push_back(&f_att.Add({{"result", "all"}}));
        wh_counters_.push_back(&f_att.Add({{"result", "failed"}}));
        wh_last_.assign(wh_counters_.size(), 0);
      }
    }
    // One workspace for every channel's engine (they all run on this thread): FFT plans, work
    // buffers and tables exist once. Channel i of N computes its windows i/N of a hop later than
    // channel 0, so the windows of all channels do not fall on the same block (issue 14).
    const auto workspace = std::make_shared<indicators::Workspace>();
    const std::size_t n_channels = ctx.channels.size();
    for (const auto& info : ctx.channels) {
      const double phase = static_cast<double>(channels_.size()) /
                           static_cast<double>(std::max<std::size_t>(1, n_channels));
      ChannelState st;
      st.id = info.id;
      st.fs_hz = info.fs_hz;
      st.name = info.name;
      st.labels = info.labels;
      try {
        // With the daemon's shared history the short windows are read from it, not copied here.
        st.monitor = std::make_unique<ChannelMonitor>(
            cfg_.indicators, cfg_.alarms, info.fs_hz,
            indicators::EngineOptions{workspace, phase, ctx.history, info.id});
      } catch (const std::exception& e) {
        spdlog::error("monitoring: channel {} ({} Hz) not monitored: {}", info.name, info.fs_hz,
                      e.what());
        if (ctx.errors) ctx.errors->fetch_add(1, std::memory_order_relaxed);
      }
      if (st.monitor && f_ind) {
        std::vector<std::string> skipped;
        const prometheus::Labels base = channel_labels(info, skipped);
        for (const auto& k : skipped) {
          spdlog::error(
              "monitoring: channel {}: static label '{}' is not a valid label name; "
              "left off its series",
              info.name, k);
          if (ctx.errors) ctx.errors->fetch_add(1, std::memory_order_relaxed);
        }
        for (const auto& n : st.monitor->indicator_names()) {
          st.indicator.push_back(f_ind->add(IndicatorFamilies::Kind::kValue, n, base));
          st.baseline.push_back(f_ind->add(IndicatorFamilies::Kind::kBaseline, n, base));
          st.indicator.back().set(std::nan(""));
          st.baseline.back().set(std::nan(""));
        }
        for (const auto& n : st.monitor->alarm_names()) {
          st.alarm_state.push_back(&f_state->Add(with(base, "alarm", n)));
          st.alarm_transitions.push_back(&f_trans->Add(with(base, "alarm", n)));
        }
        add_thresholds(*f_ind, base, st);
        st.running = &f_run->Add(base);
        st.suppressed = &f_supp->Add(base);
        st.acks = &f_ack->Add(base);
        if (f_speed != nullptr) {
          st.shaft_speed = &f_speed->Add(base);
          st.shaft_speed->Set(std::nan(""));
        }
        if (f_defect != nullptr) {
          const char* names[4] = {"bpfo", "bpfi", "bsf", "ftf"};
          for (std::size_t k = 0; k < 4; ++k) {
            st.defect_hz[k] = &f_defect->Add(with(base, "defect", names[k]));
            st.defect_hz[k]->Set(std::nan(""));
          }
        }
      }
      if (st.monitor) {
        st.active_since.assign(st.monitor->alarm_count(), std::nullopt);
        std::vector<std::string> skipped;
        states_->add_channel(info.name, channel_labels(info, skipped), st.monitor.get());
        if (cfg_.captures) st.captures.emplace(*cfg_.captures, st.monitor->indicator_names());
      } else {
        states_->add_channel(info.name, {}, nullptr);
      }
      channels_.push_back(std::move(st));
    }
    states_->load();
  }

  // One constant series per alarm level, labelled like the channel's other series plus the
  // level, in the indicator family's base unit, so a dashboard draws the levels next to the value.
  // Learned rules change their levels with the state and the learning: refresh_thresholds()
  // keeps these series on the levels in effect (NaN while a rule waits for its baseline).
  static void add_thresholds(IndicatorFamilies& f, const prometheus::Labels& base,
                             ChannelState& ch) {
    const ChannelMonitor& m = *ch.monitor;
    ch.thresholds.assign(m.alarm_count(), {});
    for (std::size_t a = 0; a < m.alarm_count(); ++a) {
      if (m.is_health(a)) continue;
      const AlarmLevels* l = m.levels(a);
      const auto& ind = m.alarm_names()[a];
      constexpr auto kThr = IndicatorFamilies::Kind::kThreshold;
      ch.thresholds[a][0] = f.add(kThr, ind, with(base, "level", "alert"));
      if (l == nullptr || l->danger)
        ch.thresholds[a][1] = f.add(kThr, ind, with(base, "level", "danger"));
    }
    refresh_thresholds(ch);
  }

  static void refresh_thresholds(ChannelState& ch) {
    for (std::size_t a = 0; a < ch.thresholds.size(); ++a) {
      const AlarmLevels* l = ch.monitor->levels(a);
      ch.thresholds[a][0].set(l ? l->alert : std::nan(""));
      ch.thresholds[a][1].set(l && l->danger ? *l->danger : std::nan(""));
    }
  }

  // Facts for the recorder's sidecar, just before the event that starts the capture.
  void publish_capture_info(const ChannelState& ch, std::int64_t index) {
    if (events_ == nullptr) return;
    outputs::Event e;
    e.kind = outputs::EventKind::kCaptureInfo;
    e.channel = ch.id;
    e.sample_index = index;
    const auto& m = *ch.monitor;
    e.set_name("state=" + m.state_name());
    e.value = m.states() != nullptr ? static_cast<double>(m.states()->state()) : -1.0;
    events_->publish(e);
    e.set_name("speed_hz");
    e.value = m.engine().shaft_speed_hz();
    events_->publish(e);
    const auto v = m.values();
    const std::vector<std::size_t> fallback = {indicators::kVelocityRms};
    const auto& idx = ch.captures ? ch.captures->indicators() : fallback;
    for (const std::size_t i : idx) {
      e.set_name(m.indicator_names()[i]);
      e.value = v[i];
      events_->publish(e);
    }
  }

  // Tells the other publishers (the recorder's event captures) about a transition. The stall
  // alarm is judged on the host clock, not the signal's, so it has no sample position.
  void publish_event(const ChannelState& ch, const Transition& t) {
    if (events_ == nullptr) return;
    outputs::Event e;
    e.kind = outputs::EventKind::kAlarm;
    e.channel = ch.id;
    e.from = static_cast<std::uint8_t>(t.from);
    e.to = static_cast<std::uint8_t>(t.to);
    e.health = ch.monitor->is_health(t.alarm) ? 1 : 0;
    e.sample_index = t.alarm == kStalled ? -1 : std::llround(t.t_s * ch.fs_hz);
    e.set_name(ch.monitor->alarm_names()[t.alarm]);
    e.value = t.frequency_hz;  // spectral alarms: the band's highest line; NaN otherwise
    if (t.to > t.from && e.health == 0) publish_capture_info(ch, e.sample_index);
    events_->publish(e);
    if (events_published_) events_published_->Increment();
  }

  // Applies the operator commands waiting on the event bus (acknowledge), on this thread: the
  // monitors are not thread-safe and the sender (the HTTP API) must never wait for us. True when
  // one was taken.
  bool take_commands() {
    if (!commands_) return false;
    bool any = false;
    outputs::Event e;
    for (int i = 0; i < 64 && commands_->next(e); ++i) {
      any = true;
      if (e.kind == outputs::EventKind::kRelearn) {
        if (e.channel == outputs::kAllChannels) {
          states_->relearn(StatesSupport::kAll);
        } else if (e.channel < channels_.size()) {
          states_->relearn(e.channel);
        }
        continue;
      }
      if (e.kind != outputs::EventKind::kAcknowledge) continue;  // our own alarms, captures, ...
      if (e.channel == outputs::kAllChannels) {
        for (auto& ch : channels_) acknowledge(ch);
      } else if (e.channel < channels_.size()) {
        acknowledge(channels_[e.channel]);
      } else if (ack_rejected_logged_++ < 10) {
        spdlog::warn("monitoring: acknowledge for unknown channel id {} ignored", e.channel);
      }
    }
    if (commands_->lost() != commands_lost_) {
      spdlog::warn("monitoring: {} bus events lost (reader fell behind)",
                   commands_->lost() - commands_lost_);
      commands_lost_ = commands_->lost();
    }
    return any;
  }

  void acknowledge(ChannelState& ch) {
    if (!ch.monitor) return;
    ch.monitor->acknowledge_all(ch.monitor->signal_time_s());
    const std::size_t released = ch.monitor->transitions().size();
    spdlog::info("alarm acknowledge channel={} released={}", ch.name, released);
    if (ch.acks) ch.acks->Increment();
    drain(ch);
  }

  void handle(const outputs::FusedBlock& b, outputs::PublisherContext& ctx) {
    if (b.channel >= channels_.size() || !channels_[b.channel].monitor ||
        b.count > acquisition::kBlockCapacity) {
      if (blocks_bad_) blocks_bad_->Increment();
      if (ctx.errors) ctx.errors->fetch_add(1, std::memory_order_relaxed);
      if (rejected_logged_++ < 10) {
        spdlog::warn("monitoring: rejected block (channel {}, count {})", b.channel, b.count);
      }
      return;
    }
    if (blocks_ok_) blocks_ok_->Increment();
    auto& ch = channels_[b.channel];
    ch.monitor->on_block(b, seconds(Clock::now()));
    const auto& c = ch.monitor->engine().counters();
    // A window whose samples the shared history no longer held (this thread fell behind).
    if (c.history_lost_windows != ch.last_history_lost) {
      if (ctx.errors) {
        ctx.errors->fetch_add(c.history_lost_windows - ch.last_history_lost,
                              std::memory_order_relaxed);
      }
      ch.last_history_lost = c.history_lost_windows;
    }
    const std::uint64_t windows = c.short_windows + c.displacement_windows;
    if (windows != ch.last_windows) {
      ch.last_windows = windows;
      const auto v = ch.monitor->values();
      const auto base = ch.monitor->baselines();
      for (std::size_t i = 0; i < ch.indicator.size(); ++i) {
        ch.indicator[i].set(v[i]);
        ch.baseline[i].set(i < base.size() ? base[i] : std::nan(""));
      }
      if (ch.running) ch.running->Set(ch.monitor->running() ? 1 : 0);
      if (ch.shaft_speed) ch.shaft_speed->Set(ch.monitor->engine().shaft_speed_hz());
      if (ch.defect_hz[0] != nullptr) {
        const auto& d = ch.monitor->engine().defect_frequencies();
        const double f[4] = {d.bpfo_hz, d.bpfi_hz, d.bsf_hz, d.ftf_hz};
        for (std::size_t k = 0; k < 4; ++k) ch.defect_hz[k]->Set(f[k]);
      }
      if (ch.suppressed) ch.suppressed->Set(ch.monitor->suppressed() ? 1 : 0);
      const bool levels_changed = ch.monitor->take_levels_changed();
      if (levels_changed) refresh_thresholds(ch);
      const bool state_changed = states_->after_window(b.channel, levels_changed);
      if (ch.captures) {
        const double t = ch.monitor->signal_time_s();
        if (const char* why = ch.captures->on_window(t, state_changed, v)) {
          const auto index = std::llround(t * ch.fs_hz);
          publish_capture_info(ch, index);
          outputs::Event e;
          e.kind = outputs::EventKind::kCaptureRequest;
          e.channel = ch.id;
          e.sample_index = index;
          e.set_name(why);
          if (events_ != nullptr) events_->publish(e);
        }
      }
    }
    drain(ch);
  }

  AlertEvent event(const ChannelState& ch, std::size_t alarm, Level level, double value) const {
    const auto& m = *ch.monitor;
    AlertEvent e;
    e.labels = ch.labels;
    e.labels["alertname"] = "vibfuse_" + m.alarm_names()[alarm];
    e.labels["channel"] = ch.name;
    e.labels["kind"] = m.is_health(alarm) ? "sensor_health" : "vibration";
    e.labels["severity"] = level == Level::danger ? "critical" : "warning";
    if (m.states() != nullptr) e.labels["state"] = m.state_name();
    e.annotations["summary"] = ch.name + ": " + m.alarm_names()[alarm] + " " + to_string(level);
    if (std::isfinite(value)) e.annotations["value"] = std::to_string(value);
    return e;
  }

  void drain(ChannelState& ch) {
    auto& m = *ch.monitor;
    for (const auto& t : m.transitions()) {
      const auto& name = m.alarm_names()[t.alarm];
      if (t.to > t.from) {
        if (std::isfinite(t.frequency_hz)) {
          spdlog::warn("alarm channel={} alarm={} from={} to={} value={} frequency_hz={} state={}",
                       ch.name, name, to_string(t.from), to_string(t.to), t.value, t.frequency_hz,
                       m.state_name());
        } else {
          spdlog::warn("alarm channel={} alarm={} from={} to={} value={} state={}", ch.name, name,
                       to_string(t.from), to_string(t.to), t.value, m.state_name());
        }
      } else {
        spdlog::info("alarm channel={} alarm={} from={} to={} value={} state={}", ch.name, name,
                     to_string(t.from), to_string(t.to), t.value, m.state_name());
      }
      if (t.alarm < ch.alarm_state.size()) {
        ch.alarm_state[t.alarm]->Set(static_cast<double>(t.to));
        ch.alarm_transitions[t.alarm]->Increment();
      }
      publish_event(ch, t);
      const auto now = SysClock::now();
      if (webhook_) {
        if (t.from != Level::normal) {  // the old severity's alert ends now
          auto e = event(ch, t.alarm, t.from, t.value);
          e.starts_at = ch.active_since[t.alarm].value_or(now);
          e.ends_at = now;
          webhook_->enqueue(std::move(e));
        }
        if (t.to != Level::normal) {
          auto e = event(ch, t.alarm, t.to, t.value);
          if (std::isfinite(t.frequency_hz)) {
            e.annotations["frequency_hz"] = std::to_string(t.frequency_hz);
          }
          e.starts_at = now;
          e.ends_at = now + std::chrono::duration_cast<SysClock::duration>(
                                std::chrono::duration<double>(4 * cfg_.webhook->resend_period_s));
          webhook_->enqueue(std::move(e));
        }
      }
      ch.active_since[t.alarm] = t.to != Level::normal ? std::optional(now) : std::nullopt;
    }
    m.clear_transitions();
  }

  // As Prometheus does: active alerts are re-sent with endsAt in the future, so a receiver that
  // missed one catches up, and alerts of a dead daemon resolve by themselves.
  void resend_active() {
    const auto now = SysClock::now();
    for (const auto& ch : channels_) {
      if (!ch.monitor) continue;
      for (std::size_t a = 0; a < ch.active_since.size(); ++a) {
        if (!ch.active_since[a]) continue;
        auto e = event(ch, a, ch.monitor->alarm_state(a), std::nan(""));
        e.starts_at = *ch.active_since[a];
        e.ends_at = now + std::chrono::duration_cast<SysClock::duration>(
                              std::chrono::duration<double>(4 * cfg_.webhook->resend_period_s));
        webhook_->enqueue(std::move(e));
      }
    }
  }

  void sync_webhook_counters() {
    if (!webhook_ || wh_counters_.empty()) return;
    const auto& c = webhook_->counters();
    const std::uint64_t now[] = {c.queued.load(),   c.dropped.load(),  c.sent.load(),
                                 c.given_up.load(), c.attempts.load(), c.failed_attempts.load()};
    for (std::size_t i = 0; i < wh_counters_.size(); ++i) {
      wh_counters_[i]->Increment(static_cast<double>(now[i] - wh_last_[i]));
      wh_last_[i] = now[i];
    }
  }

  MonitoringSettings cfg_;
  std::vector<ChannelState> channels_;
  std::unique_ptr<WebhookSender> webhook_;
  outputs::EventBus* events_ = nullptr;
  std::optional<outputs::EventBus::Reader> commands_;
  std::optional<StatesSupport> states_;
  std::uint64_t commands_lost_ = 0;
  std::uint64_t ack_rejected_logged_ = 0;
  prometheus::Counter* events_published_ = nullptr;
  prometheus::Counter* blocks_ok_ = nullptr;
  prometheus::Counter* blocks_bad_ = nullptr;
  std::vector<prometheus::Counter*> wh_counters_;
  std::vector<std::uint64_t> wh_last_;
  std::uint64_t rejected_logged_ = 0;
};

}  // namespace

const outputs::PublisherDescriptor& monitoring_publisher_descriptor() {
  static const outputs::PublisherDescriptor d{
      "monitoring",
      "Condition indicators (RMS, velocity, displacement, bands, envelope) and alarms "
      "(ISO 10816-3 levels, sensor health, Alertmanager webhook)",
      [] { return MonitoringSettings::schema().markdown(); },
      [](const config::RawNode& settings,
         const config::Context& c) -> std::unique_ptr<outputs::Publisher> {
        auto s = MonitoringSettings::schema().parse(settings.node, c);
        if (!s) return nullptr;
        // Cross-check what only the engine knows (rule names, bands vs a nominal rate) now, so a
        // typo is a config error rather than a channel silently not monitored.
        try {
          ChannelMonitor probe(s->indicators, s->alarms, kProbeRateHz);
          if (s->captures) CaptureTriggers probe_triggers(*s->captures, probe.indicator_names());
          if (s->webhook) WebhookSender probe_sender(*s->webhook);
        } catch (const std::exception& e) {
          c.error(settings.node, e.what());
          return nullptr;
        }
        return std::make_unique<MonitoringPublisher>(std::move(*s));
      },
      {},
      true,
      // The short window of each channel's engine, read from the shared history.
      [](const config::RawNode& settings, const outputs::ChannelInfo& ci) -> std::size_t {
        config::Diagnostics diag("monitoring");
        auto s =
            MonitoringSettings::schema().parse(settings.node, config::Context{diag, settings.path});
        if (!s || !(ci.fs_hz > 0)) return 0;  // create() reports invalid settings
        return indicators::next_fast_fft_size(
            static_cast<std::size_t>(std::lround(s->indicators.window_s * ci.fs_hz)));
      },
      // float32_samples: the short windows are float32 history reads already, the long window a
      // float32 ring; the block statistics lose nothing measurable (docs/threads.md).
      true};
  return d;
}

}  // namespace vibfuse::alarms
