#include "vibfuse/acquisition/host.hpp"

#include <spdlog/spdlog.h>

#include <stdexcept>

namespace vibfuse::acquisition {

SourceHost::SourceHost(SourceSpec spec) : spec_(std::move(spec)) {
  if (spec_.descriptor == nullptr) throw std::invalid_argument("SourceHost: no descriptor");
  writers_.reserve(spec_.streams.size());
  for (const auto& s : spec_.streams) {
    if (s.queue == nullptr) {
      throw std::invalid_argument("SourceHost " + spec_.name + ": stream '" + s.binding.name +
                                  "' has no queue");
    }
    writers_.push_back(std::make_unique<StreamWriter>(s.stream_id, s.binding, *s.queue));
  }
}

SourceHost::~SourceHost() {
  if (thread_.joinable()) {
    thread_.request_stop();
    thread_.join();
  }
}

void SourceHost::start() {
  if (thread_.joinable()) return;
  exited_.store(false);
  thread_ = std::jthread([this](std::stop_token st) { thread_main(std::move(st)); });
}

bool SourceHost::stop() {
  if (!thread_.joinable()) return true;
  thread_.request_stop();
  // Poll for the exit flag rather than join blindly, so a plugin ignoring its stop token cannot
  // hang the daemon's shutdown or reload.
  const auto deadline = std::chrono::steady_clock::now() + spec_.stop_timeout;
  while (!exited_.load(std::memory_order_acquire)) {
    if (std::chrono::steady_clock::now() >= deadline) {
      spdlog::error("source {}: did not stop within {} ms", spec_.name, spec_.stop_timeout.count());
      return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  thread_.join();
  return true;
}

void SourceHost::thread_main(std::stop_token stop) {
  run_supervised("source " + spec_.name,
                 std::function<bool()>([this, stop] { return attempt(stop); }), spec_.backoff, stop,
                 supervisor_);
  for (auto& w : writers_) w->flush();
  exited_.store(true, std::memory_order_release);
}

bool SourceHost::attempt(std::stop_token stop) {
  std::unique_ptr<SourcePlugin> plugin;
  {
    config::Diagnostics diag("source " + spec_.name);
    plugin = spec_.descriptor->create(spec_.settings, config::Context{diag, spec_.settings.path});
    if (!plugin) {
      spdlog::error("source {}: invalid settings:\n{}", spec_.name, diag.to_string());
      return false;
    }
  }
  SourceContext ctx;
  ctx.stop = stop;
  ctx.counters = &counters_;
  ctx.metrics = &metrics_;
  ctx.source_name = spec_.name;
  for (const auto& name : plugin->stream_names()) {
    StreamWriter* found = nullptr;
    for (auto& w : writers_) {
      if (w->binding().name == name) found = w.get();
    }
    if (found == nullptr) {
      throw std::runtime_error("plugin produces stream '" + name +
                               "' which is not bound to this source");
    }
    ctx.writers.push_back(found);
  }
  if (supervisor_.attempts.load(std::memory_order_relaxed) > 1) {
    for (auto& w : writers_) w->mark_restart();
  }
  try {
    plugin->run(ctx);
  } catch (...) {
    for (auto& w : writers_) w->flush();  // what was acquired before the failure is good data
    throw;
  }
  for (auto& w : writers_) w->flush();
  return true;
}

std::optional<std::vector<std::string>> validate_source(const SourceDescriptor& descriptor,
                                                        const config::RawNode& settings,
                                                        const config::Context& ctx) {
  try {
    auto plugin = descriptor.create(settings, ctx);
    if (!plugin) return std::nullopt;
    return plugin->stream_names();
  } catch (const std::exception& e) {
    ctx.error(settings.node, std::string("invalid settings: ") + e.what());
    return std::nullopt;
  }
}

void declare_series(metrics::SeriesTable& t, const SourceHost& h) {
  t.counter("vibfuse_source_restarts_total", "Source plugin restarts after a failure.", {},
            h.supervisor().restarts);
  t.counter("vibfuse_source_errors_total", "Recoverable source errors.", {}, h.counters().errors);
  t.counter("vibfuse_source_bad_input_total", "Malformed input skipped.", {},
            h.counters().bad_input);
  t.gauge("vibfuse_source_connected", "1 while the device is connected.", {},
          h.counters().connected);
}

}  // namespace vibfuse::acquisition
