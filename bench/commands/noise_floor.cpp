// vibfuse-bench noise-floor: the fused error PSD per band against the piezo's floor, the quartz's
// floor referred to the input through its roll-off, and their optimal per-bin combination
// (docs/figures.md, "noise-floor"). With --json it also writes the spectra on a log grid for
// tools/plot_fusion.py.

#include <algorithm>
#include <atomic>
#include <cmath>
#include <complex>
#include <cstdio>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "command.hpp"
#include "vibfuse/fusion/stages.hpp"
#include "vibfuse/scenarios/eval.hpp"

namespace {

namespace sc = vibfuse::scenarios;
namespace fu = vibfuse::fusion;

std::string num(double v) {
  return vibfuse::bench::json_number(v);
}

/// |Hq(f)|^2 of the quartz model (1 when flat), by evaluating the sections on the unit circle.
double quartz_gain2(const sc::ScenarioInfo& info, double f) {
  if (info.quartz_corner_hz <= 0.0) return 1.0;
  const auto sos = fu::butterworth_lowpass(2, info.quartz_corner_hz, info.fs2_hz);
  const std::complex<double> z1 = std::polar(1.0, -2.0 * std::numbers::pi * f / info.fs2_hz);
  const auto& b = sos[0];
  const std::complex<double> h =
      (b.b0 + b.b1 * z1 + b.b2 * z1 * z1) / (1.0 + b.a1 * z1 + b.a2 * z1 * z1);
  return std::norm(h);
}

struct Band {
  double lo, hi;
};

int run(const std::vector<std::string>& args) {
  bool json = false;
  double duration_s = 120.0;
  CLI::App app{"fused error PSD per band on mine", "vibfuse-bench noise-floor"};
  app.add_flag("--json", json, "JSON output");
  app.add_option("--duration", duration_s, "signal, s (>= 30)")->check(CLI::Range(30.0, 1e7));
  if (const int rc = vibfuse::bench::parse_args(app, args); rc >= 0) return rc;
  // `mine` as generated (lines, impacts, thermal drift), and the same sensors with no vibration
  // (white noise and drift only), where the error is all noise.
  struct Case {
    std::string name;
    double signal_scale;
  };
  const std::vector<Case> cases = {{"mine", 1.0}, {"mine-noise-only", 0.0}};
  const std::vector<sc::Method> methods = {sc::Method::two_stage, sc::Method::vibfuse,
                                           sc::Method::vibfuse_lag};
  struct Job {
    std::size_t c;
    sc::Method m;
    std::vector<double> psd;
    sc::ScenarioInfo info;
  };
  std::vector<Job> jobs;
  for (std::size_t c = 0; c < cases.size(); ++c) {
    for (auto m : methods) jobs.push_back({c, m, {}, {}});
  }
  constexpr std::size_t kNfft = 1U << 18;  // 0.098 Hz bins at 25.6 kHz
  std::atomic<std::size_t> next{0};
  auto worker = [&] {
    for (std::size_t j = next++; j < jobs.size(); j = next++) {
      sc::ScenarioSpec spec;
      spec.name = "mine";
      spec.duration_s = duration_s;
      spec.signal_scale = cases[jobs[j].c].signal_scale;
      const sc::Trace t = sc::run_method(jobs[j].m, spec);
      std::vector<double> err(t.output.size());
      // The first 10 s are the drift filter's convergence, not its steady state.
      const auto skip = static_cast<std::size_t>(10.0 * t.info.fs2_hz);
      for (std::size_t i = 0; i < err.size(); ++i) err[i] = t.output[i] - t.truth[i];
      jobs[j].psd = sc::welch_psd(std::span(err).subspan(skip), t.info.fs2_hz, kNfft);
      jobs[j].info = t.info;
    }
  };
  {
    std::jthread second(worker);
    worker();
  }
  const sc::ScenarioInfo& info = jobs.front().info;
  const double fs2 = info.fs2_hz;
  const double df = fs2 / static_cast<double>(kNfft);
  const double sp = 2.0 * info.noise2_std * info.noise2_std / fs2;  // one-sided, unit^2/Hz
  auto quartz_floor = [&](double f) {
    if (f >= 0.5 * info.fs1_hz) return std::numeric_limits<double>::infinity();
    return 2.0 * info.noise1_std * info.noise1_std / info.fs1_hz / quartz_gain2(info, f);
  };
  auto combined = [&](double f) { return 1.0 / (1.0 / sp + 1.0 / quartz_floor(f)); };
  const std::vector<Band> bands = {{0.1, 1},  {1, 10},     {10, 40},         {40, 80},
                                   {80, 300}, {300, 1000}, {1000, 0.5 * fs2}};
  auto band_mean = [&](const auto& fn, Band b) {
    double s = 0.0;
    int n = 0;
    for (std::size_t k = 1; k < kNfft / 2; ++k) {
      const double f = static_cast<double>(k) * df;
      if (f < b.lo || f >= b.hi) continue;
      s += fn(k, f);
      ++n;
    }
    return s / n;
  };
  auto db = [](double x) { return 10.0 * std::log10(x); };

  if (!json) {
    std::printf(
        "noise-floor: mine, %s s (first 10 s dropped), Welch %zu-point Hann, "
        "dB of the fused error PSD re the optimal combination / re the piezo floor\n",
        num(duration_s).c_str(), kNfft);
  } else {
    std::printf("{\"duration_s\": %s, \"fs2_hz\": %s, \"fs1_hz\": %s, \"cases\": [",
                num(duration_s).c_str(), num(fs2).c_str(), num(info.fs1_hz).c_str());
  }
  for (std::size_t c = 0; c < cases.size(); ++c) {
    if (json)
      std::printf("%s\n {\"case\": \"%s\", \"methods\": [", c ? "," : "", cases[c].name.c_str());
    if (!json) {
      std::printf("\n%s\n%-12s", cases[c].name.c_str(), "band_Hz");
      for (const Band& b : bands) std::printf(" %14s", (num(b.lo) + "-" + num(b.hi)).c_str());
      std::printf("\n");
    }
    bool first = true;
    for (const Job& jb : jobs) {
      if (jb.c != c) continue;
      const std::string name = sc::method_name(jb.m);
      if (json) {
        std::printf("%s\n  {\"method\": \"%s\", \"bands\": [", first ? "" : ",", name.c_str());
      } else {
        std::printf("%-12s", name.c_str());
      }
      for (std::size_t bi = 0; bi < bands.size(); ++bi) {
        const double e = band_mean([&](std::size_t k, double) { return jb.psd[k]; }, bands[bi]);
        const double opt = band_mean([&](std::size_t, double f) { return combined(f); }, bands[bi]);
        if (json) {
          std::printf(
              "%s{\"lo_hz\": %s, \"hi_hz\": %s, \"re_combination_db\": %s, "
              "\"re_piezo_db\": %s}",
              bi ? ", " : "", num(bands[bi].lo).c_str(), num(bands[bi].hi).c_str(),
              num(db(e / opt)).c_str(), num(db(e / sp)).c_str());
        } else {
          std::printf(" %6.2f / %5.2f", db(e / opt), db(e / sp));
        }
      }
      if (json) {
        // The spectrum on a log grid of 200 points, 0.1 Hz .. fs2/2, for the plots.
        std::printf("], \"freq_hz\": [");
        const int pts = 200;
        std::vector<double> fk, pk;
        for (int i = 0; i < pts; ++i) {
          const double f = 0.1 * std::pow(0.5 * fs2 / 0.1, static_cast<double>(i) / (pts - 1));
          const auto k = std::min<std::size_t>(kNfft / 2, static_cast<std::size_t>(f / df));
          // Mean over the bins of this grid cell so the plotted curve is not a single bin.
          const double f_next =
              0.1 * std::pow(0.5 * fs2 / 0.1, static_cast<double>(i + 1) / (pts - 1));
          const auto k_end =
              std::clamp<std::size_t>(static_cast<std::size_t>(f_next / df), k + 1, kNfft / 2 + 1);
          double s = 0.0;
          for (std::size_t q = k; q < k_end; ++q) s += jb.psd[q];
          fk.push_back(f);
          pk.push_back(s / static_cast<double>(k_end - k));
        }
        for (int i = 0; i < pts; ++i) std::printf("%s%s", i ? ", " : "", num(fk[i]).c_str());
        std::printf("], \"error_psd\": [");
        for (int i = 0; i < pts; ++i) std::printf("%s%s", i ? ", " : "", num(pk[i]).c_str());
        std::printf("], \"piezo_floor\": %s, \"quartz_floor\": [", num(sp).c_str());
        for (int i = 0; i < pts; ++i)
          std::printf("%s%s", i ? ", " : "", num(quartz_floor(fk[i])).c_str());
        std::printf("], \"combination\": [");
        for (int i = 0; i < pts; ++i)
          std::printf("%s%s", i ? ", " : "", num(combined(fk[i])).c_str());
        std::printf("]}");
      } else {
        std::printf("\n");
      }
      first = false;
    }
    if (json) std::printf("]}");
  }
  if (json) std::printf("]}\n");
  return 0;
}

const vibfuse::bench::Registrar reg{
    "noise-floor",
    "fused error PSD per band vs the piezo floor, the referred quartz floor and their "
    "combination, on mine [--json --duration S]",
    run};

}  // namespace
