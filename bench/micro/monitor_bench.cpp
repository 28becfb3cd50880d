// Cost of one channel's monitoring (indicators + alarms) at 51.2 kHz on the `mine` signal, with
// the example's default settings and with operating states, learned baselines, spectral alarms
// and capture triggers on top (bench/RESULTS.md, "Operating states, baselines, spectral alarms").
// Items = samples: the time per 51 200 items is the CPU one channel needs per signal second.
#include <benchmark/benchmark.h>

#include <string>
#include <vector>

#include "vibfuse/alarms/capture_triggers.hpp"
#include "vibfuse/alarms/monitor.hpp"
#include "vibfuse/alarms/settings.hpp"
#include "vibfuse/config/diagnostics.hpp"
#include "vibfuse/scenarios/scenario.hpp"

namespace {

using namespace vibfuse;

constexpr double kFs = 51200.0;

// The settings of bench/RESULTS.md's daemon run with every feature of issue 12 on: one state
// from the measured gear-mesh "speed", two learned rules, three spectral bands (one learned),
// captures on interval and indicator change; learning done after 3 s so judging is measured too.
const char* kFull =
    "{indicators: {shaft_speed_hz: 1230, speed_search: {tolerance: 0.02, min_amplitude_m_s2: "
    "0.1}}, alarms: {states: {min_dwell_s: 1, settle_s: 1, list: [{name: run, min_speed_hz: "
    "1100, max_speed_hz: 1400}, {name: fast, min_speed_hz: 1400, max_speed_hz: 2000}]}, rules: "
    "[{indicator: velocity_rms_mm_s, learned: {iso_group: 2}}, {indicator: kurtosis, alert: 6, "
    "learned: {method: statistical}}], spectral: [{name: mesh, low_order: 0.95, high_order: "
    "1.05, learned: {method: statistical}}, {name: sideband, low_order: 0.97, high_order: 0.99, "
    "alert: 5}, {name: hf, low_hz: 2000, high_hz: 5000, spectrum: velocity, alert: 1}], running: "
    "{indicator: acceleration_rms_m_s2, threshold: 0.5}, baselines: {learn_s: 3, file: ''}}, "
    "captures: {interval_s: 2, on_state_change: true, indicator_change_pct: 10, indicators: "
    "[velocity_rms_mm_s, kurtosis]}}";

alarms::MonitoringSettings parse(const std::string& yaml) {
  config::Diagnostics d;
  const auto node = config::load_string(yaml, d);
  auto s = alarms::MonitoringSettings::schema().parse(node, config::Context{d, "settings"});
  if (!s) throw std::runtime_error(d.to_string());
  return *s;
}

void monitor(benchmark::State& state, const char* yaml) {
  const auto s = parse(yaml);
  scenarios::ScenarioSpec spec;
  spec.name = "mine";
  spec.fs2_hz = kFs;
  auto sc = scenarios::Scenario::make(spec);
  // 4 s of signal, replayed with a continuing sample index.
  const std::size_t n = acquisition::kBlockCapacity;
  std::vector<std::vector<double>> blocks(static_cast<std::size_t>(4 * kFs) / n);
  std::vector<double> x1(sc->low_capacity(n));
  for (auto& b : blocks) {
    b.resize(n);
    sc->next(b, {}, {}, x1);
  }
  alarms::ChannelMonitor m(s.indicators, s.alarms, kFs);
  std::optional<alarms::CaptureTriggers> triggers;
  if (s.captures) triggers.emplace(*s.captures, m.indicator_names());
  outputs::FusedBlock fb;
  fb.count = static_cast<std::uint32_t>(n);
  std::int64_t index = 0;
  std::uint64_t windows = 0;
  std::size_t k = 0;
  for (auto _ : state) {
    const auto& b = blocks[k];
    k = (k + 1) % blocks.size();
    std::copy(b.begin(), b.end(), fb.samples.begin());
    fb.first_index = index;
    index += static_cast<std::int64_t>(n);
    m.on_block(fb, static_cast<double>(index) / kFs);
    const auto w = m.engine().counters().short_windows;
    if (w != windows) {
      windows = w;
      const bool changed = m.take_state_changed();
      (void)m.take_levels_changed();
      if (triggers)
        benchmark::DoNotOptimize(triggers->on_window(m.signal_time_s(), changed, m.values()));
    }
    m.clear_transitions();
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * n));
  state.counters["learnt"] =
      m.learned_count() > 0 && m.learner(0, 0).done() ? 1.0 : 0.0;  // judging was measured too
}

BENCHMARK_CAPTURE(monitor, defaults, "{}")->MinTime(2.0);
BENCHMARK_CAPTURE(monitor, states_baselines_spectral, kFull)->MinTime(2.0);

}  // namespace
