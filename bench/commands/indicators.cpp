// vibfuse-bench indicators: CPU cost of one channel's indicators and alarms at a given rate,
// measured on the thread's CPU clock over a long synthetic signal, and the share of one core
// that N channels need. Usage: vibfuse-bench indicators [--fs HZ] [--seconds S] [--channels N]
//                                                      [--no-envelope] [--all]
// --all runs all N channels' monitors side by side (each block goes to every one), sharing one
// indicators::Workspace and staggered across the hop as in the daemon's monitoring publisher.
#include <time.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "command.hpp"
#include "vibfuse/alarms/monitor.hpp"
#include "vibfuse/indicators/engine.hpp"

namespace {

double thread_cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

int run(const std::vector<std::string>& args) {
  double fs = 51200, seconds = 60;
  int channels = 64;
  bool envelope = true;
  bool all = false;
  bool no_envelope = false;
  CLI::App app{"CPU time of the indicator engine", "vibfuse-bench indicators"};
  app.add_option("--fs", fs, "sample rate, Hz")->check(CLI::PositiveNumber);
  app.add_option("--seconds", seconds, "signal per channel, s")->check(CLI::PositiveNumber);
  app.add_option("--channels", channels, "monitors with --all")->check(CLI::PositiveNumber);
  app.add_flag("--no-envelope", no_envelope, "without the envelope spectrum");
  app.add_flag("--all", all, "the channels side by side (caches shared)");
  if (const int rc = vibfuse::bench::parse_args(app, args); rc >= 0) return rc;
  envelope = !no_envelope;
  vibfuse::indicators::IndicatorSettings s;
  s.shaft_speed_hz = 24.7;
  vibfuse::indicators::BandSettings b1;
  b1.name = "x1";
  b1.low_order = 0.8;
  b1.high_order = 1.2;
  vibfuse::indicators::BandSettings b2;
  b2.name = "mesh";
  b2.low_hz = 900;
  b2.high_hz = 1300;
  s.bands = {b1, b2};
  if (envelope) {
    s.envelope.enabled = true;
    s.envelope.low_hz = 2000;
    s.envelope.high_hz = std::min(10000.0, 0.4 * fs);
    vibfuse::indicators::BearingSettings br;
    br.balls = 9;
    br.ball_diameter_mm = 7.94;
    br.pitch_diameter_mm = 39.04;
    s.envelope.bearing = br;
  }
  vibfuse::alarms::AlarmsSettings a;
  std::vector<vibfuse::alarms::ChannelMonitor> monitors;
  // As the monitoring publisher builds them: one shared workspace, channel c at phase c/N.
  const auto ws = std::make_shared<vibfuse::indicators::Workspace>();
  const int n_mon = all ? channels : 1;
  for (int c = 0; c < n_mon; ++c) {
    monitors.emplace_back(s, a, fs,
                          vibfuse::indicators::EngineOptions{
                              ws, static_cast<double>(c) / static_cast<double>(n_mon)});
  }
  const auto& m = monitors.front();

  // A running machine: 1x line, gear mesh, bearing impacts on a resonance, noise.
  const auto total = static_cast<std::int64_t>(seconds * fs);
  std::mt19937_64 rng(1);
  std::normal_distribution<double> noise(0.0, 0.2);
  vibfuse::outputs::FusedBlock blk;
  blk.count = vibfuse::acquisition::kBlockCapacity;
  double cpu = 0;
  std::int64_t done = 0;
  while (done < total) {
    blk.first_index = done;
    for (std::uint32_t i = 0; i < blk.count; ++i) {
      const double t = static_cast<double>(done + i) / fs;
      blk.samples[i] = 2.0 * std::sin(2 * std::numbers::pi * 24.7 * t) +
                       0.5 * std::sin(2 * std::numbers::pi * 1111.0 * t) + noise(rng);
    }
    const double t0 = thread_cpu_s();
    for (auto& mon : monitors) {
      mon.on_block(blk, static_cast<double>(done) / fs);
      mon.clear_transitions();
    }
    cpu += thread_cpu_s() - t0;
    done += blk.count;
  }
  const double signal_s = static_cast<double>(done) / fs;
  const double share = cpu / signal_s / static_cast<double>(monitors.size());
  std::printf(
      "fs %.0f Hz, %.0f s of signal, window %zu samples hop %zu, displacement %zu "
      "samples at %.1f Hz, envelope %s\n",
      fs, signal_s, m.engine().window_samples(), m.engine().hop_samples(),
      m.engine().displacement_window_samples(), m.engine().displacement_rate_hz(),
      envelope ? "on" : "off");
  std::printf(
      "%zu monitor(s) side by side: %.3f s CPU for %.0f s of signal each; per channel "
      "%.2f %% of one core\n",
      monitors.size(), cpu, signal_s, 100 * share);
  std::printf("%d channels: %.1f %% of one core\n", channels, 100 * share * channels);
  return 0;
}

const vibfuse::bench::Registrar reg{
    "indicators", "CPU cost of indicators + alarms per channel (--fs, --channels, --all)", run};

}  // namespace
