// The recorder as a publisher: its loop on the host's thread and the daemon's descriptor.
#include <boost/asio/io_context.hpp>
#include <chrono>
#include <filesystem>
#include <optional>
#include <thread>

#include "recorder_internal.hpp"
#include "vibfuse/web/adopt.hpp"

namespace vibfuse::recorder {
namespace fs = std::filesystem;

void RecorderPublisher::run(outputs::PublisherContext& ctx) {
  Recorder r(settings_, ctx.channels, ctx.registry, nullptr, ctx.history);
  r.announce_captures_on(ctx.events);
  // Capture downloads are written asynchronously and progressed by poll() in this loop, so a
  // slow browser never holds up recording.
  boost::asio::io_context io(1);
  const std::string events_dir = (fs::path(settings_.dir) / "events").string();
  if (ctx.http != nullptr) ctx.http->set_open(true);
  std::optional<outputs::EventBus::Reader> events;
  if (ctx.events != nullptr) events.emplace(*ctx.events);
  std::uint64_t lost_seen = 0;
  std::uint64_t history_lost_seen = 0;
  while (!ctx.stop.stop_requested()) {
    if (events) {
      outputs::Event e;
      while (events->next(e)) r.on_event(e);
      if (events->lost() != lost_seen) {
        r.add_lost_triggers(events->lost() - lost_seen);
        lost_seen = events->lost();
      }
    }
    std::size_t n = 0;
    while (n < 256) {
      const outputs::FusedBlock* b = ctx.next();
      if (b == nullptr) break;
      r.consume(*b);
      ++n;
    }
    if (r.stats().history_lost != history_lost_seen && ctx.errors != nullptr) {
      ctx.errors->fetch_add(r.stats().history_lost - history_lost_seen, std::memory_order_relaxed);
    }
    history_lost_seen = r.stats().history_lost;
    r.tick();
    if (ctx.http != nullptr) {
      for (int k = 0; k < 8; ++k) {
        auto h = ctx.http->take();
        if (!h) break;
        auto sock = web::adopt(io, *h);
        if (!sock) continue;
        web::write_and_close(std::move(*sock), captures_reply(events_dir, web::to_request(*h)),
                             std::move(h->ticket), h->request.version());
      }
      io.restart();
      io.poll();
    }
    if (n == 0) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  if (ctx.http != nullptr) ctx.http->set_open(false);
  r.close();
}

outputs::PublisherDescriptor recorder_publisher_descriptor() {
  outputs::PublisherDescriptor d;
  d.type = "recorder";
  d.summary = "rotating float32 WAV recordings per channel, and event captures on triggers";
  d.settings_markdown = [] { return RecorderSettings::schema().markdown(); };
  d.http_prefixes = capture_prefixes();
  d.float32_samples = true;  // its recordings and captures are float32 WAV
  d.history_samples = [](const config::RawNode& settings, const outputs::ChannelInfo& ci) {
    RecorderSettings s;
    config::Diagnostics diag("recorder");
    if (settings.present() && !RecorderSettings::schema().parse_into(
                                  settings.node, s, config::Context{diag, settings.path})) {
      return std::size_t{0};  // invalid settings build no recorder (create() reports why)
    }
    return Recorder::history_samples(s, ci);
  };
  d.create = [](const config::RawNode& settings,
                const config::Context& c) -> std::unique_ptr<outputs::Publisher> {
    RecorderSettings s;
    if (settings.present() && !RecorderSettings::schema().parse_into(settings.node, s, c)) {
      return nullptr;
    }
    return std::make_unique<RecorderPublisher>(std::move(s));
  };
  return d;
}

}  // namespace vibfuse::recorder
