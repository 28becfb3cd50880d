// Micro-benchmarks of the fusion core: stage 1, stage 2 and the whole chain, faithful and
// production. Items processed = high-rate samples; the paper's rates (fs2 = 25.6 kHz, r = 128)
// and 1024-sample blocks (8 low-rate updates per block), as the daemon would call it.

#include <bit>
#include <cmath>
#include <random>
#include <vector>

#include <benchmark/benchmark.h>

#include "vibfuse/fusion/channel.hpp"
#include "vibfuse/fusion/quartz_aided.hpp"
#include "vibfuse/fusion/stages.hpp"

namespace vibfuse::fusion {
namespace {

constexpr int kRatio = 128;
constexpr std::size_t kBlock = 1024;
constexpr double kFs2 = 25600.0;

std::vector<double> signal(std::size_t n) {
  std::mt19937_64 rng(1);
  std::normal_distribution<double> noise(0.0, 0.1);
  std::vector<double> v(n);
  for (std::size_t i = 0; i < n; ++i) v[i] = std::sin(0.01 * static_cast<double>(i)) + noise(rng);
  return v;
}

/// The two-stage chains (the paper's structure) as they were measured before the joint method:
/// stage 2 with the 1 kHz band.
ChannelParams params(DriftMethod dm, DenoiseMethod nm) {
  ChannelParams p;
  p.method = FusionMethod::two_stage;
  p.fs2_hz = kFs2;
  p.ratio = kRatio;
  p.denoise.signal_bandwidth_hz = 1000.0;
  p.drift.method = dm;
  if (dm == DriftMethod::faithful) p.drift.observation = DriftObservation::point;  // eq. 3
  p.drift.order_q = 4;
  p.denoise.method = nm;
  p.denoise.order_p = 2;
  return p;
}

/// The production joint chain on the `mine` sensors (quartz roll-off modelled, whole band):
/// causal, or with a lag in seconds.
ChannelParams joint_params(double lag_s) {
  ChannelParams p;
  p.fs2_hz = kFs2;
  p.ratio = kRatio;
  p.lag_s = lag_s;
  p.drift.quartz_corner_hz = 50.0;
  return p;
}

/// The whole chain: 8 low-rate updates and one 1024-sample process() per iteration.
void run_chain(benchmark::State& state, const ChannelParams& p) {
  Channel c(p);
  const auto x = signal(kBlock);
  std::vector<double> out(kBlock);
  std::int64_t k1 = 0;
  for (auto _ : state) {
    for (int j = 0; j < static_cast<int>(kBlock) / kRatio; ++j, ++k1) {
      c.update_low(k1, 0.0, 1e-3 * static_cast<double>(k1 % 1000));
    }
    c.process((k1 - 8) * kRatio, x, out);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(kBlock));
}

void chain(benchmark::State& state, DriftMethod dm, DenoiseMethod nm) {
  run_chain(state, params(dm, nm));
}

void joint(benchmark::State& state, double lag_s) {
  run_chain(state, joint_params(lag_s));
}

/// The joint chain with a flat quartz and a 1 kHz band: the quartz-aided denoiser (8 states),
/// causal or as the fixed-lag smoother (lag in seconds).
void joint_band(benchmark::State& state, double lag_s) {
  ChannelParams p = joint_params(lag_s);
  p.drift.quartz_corner_hz = 0.0;
  p.drift.observation_var = 1.01e-2;
  p.denoise.signal_bandwidth_hz = 1000.0;
  run_chain(state, p);
}

/// Stage 1 alone: the low-rate updates plus the per-sample correction.
void stage1(benchmark::State& state, DriftMethod dm) {
  DriftParams p = params(dm, DenoiseMethod::none).drift;
  auto s1 = make_stage1(p, kFs2 / kRatio, kRatio);
  const auto x = signal(kBlock);
  std::vector<double> out(kBlock);
  std::int64_t k1 = 0;
  for (auto _ : state) {
    for (int j = 0; j < static_cast<int>(kBlock) / kRatio; ++j, ++k1) {
      s1->update(k1, 1e-3 * static_cast<double>(k1 % 1000));
    }
    s1->correct((k1 - 8) * kRatio, x, out);
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(kBlock));
}

/// Stage 2 alone, in place over a block (refreshed each iteration from the same input).
void stage2(benchmark::State& state, DenoiseMethod nm) {
  DenoiseParams p = params(DriftMethod::none, nm).denoise;
  p.order_p = static_cast<int>(state.range(0));
  auto s2 = make_stage2(p, kFs2);
  const auto x = signal(kBlock);
  std::vector<double> buf(kBlock);
  for (auto _ : state) {
    std::copy(x.begin(), x.end(), buf.begin());
    s2->run(buf);
    benchmark::DoNotOptimize(buf.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * static_cast<std::int64_t>(kBlock));
}

/// One `noise: auto` retune of the band-limited denoiser (docs/fusion.md): the piezo noise
/// doubles and halves on alternate iterations, so each one recomputes the periodic gains and,
/// with a lag, the smoother's tables. Args: fs2 (Hz), ratio, lag (samples); 1 kHz band.
void retune(benchmark::State& state) {
  ChannelParams p;
  p.fs2_hz = static_cast<double>(state.range(0));
  p.ratio = static_cast<int>(state.range(1));
  p.denoise.signal_bandwidth_hz = 1000.0;
  p.denoise.measurement_var = 9e-4;
  const std::int64_t lag = state.range(2);
  auto d = detail::make_quartz_aided(p, 1e-4, lag,
                                     std::bit_ceil(4 * static_cast<std::size_t>(lag) + 1024));
  bool doubled = false;
  for (auto _ : state) {
    doubled = !doubled;
    if (!d->retune(doubled ? 1.8e-3 : 9e-4, 1e-4)) state.SkipWithError("retune did not converge");
  }
}

BENCHMARK_CAPTURE(stage1, faithful, DriftMethod::faithful);
BENCHMARK_CAPTURE(stage1, local_poly, DriftMethod::local_poly);
BENCHMARK_CAPTURE(stage1, complementary, DriftMethod::complementary);
BENCHMARK_CAPTURE(stage2, faithful_window, DenoiseMethod::faithful_window)->Arg(2)->Arg(8);
BENCHMARK_CAPTURE(stage2, steady_state, DenoiseMethod::steady_state)->Arg(2)->Arg(8);
BENCHMARK_CAPTURE(stage2, full_covariance, DenoiseMethod::full_covariance)->Arg(2)->Arg(8);
BENCHMARK_CAPTURE(chain, faithful, DriftMethod::faithful, DenoiseMethod::faithful_window);
BENCHMARK_CAPTURE(chain, production, DriftMethod::local_poly, DenoiseMethod::steady_state);
BENCHMARK_CAPTURE(chain, complementary, DriftMethod::complementary, DenoiseMethod::steady_state);
BENCHMARK_CAPTURE(joint, causal, 0.0);
BENCHMARK_CAPTURE(joint, lag_20ms, 0.02);
BENCHMARK_CAPTURE(joint_band, causal, 0.0);
BENCHMARK_CAPTURE(joint_band, lag_20ms, 0.02);
BENCHMARK(retune)
    ->Args({25600, 128, 0})
    ->Args({25600, 128, 512})
    ->Args({51200, 256, 1024})
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace vibfuse::fusion

BENCHMARK_MAIN();
