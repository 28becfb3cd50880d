#include "vibfuse/mqtt/publisher.hpp"

#include <prometheus/counter.h>
#include <prometheus/family.h>
#include <prometheus/gauge.h>
#include <prometheus/registry.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <memory>
#include <optional>
#include <thread>

#include "metrics.hpp"
#include "vibfuse/mqtt/link.hpp"
#include "vibfuse/mqtt/payloads.hpp"
#include "vibfuse/mqtt/settings.hpp"
#include "vibfuse/mqtt/spool.hpp"
#include "vibfuse/outputs/indicator_series.hpp"
#include "vibfuse/recorder/wav.hpp"

namespace vibfuse::mqtt {

namespace {

std::int64_t realtime_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}
std::int64_t steady_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

std::string host_name() {
  char buf[256] = {};
  if (gethostname(buf, sizeof buf - 1) != 0 || buf[0] == '\0') return "gateway";
  return buf;
}

const std::string* label(const prometheus::ClientMetric& m, std::string_view name) {
  for (const auto& l : m.label) {
    if (l.name == name) return &l.value;
  }
  return nullptr;
}

class MqttPublisher final : public outputs::Publisher {
 public:
  explicit MqttPublisher(MqttSettings s) : s_(std::move(s)) {}

  void run(outputs::PublisherContext& ctx) override {
    setup(ctx);
    auto next_period = steady_ns();
    auto last_tick = steady_ns();
    while (!ctx.stop.stop_requested()) {
      bool busy = false;
      // No fused blocks come (takes_blocks = false); polling still tells the host we are set up.
      for (int i = 0; i < 512 && ctx.next && ctx.next() != nullptr; ++i) busy = true;
      busy = take_events() || busy;
      const auto now = steady_ns();
      if (s_.indicators && now >= next_period) {
        next_period += static_cast<std::int64_t>(s_.period_s * 1e9);
        if (next_period < now) next_period = now;  // after a stall: no burst of catch-up
        collect_indicators(ctx);
      }
      busy = take_done() || busy;
      spool_->enforce_limits(realtime_ns());
      link_->set_discard_below(spool_->released_below());
      busy = hand_over() || busy;
      if (now - last_tick >= 100'000'000) {
        last_tick = now;
        spool_->tick(now);
        export_metrics();
      }
      // Idle: 20 ms naps (alarm and capture events wait at most that; indicators are periodic).
      if (!busy) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    link_->stop();
    while (take_done()) {
    }
    spool_->flush();
    export_metrics();
  }

 private:
  void setup(outputs::PublisherContext& ctx) {
    channels_ = ctx.channels;
    const std::string gateway = topic_level(s_.gateway.empty() ? host_name() : s_.gateway);
    base_ = s_.topic_prefix + "/" + s_.site + "/" + gateway;
    const std::string client_id =
        s_.client_id.empty() ? "vibfuse-" + s_.site + "-" + gateway : s_.client_id;
    std::string password;
    if (!s_.password_file.empty()) {
      std::ifstream f(s_.password_file);
      if (!f || !std::getline(f, password)) {
        throw std::runtime_error("mqtt: cannot read password_file " + s_.password_file);
      }
    }
    SpoolLimits lim;
    lim.max_bytes = s_.spool_max_bytes;
    lim.max_age_s = s_.spool_max_age_s;
    lim.fsync = parse_fsync(s_.fsync);
    lim.fsync_interval_s = s_.fsync_interval_s;
    spool_ = std::make_unique<Spool>(s_.spool_dir, lim);  // throws: the host retries with backoff
    next_handoff_ = spool_->released_below();
    if (ctx.registry != nullptr) {
      if (!metrics_) metrics_ = std::make_unique<Metrics>(*ctx.registry);
    }
    if (ctx.events != nullptr) events_.emplace(*ctx.events);
    link_ = std::make_unique<Link>(s_, client_id, base_ + "/status", password);
    link_->start();
    spdlog::info("mqtt: uplink to {}:{} on topics {}/<channel>/..., spool {}", s_.host, s_.port,
                 base_, s_.spool_dir);
  }

  // Appends one message with its topic's next sequence number. The spool is the only place it
  // is kept: the network thread reads it back from there (hand_over).
  bool spool(const std::string& topic, std::uint64_t seq, const std::string& payload) {
    if (spool_->append(topic, seq, payload, realtime_ns()) == 0) {
      ++spool_errors_;
      return false;
    }
    return true;
  }

  std::uint64_t next_seq(const std::string& topic) { return spool_->last_seq(topic) + 1; }

  void collect_indicators(outputs::PublisherContext& ctx) {
    if (ctx.registry == nullptr) return;
    const auto t = realtime_ns();
    std::map<std::string, IndicatorSnapshot> by_channel;
    for (const auto& f : ctx.registry->Collect()) {
      const bool run = f.name == "vibfuse_machine_running";
      for (const auto& m : f.metric) {
        const std::string* ch = label(m, "channel");
        if (ch == nullptr) continue;
        if (run) {
          by_channel[*ch].machine_running = m.gauge.value;
        } else if (const auto r = outputs::indicator_of_series(f.name, m)) {
          // Back to the indicator's name and unit: the uplink's payload is unchanged.
          by_channel[*ch].values.emplace_back(r->name, r->value);
        }
      }
    }
    // The monitoring publisher registers its series at its own start: give it a few periods.
    if (by_channel.empty() && ++periods_without_indicators_ == 10) {
      spdlog::warn(
          "mqtt: no indicator series in the registry (is a monitoring publisher "
          "configured?); indicator messages wait for them");
    }
    for (const auto& info : channels_) {
      const auto it = by_channel.find(info.name);
      if (it == by_channel.end() || it->second.values.empty()) continue;
      auto& snap = it->second;
      snap.channel = info.name;
      snap.labels = info.labels;
      const std::string topic = channel_topic(base_, info.name, "indicators");
      const auto seq = next_seq(topic);
      if (spool(topic, seq, indicators_json(seq, t, snap))) ++n_indicators_;
    }
  }

  bool take_events() {
    if (!events_) return false;
    bool any = false;
    outputs::Event e;
    for (int i = 0; i < 64 && events_->next(e); ++i) {
      any = true;
      if (e.channel >= channels_.size()) continue;
      if (e.kind == outputs::EventKind::kAlarm && s_.alarms) {
        const auto& info = channels_[e.channel];
        AlarmMessage a;
        a.channel = info.name;
        a.labels = info.labels;
        a.alarm = std::string(e.name_view());
        a.sensor_health = e.health != 0;
        a.from = e.from;
        a.to = e.to;
        a.sample_index = e.sample_index;
        const std::string topic = channel_topic(base_, info.name, "alarm");
        const auto seq = next_seq(topic);
        if (spool(topic, seq, alarm_json(seq, realtime_ns(), a))) ++n_alarm_;
      } else if (e.kind == outputs::EventKind::kCaptureWritten && s_.captures) {
        send_capture(e);
      }
    }
    return any;
  }

  void send_capture(const outputs::Event& e) {
    const auto& info = channels_[e.channel];
    const std::string path(e.path_view());
    std::string err;
    const auto wav = path.empty() ? std::nullopt : recorder::read_wav_info(path, err);
    std::vector<float> samples;
    bool ok = wav.has_value() && wav->format == 3 && wav->bits == 32 && wav->channels == 1;
    if (ok) {
      const std::uint64_t avail =
          wav->file_bytes > wav->data_offset
              ? std::min<std::uint64_t>(wav->data_bytes, wav->file_bytes - wav->data_offset)
              : 0;
      samples.resize(avail / 4);
      std::ifstream f(path, std::ios::binary);
      f.seekg(static_cast<std::streamoff>(wav->data_offset));
      ok = static_cast<bool>(f.read(reinterpret_cast<char*>(samples.data()),
                                    static_cast<std::streamsize>(samples.size() * 4)));
    }
    if (!ok) {
      ++capture_errors_;
      spdlog::warn("mqtt: capture {} of channel {} not sent: {}",
                   path.empty() ? std::string("(path too long)") : path, info.name,
                   err.empty() ? std::string("not a mono float32 WAV, or unreadable") : err);
      return;
    }
    CaptureMessage c;
    c.channel = info.name;
    c.labels = info.labels;
    c.file = path.substr(path.find_last_of('/') + 1);
    c.reason = std::string(e.name_view());
    c.rate_hz = wav->rate_hz;
    c.first_index = e.sample_index;
    c.trigger_index = e.trigger_index;
    c.trigger_time_ns = e.trigger_time_ns;
    c.first_time_ns =
        e.trigger_time_ns -
        static_cast<std::int64_t>(static_cast<double>(e.trigger_index - e.sample_index) /
                                  std::max(1.0, static_cast<double>(wav->rate_hz)) * 1e9);
    c.capture_id = topic_level(info.name) + "-" + std::to_string(e.trigger_index);
    const std::string topic = channel_topic(base_, info.name, "capture");
    const auto first = next_seq(topic);
    const auto chunks = capture_chunks(first, c, samples, s_.max_message_bytes);
    for (std::size_t k = 0; k < chunks.size(); ++k) {
      if (spool(topic, first + k, chunks[k])) ++n_capture_;
    }
  }

  // Acknowledged (or discarded) ids back from the network thread: released from the spool.
  bool take_done() {
    bool any = false;
    std::uint64_t id = 0;
    while (link_->pop_done(id)) {
      any = true;
      --in_link_;
      spool_->release(id);
    }
    return any;
  }

  // Feeds the network thread from the spool, in id order, keeping at most inflight_messages
  // with it: the disk, not memory, holds a long outage.
  bool hand_over() {
    bool any = false;
    next_handoff_ = std::max(next_handoff_, spool_->released_below());
    while (in_link_ < s_.inflight_messages) {
      const auto id = spool_->next_unreleased(next_handoff_);
      if (!id) break;
      auto m = std::make_unique<Outgoing>();
      SpoolRecord r;
      if (!spool_->read(*id, r)) {
        ++spool_errors_;
        spool_->release(*id);  // unreadable: counted as a spool error, not retried forever
        next_handoff_ = *id + 1;
        continue;
      }
      m->id = r.id;
      m->topic = std::move(r.topic);
      m->payload = std::move(r.payload);
      if (!link_->push(m)) break;
      ++in_link_;
      next_handoff_ = *id + 1;
      any = true;
    }
    return any;
  }

  void export_metrics() {
    if (!metrics_) return;
    auto& m = *metrics_;
    const auto& lc = link_->counters();
    const auto& ss = spool_->stats();
    m.connected->Set(lc.connected.load(std::memory_order_relaxed) ? 1 : 0);
    m.queued_bytes->Set(static_cast<double>(ss.queued_bytes));
    m.queued_messages->Set(static_cast<double>(ss.queued_messages));
    m.spool_disk_bytes->Set(static_cast<double>(spool_->disk_bytes()));
    const std::uint64_t connects = lc.connects.load(std::memory_order_relaxed);
    const std::uint64_t now[] = {ss.dropped_bytes,
                                 ss.dropped_age,
                                 spool_errors_,
                                 lc.published.load(std::memory_order_relaxed),
                                 lc.acked.load(std::memory_order_relaxed),
                                 lc.rejected.load(std::memory_order_relaxed),
                                 connects > 0 ? connects - 1 : 0,
                                 lc.connect_failures.load(std::memory_order_relaxed),
                                 lc.disconnects.load(std::memory_order_relaxed),
                                 n_indicators_,
                                 n_alarm_,
                                 n_capture_,
                                 capture_errors_,
                                 events_ ? events_->lost() : 0};
    prometheus::Counter* c[] = {
        m.dropped_bytes, m.dropped_age, m.dropped_error,    m.sent,        m.acked,
        m.rejected,      m.reconnects,  m.connect_failures, m.disconnects, m.msg_indicators,
        m.msg_alarm,     m.msg_capture, m.capture_errors,   m.bus_lost};
    constexpr std::size_t n = sizeof now / sizeof now[0];
    // A restarted instance starts its counts at 0 again; the families keep growing.
    if (m.last.size() != n || restarted_) {
      m.last.assign(n, 0);
      restarted_ = false;
    }
    for (std::size_t i = 0; i < n; ++i) {
      if (now[i] > m.last[i]) c[i]->Increment(static_cast<double>(now[i] - m.last[i]));
      m.last[i] = now[i];
    }
  }

  MqttSettings s_;
  std::vector<outputs::ChannelInfo> channels_;
  std::string base_;
  std::unique_ptr<Spool> spool_;
  std::unique_ptr<Link> link_;
  std::optional<outputs::EventBus::Reader> events_;
  std::unique_ptr<Metrics> metrics_;
  std::uint64_t next_handoff_ = 1;
  std::uint64_t in_link_ = 0;
  std::uint64_t spool_errors_ = 0;
  std::uint64_t capture_errors_ = 0;
  std::uint64_t n_indicators_ = 0;
  std::uint64_t n_alarm_ = 0;
  std::uint64_t n_capture_ = 0;
  int periods_without_indicators_ = 0;
  bool restarted_ = true;
};

}  // namespace

outputs::PublisherDescriptor mqtt_publisher_descriptor() {
  outputs::PublisherDescriptor d;
  d.type = "mqtt";
  d.summary =
      "fleet uplink: indicators, alarm transitions and event captures to an MQTT broker, with an "
      "on-disk store-and-forward spool (QoS 1)";
  d.settings_markdown = [] { return MqttSettings::schema().markdown(); };
  d.takes_blocks = false;
  d.create = [](const config::RawNode& settings,
                const config::Context& c) -> std::unique_ptr<outputs::Publisher> {
    auto s = MqttSettings::schema().parse(settings.node, c);
    if (!s) return nullptr;
    return std::make_unique<MqttPublisher>(std::move(*s));
  };
  return d;
}

}  // namespace vibfuse::mqtt
