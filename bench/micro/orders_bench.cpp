// Micro-benchmark of computed order tracking (docs/orders.md): 16 channels at 25.6 kHz, one
// OrderTracker each (64 points per revolution, 1x and 2x, order spectra of 16 revolutions), fed
// 512-sample blocks with their keyphasor pulses during a 5 -> 25 Hz ramp, as the `orders`
// publisher does. One iteration = 1 s of signal on every channel, so CPU time per iteration / 1 s
// is the share of one core (target <= 5 %).

#include <cmath>
#include <numbers>
#include <span>
#include <vector>

#include <benchmark/benchmark.h>

#include "vibfuse/orders/tracker.hpp"

namespace vibfuse::orders {
namespace {

constexpr double kFs = 25600.0;
constexpr int kChannels = 16;
constexpr std::size_t kBlock = 512;

void BM_OrderTracking16Channels(benchmark::State& state) {
  TrackerSettings st;
  std::vector<OrderTracker> trackers;
  for (int c = 0; c < kChannels; ++c) trackers.emplace_back(st, 1, kFs);
  // 20 s of signal, made once (the generator is not what is measured): the speed ramps
  // 5 -> 25 Hz; 1x, 2x and a 1230 Hz gear-mesh tone; keyphasor positions interpolated at whole
  // turns. Iterations walk through it one second at a time, indices running on.
  const auto n = static_cast<std::size_t>(20 * kFs);
  std::vector<double> x(n);
  std::vector<double> pulse_pos;
  double cycles = 0.0, next = 1.0;
  for (std::size_t k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) / kFs;
    const double c0 = cycles;
    cycles += (5.0 + t) / kFs;
    if (cycles >= next) {
      pulse_pos.push_back(static_cast<double>(k) - 1.0 + (next - c0) / (cycles - c0));
      next += 1.0;
    }
    x[k] = std::cos(2 * std::numbers::pi * cycles) + 0.3 * std::cos(4 * std::numbers::pi * cycles) +
           std::sin(2 * std::numbers::pi * 1230.0 * t);
  }
  std::vector<Pulse> pulses;
  pulses.reserve(64);
  std::int64_t k = 0;  // absolute sample index
  std::uint64_t seq = 0;
  std::size_t p = 0;  // next pulse in pulse_pos
  const auto per_iter = static_cast<std::size_t>(kFs);
  for (auto _ : state) {
    for (std::size_t done = 0; done < per_iter; done += kBlock) {
      const auto local = static_cast<std::size_t>(k) % n;
      if (local == 0) p = 0;
      const double base = static_cast<double>(k) - static_cast<double>(local);
      pulses.clear();
      while (p < pulse_pos.size() && pulse_pos[p] < static_cast<double>(local + kBlock)) {
        pulses.push_back({seq++, base + pulse_pos[p++]});
      }
      const std::span<const double> block(x.data() + local, kBlock);
      for (auto& tr : trackers) {
        tr.push_samples(k, block);
        tr.push_pulses(pulses);
        benchmark::DoNotOptimize(tr.take().size());
      }
      k += static_cast<std::int64_t>(kBlock);
    }
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(per_iter) * kChannels);
  state.counters["revolutions"] = static_cast<double>(trackers[0].counters().revolutions);
  state.counters["restarts"] = static_cast<double>(trackers[0].counters().restarts);
  // CPU share of one core: CPU time per iteration over the 1 s of signal it held.
  state.counters["core_share"] =
      benchmark::Counter(static_cast<double>(state.iterations()),
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_OrderTracking16Channels)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace vibfuse::orders
