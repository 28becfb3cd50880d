// vibfuse-bench paper: reproduces the figures of Wu et al. 2019 Sec. 4 (and runs the same
// figures on the other scenarios) for the faithful chain, the production chain and baselines.
// Definitions of every figure: docs/figures.md.

#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "command.hpp"
#include "vibfuse/fusion/quartz_aided.hpp"
#include "vibfuse/scenarios/eval.hpp"

namespace {

using vibfuse::scenarios::Figures;
using vibfuse::scenarios::Method;

struct Row {
  std::string figure;
  std::string method;
  double band_hz;
  double value;
  std::optional<double> paper;
};

// The paper's claims (Sec. 4 and Table 1), keyed by figure and band. Sec. 5 only claims latency.
std::optional<double> claim(const std::string& scenario, const std::string& method,
                            const std::string& figure, double band) {
  if (method != "faithful") return std::nullopt;
  if (scenario == "paper-sec5") {
    if (figure == "latency_samples") return 1.0;
    return std::nullopt;
  }
  if (scenario != "paper-sec4") return std::nullopt;
  if (figure == "lowband_improvement_db") {
    if (band == 10.0) return 34.0;
    if (band == 50.0) return 34.0;
    if (band == 100.0) return 40.0;
  }
  if (band != 10.0) return std::nullopt;
  if (figure == "rmse") return 0.0342;
  if (figure == "noise_improvement_db") return 9.3;
  if (figure == "latency_samples") return 1.0;
  return std::nullopt;
}

std::string num(double v) {
  return vibfuse::bench::json_number(v);
}

int run(const std::vector<std::string>& args) {
  bool json = false;
  int seeds = 5;
  double duration_s = 0.0;
  std::string scenario = "paper-sec4";
  std::string observation;  // empty: each method's own (docs/figures.md)
  CLI::App app{"the paper's section 4 comparison", "vibfuse-bench paper"};
  app.add_flag("--json", json, "JSON output");
  app.add_option("--seeds", seeds, "noise seeds")->check(CLI::PositiveNumber);
  app.add_option("--duration", duration_s, "signal, s (default: the scenario's)")
      ->check(CLI::PositiveNumber);
  app.add_option("--scenario", scenario, "scenario name");
  app.add_option("--vibfuse-observation", observation, "window or point")
      ->check(CLI::IsMember({"window", "point"}));
  if (const int rc = vibfuse::bench::parse_args(app, args); rc >= 0) return rc;
  vibfuse::scenarios::ScenarioSpec base;
  base.name = scenario;
  base.duration_s = duration_s;
  std::vector<double> bands;
  if (scenario == "paper-sec4") {
    bands = {10.0, 50.0, 100.0};
  } else {
    bands = {vibfuse::scenarios::Scenario::make(base)->info().band_hz};
  }

  const auto methods = vibfuse::scenarios::all_methods();
  std::vector<Row> rows;
  double used_duration = 0.0;
  // Every (band, method, seed) run is independent: two worker threads (the machine's cores)
  // take them in order; results land in their own slot, so no locking is needed.
  struct Job {
    double band;
    Method method;
    int seed;
    Figures result;
  };
  std::vector<Job> jobs;
  for (double band : bands) {
    for (Method m : methods) {
      for (int s = 0; s < seeds; ++s) jobs.push_back(Job{band, m, s + 1, {}});
    }
  }
  std::atomic<std::size_t> next_job{0};
  auto worker = [&] {
    for (std::size_t j = next_job++; j < jobs.size(); j = next_job++) {
      auto spec = base;
      spec.band_hz = jobs[j].band;
      spec.seed = static_cast<std::uint64_t>(jobs[j].seed);
      std::optional<vibfuse::fusion::ChannelParams> params;
      if (!observation.empty() && jobs[j].method == Method::vibfuse) {
        // The stage-1 observation of the production method only, to compare the two designs.
        params = vibfuse::scenarios::method_params(
            Method::vibfuse, vibfuse::scenarios::Scenario::make(spec)->info());
        params->drift.observation = observation == "point"
                                        ? vibfuse::fusion::DriftObservation::point
                                        : vibfuse::fusion::DriftObservation::window;
      }
      jobs[j].result =
          vibfuse::scenarios::figures(vibfuse::scenarios::run_method(jobs[j].method, spec, params));
    }
  };
  {
    std::jthread second(worker);
    worker();
  }
  for (std::size_t j0 = 0; j0 < jobs.size(); j0 += static_cast<std::size_t>(seeds)) {
    std::map<std::string, double> acc;
    for (std::size_t j = j0; j < j0 + static_cast<std::size_t>(seeds); ++j) {
      const Figures& f = jobs[j].result;
      acc["rmse"] += f.rmse;
      acc["noise_improvement_db"] += f.noise_improvement_db;
      acc["latency_samples"] += f.latency_samples;
      acc["lowband_improvement_db"] += f.lowband_improvement_db;
      acc["lowband_vs_noise_floor_db"] += f.lowband_vs_noise_floor_db;
      acc["drift_coeff_max_rel_error"] += f.drift_coeff_max_rel_error;
      acc["drift_residual_db"] += f.drift_residual_db;
    }
    const std::string method = vibfuse::scenarios::method_name(jobs[j0].method);
    for (const char* fig :
         {"rmse", "noise_improvement_db", "latency_samples", "lowband_improvement_db",
          "lowband_vs_noise_floor_db", "drift_coeff_max_rel_error", "drift_residual_db"}) {
      const double v = acc[fig] / seeds;
      if (std::isnan(v)) continue;  // the figure does not apply to this method
      rows.push_back(
          Row{fig, method, jobs[j0].band, v, claim(scenario, method, fig, jobs[j0].band)});
    }
  }
  {
    auto spec = base;
    spec.band_hz = bands.front();
    used_duration = vibfuse::scenarios::Scenario::make(spec)->info().duration_s;
  }
  // Reference rows (docs/figures.md, "bounds"): the non-causal Wiener bound from the scenario's
  // known spectra, and the causal error the joint denoiser's own model predicts for itself.
  if (scenario == "paper-sec4") {
    for (double band : bands) {
      auto spec = base;
      spec.band_hz = band;
      const auto info = vibfuse::scenarios::Scenario::make(spec)->info();
      rows.push_back(Row{"rmse", "bound_wiener", band, vibfuse::scenarios::wiener_bound_rmse(info),
                         std::nullopt});
      const auto p = vibfuse::scenarios::method_params(Method::vibfuse, info);
      const double var1 = p.drift.observation_var - p.denoise.measurement_var;
      rows.push_back(
          Row{"rmse", "bound_causal_model", band,
              std::sqrt(vibfuse::fusion::detail::make_quartz_aided(p, var1)->model_error_var()),
              std::nullopt});
      // The fixed-lag smoother's own predicted error at vibfuse_lag's lag (same model).
      const auto pl = vibfuse::scenarios::method_params(Method::vibfuse_lag, info);
      const auto lag = std::llround(pl.lag_s * pl.fs2_hz);
      std::size_t ring = 1;
      while (ring <= static_cast<std::size_t>(lag)) ring <<= 1;
      rows.push_back(Row{
          "rmse", "bound_lag_model", band,
          std::sqrt(
              vibfuse::fusion::detail::make_quartz_aided(pl, var1, lag, ring)->model_error_var()),
          std::nullopt});
      // The linear-optimal estimators for the scenario's statistics (docs/figures.md): a random
      // tone set with uniform frequencies is, over seeds, a stationary signal of flat spectrum
      // on (0, band] (RMS 1), the limit of a Butterworth spectrum as its order grows. Kalman
      // filter (lag 0) and fixed-lag smoother (vibfuse_lag's lag) with the Butterworth model of
      // orders 8 / 12 / 16: the rows show the convergence towards the flat band's bound (an
      // order whose periodic Riccati iteration does not converge in double is left out).
      for (const int order : {8, 12, 16}) {
        const auto m = vibfuse::fusion::detail::band_signal_model(order, 0.0, band, 1.0, p.fs2_hz);
        const double v2 = p.denoise.measurement_var;
        const std::string suffix = "_butter" + std::to_string(order);
        for (const std::int64_t l : {std::int64_t{0}, std::int64_t{lag}}) {
          try {
            const auto d = vibfuse::fusion::detail::make_quartz_aided_model(m, v2, var1, p.ratio, l,
                                                                            l > 0 ? ring : 0);
            rows.push_back(Row{"rmse", (l > 0 ? "bound_lag" : "bound_causal") + suffix, band,
                               std::sqrt(d->model_error_var()), std::nullopt});
          } catch (const std::invalid_argument&) {
            // not converged at this order: no row
          }
        }
      }
    }
  }

  // The targets of the brief, checked here so a regression is visible in the bench output.
  auto find = [&](const std::string& fig, const std::string& method, double band) {
    for (const auto& r : rows) {
      if (r.figure == fig && r.method == method && r.band_hz == band) return r.value;
    }
    return std::nan("");
  };
  struct Check {
    std::string name;
    bool pass;
    std::string detail;
  };
  std::vector<Check> checks;
  if (scenario == "paper-sec4") {
    const double f10 = find("rmse", "faithful", 10.0);
    checks.push_back(
        {"faithful_rmse_10hz_within_10pct_of_0.0342", std::abs(f10 / 0.0342 - 1.0) <= 0.10,
         "faithful " + num(f10) + " vs 0.0342 (" + num(100.0 * (f10 / 0.0342 - 1.0)) + " %)"});
  }
  for (double band : bands) {
    const double ratio = find("rmse", "faithful", band) / find("rmse", "vibfuse", band);
    checks.push_back({"vibfuse_rmse_1.5x_below_faithful_" + num(band) + "hz", ratio >= 1.5,
                      "faithful/vibfuse = " + num(ratio)});
    const double floor_db = find("lowband_vs_noise_floor_db", "vibfuse", band);
    checks.push_back({"vibfuse_lowband_vs_noise_floor_le_6db_" + num(band) + "hz", floor_db <= 6.0,
                      num(floor_db) + " dB"});
    const double resid_db = find("drift_residual_db", "vibfuse", band);
    checks.push_back({"vibfuse_drift_residual_below_sensor2_noise_" + num(band) + "hz",
                      resid_db < 0.0, num(resid_db) + " dB re sigma2"});
  }

  if (json) {
    std::printf("{\"scenario\": \"%s\", \"duration_s\": %s, \"seeds\": %d, \"rows\": [",
                scenario.c_str(), num(used_duration).c_str(), seeds);
    for (std::size_t i = 0; i < rows.size(); ++i) {
      const auto& r = rows[i];
      std::printf(
          "%s\n  {\"figure\": \"%s\", \"method\": \"%s\", \"band_hz\": %s, \"value\": %s, "
          "\"paper\": %s}",
          i ? "," : "", r.figure.c_str(), r.method.c_str(), num(r.band_hz).c_str(),
          num(r.value).c_str(), r.paper ? num(*r.paper).c_str() : "null");
    }
    std::printf("],\n \"checks\": [");
    for (std::size_t i = 0; i < checks.size(); ++i) {
      std::printf("%s\n  {\"name\": \"%s\", \"pass\": %s, \"detail\": \"%s\"}", i ? "," : "",
                  checks[i].name.c_str(), checks[i].pass ? "true" : "false",
                  checks[i].detail.c_str());
    }
    std::printf("]}\n");
    return 0;
  }
  std::printf("scenario %s, %s s, mean of %d seeds (docs/figures.md)\n", scenario.c_str(),
              num(used_duration).c_str(), seeds);
  std::printf("%-27s %-14s %8s %12s %10s %s\n", "figure", "method", "band_Hz", "value", "paper",
              "difference");
  for (const auto& r : rows) {
    std::string diff;
    if (r.paper) {
      const bool db = r.figure.ends_with("_db") || r.figure == "latency_samples";
      diff = db ? num(r.value - *r.paper) + (r.figure == "latency_samples" ? " samples" : " dB")
                : num(100.0 * (r.value / *r.paper - 1.0)) + " %";
    }
    std::printf("%-27s %-14s %8s %12s %10s %s\n", r.figure.c_str(), r.method.c_str(),
                num(r.band_hz).c_str(), num(r.value).c_str(), r.paper ? num(*r.paper).c_str() : "-",
                diff.c_str());
  }
  std::printf("\nchecks:\n");
  for (const auto& c : checks) {
    std::printf("  %-4s %s: %s\n", c.pass ? "PASS" : "FAIL", c.name.c_str(), c.detail.c_str());
  }
  return 0;
}

const vibfuse::bench::Registrar reg{
    "paper",
    "paper figures: faithful vs production vs baselines [--json --seeds N --duration S "
    "--scenario paper-sec4|paper-sec5|mine --vibfuse-observation window|point]",
    run};

}  // namespace
