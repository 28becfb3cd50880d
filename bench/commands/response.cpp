// vibfuse-bench response: gain and delay of the fusion chains for sine inputs with drift present,
// by a least-squares sine fit to the steady-state output (docs/figures.md, "response").

#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <vector>

#include "command.hpp"
#include "vibfuse/scenarios/eval.hpp"

namespace {

namespace fu = vibfuse::fusion;
namespace sc = vibfuse::scenarios;

struct Chain {
  std::string name;
  std::string settings;
  fu::ChannelParams params;
  sc::ResponseDrive drive;
  std::vector<sc::ResponsePoint> points;
};

std::string num(double v) {
  return vibfuse::bench::json_number(v);
}

int run(const std::vector<std::string>& args) {
  bool json = false;
  int points = 30;
  CLI::App app{"fused amplitude and phase response", "vibfuse-bench response"};
  app.add_flag("--json", json, "JSON output");
  app.add_option("--points", points, "frequencies (>= 2)")->check(CLI::Range(2, 100000));
  if (const int rc = vibfuse::bench::parse_args(app, args); rc >= 0) return rc;

  std::vector<Chain> chains;
  // Thermal drift of the `mine` scenario's shape, with a 60 s time constant so that it still
  // moves during the measurement: 0.8 (1 - exp(-t / 60 s)).
  sc::ResponseDrive thermal;
  thermal.drift_exp_c1 = 0.8;
  thermal.drift_exp_t_s = 60.0;
  for (double fs2 : {25600.0, 51200.0}) {
    Chain c;
    c.name = fs2 == 25600.0 ? "vibfuse" : "vibfuse-51k";
    c.settings =
        "production defaults (ChannelParams{}: joint, causal, whole band), fs2 = " + num(fs2) +
        " Hz, r = 128";
    c.params.fs2_hz = fs2;
    c.drive = thermal;
    chains.push_back(c);
  }
  {
    Chain c;
    c.name = "vibfuse-lag";
    c.settings =
        "joint, lag_s = 0.02 (512 samples), quartz 2nd-order 50 Hz roll-off modelled, fs2 = "
        "25600 Hz, r = 128 (the mine example)";
    c.params.lag_s = 0.02;
    c.params.drift.quartz_corner_hz = 50.0;
    c.drive = thermal;
    chains.push_back(c);
  }
  for (double lag_s : {0.0, 0.02}) {
    // The band-limited case: flat quartz, a 1 kHz band, the quartz-aided denoiser (causal) or
    // its fixed-lag smoother.
    Chain c;
    c.name = lag_s > 0.0 ? "vibfuse-band-lag" : "vibfuse-band";
    c.settings = std::string("joint, flat quartz, signal_bandwidth_hz = 1000, ") +
                 (lag_s > 0.0 ? "lag_s = 0.02 (512 samples)" : "causal") +
                 ", default noise (sigma1^2 = 1e-4, sigma2^2 = 1e-2), fs2 = 25600 Hz, r = 128";
    c.params.lag_s = lag_s;
    c.params.denoise.signal_bandwidth_hz = 1000.0;
    c.drive = thermal;
    chains.push_back(c);
  }
  {
    Chain c;
    c.name = "two_stage-1k";
    c.settings =
        "the previous production chain: two_stage, signal_bandwidth_hz = 1000, fs2 = "
        "25600 Hz, r = 128";
    c.params.method = fu::FusionMethod::two_stage;
    c.params.denoise.signal_bandwidth_hz = 1000.0;
    c.drive = thermal;
    chains.push_back(c);
  }
  {
    Chain c;
    c.name = "faithful";
    c.settings =
        "paper Sec. 5: fs2 = 1000 Hz, r = 10, q = 4, Q1 = 1e-6, R1 = 0.11, p = 2, "
        "measurement var 1e-2, prediction-error var 1e-4";
    c.params.fs2_hz = 1000.0;
    c.params.ratio = 10;
    c.params.drift.method = fu::DriftMethod::faithful;
    c.params.drift.observation = fu::DriftObservation::point;
    c.params.drift.order_q = 4;
    c.params.drift.faithful_q1 = 1e-6;
    c.params.drift.observation_var = 0.11;
    c.params.denoise.method = fu::DenoiseMethod::faithful_window;
    c.params.denoise.order_p = 2;
    c.params.denoise.measurement_var = 1e-2;
    c.params.denoise.faithful_process_var = 1e-4;
    c.drive.drift_lin = 2.2;  // Sec. 5: about 2.2 g/s
    chains.push_back(c);
  }
  for (Chain& c : chains) {
    const double f_lo = 0.01;
    const double f_hi = 0.45 * c.params.fs2_hz;
    for (int i = 0; i < points; ++i) {
      const double f = f_lo * std::pow(f_hi / f_lo, static_cast<double>(i) / (points - 1));
      c.points.push_back(sc::measure_response(c.params, f, c.drive));
    }
  }

  if (json) {
    std::printf("{\"chains\": [");
    for (std::size_t ci = 0; ci < chains.size(); ++ci) {
      const Chain& c = chains[ci];
      std::printf(
          "%s\n {\"name\": \"%s\", \"settings\": \"%s\", \"fs2_hz\": %s, \"ratio\": %d, "
          "\"points\": [",
          ci ? "," : "", c.name.c_str(), c.settings.c_str(), num(c.params.fs2_hz).c_str(),
          c.params.ratio);
      for (std::size_t i = 0; i < c.points.size(); ++i) {
        const auto& p = c.points[i];
        std::printf("%s\n  {\"freq_hz\": %s, \"gain_db\": %s, \"delay_samples\": %s}", i ? "," : "",
                    num(p.freq_hz).c_str(), num(p.gain_db).c_str(), num(p.delay_samples).c_str());
      }
      std::printf("]}");
    }
    std::printf("]}\n");
    return 0;
  }
  for (const Chain& c : chains) {
    std::printf("%s: %s\n%12s %10s %14s\n", c.name.c_str(), c.settings.c_str(), "freq_Hz",
                "gain_dB", "delay_samples");
    for (const auto& p : c.points) {
      std::printf("%12s %10.3f %14.3f\n", num(p.freq_hz).c_str(), p.gain_db, p.delay_samples);
    }
    std::printf("\n");
  }
  return 0;
}

const vibfuse::bench::Registrar reg{
    "response",
    "gain and delay vs frequency of the production (causal, lagged) and faithful chains "
    "[--json --points N]",
    run};

}  // namespace
