// vibfuse-bench acquisition: throughput of the block transport (StreamWriter -> StreamQueue ->
// consumer thread) and of the simulated source in scenario and precomputed modes at speed `max`.
// Results: bench/RESULTS.md, section "acquisition".
#include <atomic>
#include <chrono>
#include <cstdio>
#include <string>
#include <thread>
#include <vector>

#include "command.hpp"
#include "vibfuse/acquisition/host.hpp"
#include "vibfuse/acquisition/simulated.hpp"

namespace {

using namespace vibfuse::acquisition;
using Clock = std::chrono::steady_clock;

/// Producer and consumer threads through one StreamQueue, the producer waiting for room so the
/// figure is the lossless throughput of calibration + batching + the two SPSC rings.
void bench_transport(std::uint64_t total) {
  StreamQueue q(kDefaultQueueBlocks);
  StreamWriter w(0, StreamBinding{"p", 25600.0, Calibration{0.05, 0.0, -1.0, 9.80665}}, q);
  std::atomic<bool> done{false};
  double sink = 0.0;
  std::uint64_t received = 0;
  std::thread consumer([&] {
    while (true) {
      const bool finished = done.load(std::memory_order_acquire);
      SampleBlock* b = q.pop();
      if (b == nullptr) {
        if (finished) break;
        std::this_thread::yield();
        continue;
      }
      for (std::uint32_t i = 0; i < b->count; ++i) sink += b->samples[i];
      received += b->count;
      q.recycle(b);
    }
  });
  std::vector<double> raw(kBlockCapacity);
  for (std::size_t i = 0; i < raw.size(); ++i) raw[i] = 1e-3 * static_cast<double>(i);
  const auto t0 = Clock::now();
  for (std::uint64_t k = 0; k < total; k += raw.size()) {
    while (q.fill() + 1 >= q.capacity()) std::this_thread::yield();
    w.write(static_cast<std::int64_t>(k), raw, 0);
  }
  w.flush();
  done.store(true, std::memory_order_release);
  consumer.join();
  const double s = std::chrono::duration<double>(Clock::now() - t0).count();
  std::printf(
      "transport      %12llu samples %8.3f s %10.1f Msample/s %7.2f ns/sample  dropped %llu"
      "  (checksum %.3g)\n",
      static_cast<unsigned long long>(received), s, static_cast<double>(received) / s / 1e6,
      s * 1e9 / static_cast<double>(received),
      static_cast<unsigned long long>(q.counters().dropped_samples.load()), sink);
}

/// The simulated source under its SourceHost at speed `max`, drained by this thread.
void bench_simulated(const std::string& mode, double seconds) {
  const std::string yaml = "{mode: " + mode +
                           ", speed: max, precompute_s: 10, channels: [{piezo_stream: p, "
                           "quartz_stream: q, scenario: {name: mine, seed: 1}}]}";
  StreamQueue qp(kDefaultQueueBlocks);
  StreamQueue qq(kDefaultQueueBlocks);
  SourceSpec spec;
  spec.name = "bench";
  spec.descriptor = &simulated_source_descriptor();
  spec.settings = vibfuse::config::RawNode{YAML::Load(yaml), "settings"};
  spec.streams = {StreamSetup{0, StreamBinding{"p", 25600.0, {}}, &qp},
                  StreamSetup{1, StreamBinding{"q", 200.0, {}}, &qq}};
  const auto target = static_cast<std::uint64_t>(seconds * 25600.0);
  SourceHost host(std::move(spec));
  const auto t0 = Clock::now();
  host.start();
  std::uint64_t got = 0;
  const auto deadline = t0 + std::chrono::seconds(120);
  while (got < target && Clock::now() < deadline) {
    bool any = false;
    while (SampleBlock* b = qp.pop()) {
      got += b->count;
      qp.recycle(b);
      any = true;
    }
    while (SampleBlock* b = qq.pop()) qq.recycle(b);
    if (!any) std::this_thread::yield();
  }
  const double s = std::chrono::duration<double>(Clock::now() - t0).count();
  host.stop();
  std::printf(
      "simulated %-12s %8llu piezo samples %7.3f s %9.2f Msample/s = %7.1fx real time "
      "(mine, 25.6 kHz)\n",
      mode.c_str(), static_cast<unsigned long long>(got), s, static_cast<double>(got) / s / 1e6,
      static_cast<double>(got) / s / 25600.0);
}

int run(const std::vector<std::string>& args) {
  double scale = 1.0;
  CLI::App app{"block transport and simulated-source throughput", "vibfuse-bench acquisition"};
  app.add_option("--scale", scale, "work factor")->check(CLI::PositiveNumber);
  if (const int rc = vibfuse::bench::parse_args(app, args); rc >= 0) return rc;
  bench_transport(static_cast<std::uint64_t>(2e8 * scale));
  bench_simulated("scenario", 60.0 * scale);
  bench_simulated("precomputed", 600.0 * scale);
  return 0;
}

const vibfuse::bench::Registrar registrar{
    "acquisition", "block transport and simulated-source throughput [--scale f]", run};

}  // namespace
