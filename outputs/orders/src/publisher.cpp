// The `orders` publisher (docs/orders.md): one OrderTracker (and TransientCapture) per channel
// with a tacho, built at the channel's first block that carries pulses_per_rev (the daemon's
// channel table does not say which channels have one).
#include "vibfuse/orders/publisher.hpp"

#include <prometheus/counter.h>
#include <prometheus/family.h>
#include <prometheus/gauge.h>
#include <prometheus/registry.h>
#include <spdlog/spdlog.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <thread>

namespace vibfuse::orders {

namespace fs = std::filesystem;

const config::Schema<OrdersSettings>& OrdersSettings::schema() {
  static const config::Schema<OrdersSettings> s = [] {
    config::Schema<OrdersSettings> sc("orders publisher settings");
    sc.field("dir", &OrdersSettings::dir,
             {.doc = "directory of the run-up / coast-down tables (created if missing)."})
        .field("channels", &OrdersSettings::channels,
               {.doc = "channel names to track; empty or absent: every channel with a tacho."})
        .field("tracking", &OrdersSettings::tracking, {.doc = "order tracking (docs/orders.md)."})
        .field("transient", &OrdersSettings::transient,
               {.doc = "run-up / coast-down capture: low_hz, high_hz, direction, ...; absent: "
                       "none."});
    return sc;
  }();
  return s;
}

namespace {

using prometheus::Labels;

std::string order_label(double o) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", o);
  return buf;
}

std::string utc_stamp() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t secs = std::chrono::system_clock::to_time_t(now);
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char buf[80];  // what -Wformat-truncation cannot rule out for int fields
  std::snprintf(buf, sizeof buf, "%04d%02d%02dT%02d%02d%02dZ", tm.tm_year + 1900, tm.tm_mon + 1,
                tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec);
  return buf;
}

// Writes `text` to `path` through a temporary file and a rename, so a reader never sees half.
bool write_file(const fs::path& path, const std::string& text) {
  const fs::path tmp = path.string() + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return false;
    out << text;
    if (!out.flush()) return false;
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  return !ec;
}

struct Families {
  prometheus::Family<prometheus::Gauge>* amplitude = nullptr;
  prometheus::Family<prometheus::Gauge>* phase = nullptr;
  prometheus::Family<prometheus::Gauge>* speed = nullptr;
  prometheus::Family<prometheus::Gauge>* critical = nullptr;
  prometheus::Family<prometheus::Counter>* revolutions = nullptr;
  prometheus::Family<prometheus::Counter>* restarts = nullptr;
  prometheus::Family<prometheus::Counter>* transients = nullptr;
  prometheus::Counter* files_ok = nullptr;
  prometheus::Counter* files_failed = nullptr;
};

struct Tracked {
  std::unique_ptr<OrderTracker> tracker;
  std::unique_ptr<TransientCapture> capture;
  Labels base;
  std::vector<prometheus::Gauge*> amplitude, phase;
  prometheus::Gauge* speed = nullptr;
  prometheus::Counter *revolutions = nullptr, *restarts = nullptr;
  prometheus::Counter *completed = nullptr, *aborted = nullptr;
  std::uint64_t seen_restarts = 0, seen_aborted = 0;
  std::vector<Pulse> pulses;
  bool failed = false;  // could not be built: not retried every block
};

class OrdersPublisher final : public outputs::Publisher {
 public:
  explicit OrdersPublisher(OrdersSettings s) : cfg_(std::move(s)) {}

  void run(outputs::PublisherContext& ctx) override {
    setup(ctx);
    while (!ctx.stop.stop_requested()) {
      bool busy = false;
      for (int i = 0; i < 256; ++i) {
        const outputs::FusedBlock* b = ctx.next ? ctx.next() : nullptr;
        if (b == nullptr) break;
        busy = true;
        handle(*b, ctx);
      }
      if (!busy) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }

 private:
  void setup(outputs::PublisherContext& ctx) {
    infos_ = ctx.channels;
    tracked_.resize(infos_.size());
    events_ = ctx.events;
    if (ctx.registry != nullptr) {
      auto& r = *ctx.registry;
      f_.amplitude = &prometheus::BuildGauge()
                          .Name("vibfuse_order_amplitude_meters_per_second_squared")
                          .Help(
                              "Amplitude (peak) of a tracked order over the last track_revs "
                              "revolutions, m/s^2")
                          .Register(r);
      f_.phase = &prometheus::BuildGauge()
                      .Name("vibfuse_order_phase_degrees")
                      .Help("Phase lag of a tracked order behind the keyphasor, degrees [0, 360)")
                      .Register(r);
      f_.speed = &prometheus::BuildGauge()
                      .Name("vibfuse_order_tracking_speed_hz")
                      .Help("Mean shaft speed of the last order-tracking window, Hz")
                      .Register(r);
      f_.critical = &prometheus::BuildGauge()
                         .Name("vibfuse_critical_speed_hz")
                         .Help("Critical speed of the latest run-up/coast-down resonance, Hz")
                         .Register(r);
      f_.revolutions = &prometheus::BuildCounter()
                            .Name("vibfuse_order_tracking_revolutions_total")
                            .Help("Revolutions analysed by order tracking")
                            .Register(r);
      f_.restarts = &prometheus::BuildCounter()
                         .Name("vibfuse_order_tracking_restarts_total")
                         .Help("Order tracking restarts (sample gap, pulse break, too slow)")
                         .Register(r);
      f_.transients = &prometheus::BuildCounter()
                           .Name("vibfuse_transients_total")
                           .Help("Run-up / coast-down captures by result")
                           .Register(r);
      auto& files = prometheus::BuildCounter()
                        .Name("vibfuse_transient_files_total")
                        .Help("Transient tables written, by result")
                        .Register(r);
      f_.files_ok = &files.Add({{"result", "ok"}});
      f_.files_failed = &files.Add({{"result", "error"}});
    }
    if (cfg_.transient) {
      std::error_code ec;
      fs::create_directories(cfg_.dir, ec);
      if (ec) spdlog::error("orders: cannot create {}: {}", cfg_.dir, ec.message());
    }
  }

  [[nodiscard]] bool wanted(const outputs::ChannelInfo& info) const {
    return cfg_.channels.empty() ||
           std::find(cfg_.channels.begin(), cfg_.channels.end(), info.name) != cfg_.channels.end();
  }

  Tracked* build(const outputs::FusedBlock& b, outputs::PublisherContext& ctx) {
    Tracked& t = tracked_[b.channel];
    if (t.tracker || t.failed) return t.tracker ? &t : nullptr;
    const auto& info = infos_[b.channel];
    if (!wanted(info)) {
      t.failed = true;
      return nullptr;
    }
    try {
      t.tracker = std::make_unique<OrderTracker>(cfg_.tracking, static_cast<int>(b.pulses_per_rev),
                                                 info.fs_hz);
      if (cfg_.transient) {
        t.capture = std::make_unique<TransientCapture>(*cfg_.transient, cfg_.tracking.orders);
      }
    } catch (const std::exception& e) {
      spdlog::error("orders: channel {} not tracked: {}", info.name, e.what());
      if (ctx.errors) ctx.errors->fetch_add(1, std::memory_order_relaxed);
      t.tracker.reset();
      t.failed = true;
      return nullptr;
    }
    t.pulses.reserve(outputs::FusedBlock::kMaxPulses);
    t.base = Labels(info.labels.begin(), info.labels.end());
    t.base["channel"] = info.name;
    if (f_.amplitude != nullptr) {
      for (double o : cfg_.tracking.orders) {
        Labels l = t.base;
        l["order"] = order_label(o);
        t.amplitude.push_back(&f_.amplitude->Add(l));
        t.phase.push_back(&f_.phase->Add(l));
      }
      t.speed = &f_.speed->Add(t.base);
      t.revolutions = &f_.revolutions->Add(t.base);
      t.restarts = &f_.restarts->Add(t.base);
      Labels c = t.base;
      c["result"] = "completed";
      t.completed = &f_.transients->Add(c);
      c["result"] = "aborted";
      t.aborted = &f_.transients->Add(c);
    }
    spdlog::info("orders: tracking channel {} ({} pulse(s) per revolution)", info.name,
                 b.pulses_per_rev);
    return &t;
  }

  void handle(const outputs::FusedBlock& b, outputs::PublisherContext& ctx) {
    if (b.channel >= tracked_.size() || b.pulses_per_rev == 0) return;
    Tracked* t = build(b, ctx);
    if (t == nullptr) return;
    if ((b.flags & acquisition::kBlockRestart) != 0) t->tracker->reset();
    const std::uint32_t n = std::min(b.count, acquisition::kBlockCapacity);
    t->tracker->push_samples(b.first_index, std::span<const double>(b.samples.data(), n));
    t->pulses.clear();
    for (std::uint32_t i = 0; i < std::min(b.pulse_count, outputs::FusedBlock::kMaxPulses); ++i) {
      t->pulses.push_back(Pulse{b.pulse_seq[i], b.pulse_position[i]});
    }
    t->tracker->push_pulses(t->pulses);
    // A lost tacho ends any run-up in progress: its table would hold a hole.
    if (b.tacho_state == static_cast<std::uint8_t>(TachoState::lost) && t->capture) {
      t->capture->abort();
    }
    for (const Revolution& r : t->tracker->take()) {
      if (!t->amplitude.empty()) {
        for (std::size_t k = 0; k < t->amplitude.size(); ++k) {
          t->amplitude[k]->Set(r.orders[k].amplitude);
          t->phase[k]->Set(r.orders[k].phase_deg);
        }
        t->speed->Set(r.speed_hz);
        t->revolutions->Increment();
      }
      if (t->capture && t->capture->push(r)) finished(b.channel, *t, ctx);
    }
    if (t->restarts != nullptr) {
      const std::uint64_t rs = t->tracker->counters().restarts;
      if (rs > t->seen_restarts) t->restarts->Increment(static_cast<double>(rs - t->seen_restarts));
      t->seen_restarts = rs;
      if (t->capture) {
        const std::uint64_t ab = t->capture->counters().aborted;
        if (ab > t->seen_aborted) t->aborted->Increment(static_cast<double>(ab - t->seen_aborted));
        t->seen_aborted = ab;
      }
    }
  }

  void finished(std::uint32_t channel, Tracked& t, outputs::PublisherContext& ctx) {
    const Transient& tr = t.capture->result();
    const auto& info = infos_[channel];
    const std::string stem =
        info.name + "-" + (tr.run_up ? "run_up" : "coast_down") + "-" + utc_stamp();
    const fs::path dir(cfg_.dir);
    const bool ok = write_file(dir / (stem + ".csv"), to_csv(tr)) &&
                    write_file(dir / (stem + ".json"), to_json(tr, info.name).dump(1) + "\n");
    if (!ok) {
      spdlog::error("orders: channel {}: cannot write {}/{}.csv/.json", info.name, cfg_.dir, stem);
      if (ctx.errors) ctx.errors->fetch_add(1, std::memory_order_relaxed);
      if (f_.files_failed) f_.files_failed->Increment();
    } else if (f_.files_ok) {
      f_.files_ok->Increment();
    }
    if (t.completed) t.completed->Increment();
    for (const Resonance& r : tr.resonances) {
      spdlog::info(
          "orders: channel {}: {} resonance of {}x at {:.3f} Hz (peak {:.3g} m/s^2 at {:.3f} Hz, "
          "phase change {:.0f} deg, damping {:.3f})",
          info.name, tr.run_up ? "run-up" : "coast-down", tr.orders[r.order_index],
          r.critical_speed_hz, r.peak_amplitude, r.peak_speed_hz, r.phase_change_deg,
          r.damping_ratio);
      if (f_.critical != nullptr) {
        Labels l = t.base;
        l["order"] = order_label(tr.orders[r.order_index]);
        f_.critical->Add(l).Set(r.critical_speed_hz);
      }
    }
    spdlog::info("orders: channel {}: {} of {} revolutions written to {}/{}.csv", info.name,
                 tr.run_up ? "run-up" : "coast-down", tr.rows.size(), cfg_.dir, stem);
    if (events_ != nullptr) {
      outputs::Event e;
      e.kind = outputs::EventKind::kTransient;
      e.channel = channel;
      e.sample_index = tr.rows.empty() ? -1 : std::llround(tr.rows.back().center_index);
      e.to = tr.run_up ? 1 : 2;
      e.from = static_cast<std::uint8_t>(std::min<std::size_t>(255, tr.resonances.size()));
      e.set_name(stem);
      events_->publish(e);
    }
  }

  OrdersSettings cfg_;
  std::vector<outputs::ChannelInfo> infos_;
  std::vector<Tracked> tracked_;
  outputs::EventBus* events_ = nullptr;
  Families f_;
};

}  // namespace

const outputs::PublisherDescriptor& orders_publisher_descriptor() {
  static const outputs::PublisherDescriptor d{
      .type = "orders",
      .summary = "order tracking from a tacho, run-up / coast-down Bode tables (docs/orders.md)",
      .settings_markdown = [] { return OrdersSettings::schema().markdown(); },
      .create = [](const config::RawNode& settings,
                   const config::Context& ctx) -> std::unique_ptr<outputs::Publisher> {
        auto s = OrdersSettings::schema().parse(settings.node, ctx);
        if (!s) return nullptr;
        return std::make_unique<OrdersPublisher>(std::move(*s));
      },
      .http_prefixes = {}};
  return d;
}

}  // namespace vibfuse::orders
