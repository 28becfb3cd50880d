// vibfuse-bench soak: the real daemon pipeline (daemon::Daemon, the class vibfused runs) in this
// process, with the `monitoring` and `recorder` publishers, on simulated `mine` channels replayed
// at maximum speed for days of signal time, sampled every simulated hour (--period-s): RSS, open
// fds, the drift estimate's error against the scenario's known drift, alarm rises (every one a
// false positive: `mine` has no deliberate fault) and the recorder's bytes on disk against its
// retention budgets. Exits 1 when a check fails (thresholds in --help and bench/RESULTS.md).
//
// In-process rather than the vibfused binary with a generated config: a probe publisher
// (soak_probe.hpp) sees every fused block's drift estimate and the publishers' event bus directly,
// with no client of the HTTP API whose own reconnects and buffers would be in the figures; the
// process's RSS and fds are the daemon's plus the probe's fixed arrays (a few KiB).
//
// Sources run in `scenario` mode (generated live, never looped: `precomputed` would repeat its
// drift every loop), one per channel. At the scenario's 25.6 kHz a day of two channels is
// 4.4e9 samples; --rate lowers fs2 (ratio 128 kept, quartz corner fs1/4, so the scenario is the
// same mill sampled slower; `mine` needs fs2 > 10 kHz): what a soak checks depends on signal
// time (drift, retention, alarm timers, memory and fds over days), not on the sample rate.
// Over 400 lines: the generated configuration, the sampling loop, the checks and the two report
// formats are one measurement.
#ifdef VIBFUSE_BENCH_HAVE_ENGINE
#include <prometheus/metric_family.h>
#include <prometheus/registry.h>
#include <unistd.h>

#include <csignal>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <thread>

#include "command.hpp"
#include "publisher_counters.hpp"
#include "soak_probe.hpp"
#include "vibfuse/daemon/config.hpp"
#include "vibfuse/daemon/daemon.hpp"
#include "vibfuse/daemon/notify.hpp"
#include "vibfuse/scenarios/scenario.hpp"

namespace {

using namespace vibfuse;
namespace fs = std::filesystem;
using bench::soak::ProbeShared;

/// Set by SIGINT / SIGTERM: stop early and report the periods sampled so far (the run then
/// fails its `complete` check).
volatile std::sig_atomic_t g_interrupted = 0;
extern "C" void on_interrupt(int) {
  g_interrupted = 1;
}

/// The run's parameters (command-line options). Plain data.
struct Options {
  double days = 30.0;
  double hours = 0.0;  ///< when > 0, replaces days
  int channels = 2;
  double rate_hz = 25600.0;
  double period_s = 3600.0;
  double warmup_s = 7200.0;
  std::string speed = "max";
  double rss_tolerance_mib = 8.0;
  int fd_tolerance = 2;
  double drift_max_m_s2 = 0.005;
  long long rotate_bytes = 16LL << 20;
  long long retention_bytes = 128LL << 20;
  long long event_retention_bytes = 8LL << 20;
  double capture_interval_s = 3600.0;
  int publisher_queue = 4096;
  std::string dir;
  bool keep = false;
  bool json = false;
  [[nodiscard]] double seconds() const { return hours > 0 ? hours * 3600.0 : days * 86400.0; }
};

std::string make_config(const Options& o, const std::string& dir) {
  const int ratio = 128;
  const std::string fs = std::to_string(o.rate_hz);
  const std::string fs1 = std::to_string(o.rate_hz / ratio);
  std::string s = "sources:\n";
  // Endless sources (duration_s 0), stopped once the last period is sampled: a source that had
  // played its duration while another channel was still behind stalled its stream for seconds
  // of wall time and raised stream_stalled before the last sample (4-day run, bench/RESULTS.md).
  for (int c = 0; c < o.channels; ++c) {  // one per channel: the generators run in parallel
    s += "  - name: sim" + std::to_string(c) +
         "\n    type: simulated\n    settings:\n      mode: scenario\n      speed: " + o.speed +
         "\n      block_period_s: " + std::to_string(acquisition::kBlockCapacity / o.rate_hz) +
         "\n      duration_s: 0" + "\n      channels:\n        - {piezo_stream: p" +
         std::to_string(c) + ", quartz_stream: q" + std::to_string(c) +
         ", scenario: {name: mine, seed: " + std::to_string(11 + c) + ", fs2_hz: " + fs +
         ", ratio: " + std::to_string(ratio) + "}}\n";
  }
  s += "streams:\n";
  for (int c = 0; c < o.channels; ++c) {
    s += "  - {name: p" + std::to_string(c) + ", unit: m/s2, rate_hz: " + fs +
         ", queue_blocks: 64}\n  - {name: q" + std::to_string(c) + ", unit: m/s2, rate_hz: " + fs1 +
         "}\n";
  }
  // config/examples/mine.yaml's fusion (joint, 20 ms lag, the noise variances of `mine`), with
  // the quartz corner the scenario has at this rate (fs1 / 4); the lag is a whole number of
  // samples (fusion requires it), printed exactly.
  char lag_s[32];
  std::snprintf(lag_s, sizeof lag_s, "%.17g", std::round(0.02 * o.rate_hz) / o.rate_hz);
  s += "channels:\n";
  for (int c = 0; c < o.channels; ++c) {
    s += "  - {name: mill1-" + std::to_string(c) + ", high: p" + std::to_string(c) + ", low: q" +
         std::to_string(c) + ", ratio: " + std::to_string(ratio) +
         ", max_low_delay_s: 0.5, labels: {machine: mill1},\n"
         "     fusion: {method: joint, lag_s: " +
         lag_s + ", drift: {quartz_corner_hz: " + std::to_string(o.rate_hz / ratio / 4) +
         ", quartz_order: 2, observation_var: 9.09e-4}, denoise: {measurement_var: 9.0e-4}}}\n";
  }
  // At max speed the fusion thread runs as fast as the sources (8 800 blocks/s at 2 x 10.24 kHz
  // on this machine): 4096 blocks are 0.47 s of a publisher being descheduled on a loaded
  // machine, where 1024 (`bench daemon`) dropped blocks (RESULTS.md, "Soak").
  const std::string q = "queue_blocks: " + std::to_string(o.publisher_queue);
  s += "http: {listen: \"127.0.0.1:0\"}\noutputs:\n  metrics: {window_s: 1.0}\n  publishers:\n";
  s += "    - {name: probe, type: soak-probe, " + q + "}\n";
  s += "    - {name: monitor, type: monitoring, " + q +
       ", settings: {captures: {interval_s: " + std::to_string(o.capture_interval_s) + "}}}\n";
  s += "    - {name: recorder, type: recorder, " + q + ",\n       settings: {dir: \"" + dir +
       "\", continuous: true, rotate_bytes: " + std::to_string(o.rotate_bytes) +
       ", retention_bytes: " + std::to_string(o.retention_bytes) +
       ", event_retention_bytes: " + std::to_string(o.event_retention_bytes) +
       ", event_pre_s: 2, event_post_s: 3}}\n";
  // Warnings show every alarm transition and recorder trouble as it happens.
  s += "logging: {level: warn}\n";
  return s;
}

/// VmRSS of this process, bytes (0 when unreadable).
double rss_bytes() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6)) * 1024.0;
  }
  return 0.0;
}

int open_fds() {
  int n = 0;
  std::error_code ec;
  for (auto it = fs::directory_iterator("/proc/self/fd", ec); !ec && it != fs::end(it);
       it.increment(ec)) {
    ++n;
  }
  return n - 1;  // the iterator's own descriptor
}

/// Bytes of the recorder's continuous files (DIR/*) and event captures (DIR/events/*).
struct Disk {
  double continuous = 0.0;
  double events = 0.0;
  double largest_event = 0.0;  ///< largest capture WAV + its sidecar, bytes
  int files = 0;
};

/// A file's size, 0 when it is gone: retention deletes files while the directory is listed
/// (its error code is the file's own, so a vanished file never ends the listing early).
double size_or_zero(const fs::path& p) {
  std::error_code ec;
  const auto n = fs::file_size(p, ec);
  return ec ? 0.0 : static_cast<double>(n);
}

Disk disk_use(const fs::path& dir) {
  Disk d;
  std::error_code ec;
  for (auto it = fs::directory_iterator(dir, ec); !ec && it != fs::end(it); it.increment(ec)) {
    std::error_code type_ec;
    if (it->is_regular_file(type_ec)) {
      d.continuous += size_or_zero(it->path());
      ++d.files;
    }
  }
  ec.clear();
  for (auto it = fs::directory_iterator(dir / "events", ec); !ec && it != fs::end(it);
       it.increment(ec)) {
    std::error_code type_ec;
    if (!it->is_regular_file(type_ec)) continue;
    const double size = size_or_zero(it->path());
    d.events += size;
    ++d.files;
    if (it->path().extension() == ".wav") {
      fs::path side = it->path();
      side.replace_extension(".json");
      d.largest_event = std::max(d.largest_event, size + size_or_zero(side));
    }
  }
  return d;
}

/// One row of the report: the state at the end of a sample period. Plain data.
struct Sample {
  std::size_t period = 0;  ///< 1-based
  double wall_s = 0.0;
  double rss = 0.0;  ///< bytes
  int fds = 0;
  double drift_rms = 0.0;  ///< m/s^2
  double drift_max = 0.0;  ///< m/s^2
  std::uint64_t blocks = 0;
  std::uint64_t fused = 0;  ///< samples of all channels in the period
  std::uint64_t flagged = 0;
  std::uint64_t alarms = 0;  ///< vibration + health rises so far
  std::uint64_t captures = 0;
  Disk disk;      ///< at the sample
  Disk disk_max;  ///< the largest seen during the period (polled every 50 ms)
};

/// A counter family's total over all its series in the daemon's registry.
double counter_total(prometheus::Registry& reg, const std::string& family) {
  double v = 0.0;
  for (const auto& f : reg.Collect()) {
    if (f.name != family) continue;
    for (const auto& m : f.metric) v += m.counter.value;
  }
  return v;
}

/// A named check and its verdict.
struct Check {
  std::string name;
  bool ok = true;
  double value = 0.0;
  double limit = 0.0;
  std::string what;
};

int run(const std::vector<std::string>& args) {
  Options o;
  CLI::App app{
      "soak: the real daemon pipeline (monitoring + recorder publishers) on simulated `mine` "
      "channels at maximum speed for days of signal time; samples RSS, fds, drift error, false "
      "alarms and recorder disk use every --period-s of signal. Exit 1 when a check fails: RSS "
      "growth after warm-up > --rss-tolerance-mib, fd growth after warm-up > --fd-tolerance, "
      "any alarm rise (none is expected on `mine`), continuous recordings > retention_bytes + "
      "rotate_bytes (one file) or event captures > event_retention_bytes + the largest capture, "
      "drift error of a period after warm-up > --drift-max-m-s2, or not every sample fused / "
      "handed to every publisher.",
      "vibfuse-bench soak"};
  auto* days = app.add_option("--days", o.days, "simulated days of signal (default 30)")
                   ->check(CLI::PositiveNumber);
  app.add_option("--hours", o.hours, "simulated hours of signal instead of --days")
      ->check(CLI::PositiveNumber)
      ->excludes(days);
  app.add_option("--channels", o.channels, "simulated channels (default 2)")
      ->check(CLI::Range(1, 16));
  app.add_option("--rate", o.rate_hz,
                 "fs2 of each channel, Hz (the scenario's is 25600; lower to fit more days, "
                 "ratio 128 kept; > 10000 for `mine`)")
      ->check(CLI::Range(10001.0, 1e6));
  app.add_option("--period-s", o.period_s, "signal time between samples, s (default 3600)")
      ->check(CLI::Range(10.0, 86400.0));
  app.add_option("--warmup-s", o.warmup_s,
                 "signal time before the RSS, fd and drift checks start, s (default 7200: six "
                 "drift time constants of `mine`); rounded up to whole periods")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--speed", o.speed, "the simulated sources' replay speed (default max)");
  app.add_option("--rss-tolerance-mib", o.rss_tolerance_mib,
                 "RSS growth allowed after warm-up, MiB (default 8)")
      ->check(CLI::PositiveNumber);
  app.add_option("--fd-tolerance", o.fd_tolerance,
                 "open-fd growth allowed after warm-up (default 2: one capture being written "
                 "per channel)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--drift-max-m-s2", o.drift_max_m_s2,
                 "largest |drift estimate - true drift| allowed after warm-up, m/s^2 (default "
                 "0.005)")
      ->check(CLI::PositiveNumber);
  app.add_option("--rotate-bytes", o.rotate_bytes, "recorder rotate_bytes (default 16 MiB)")
      ->check(CLI::PositiveNumber);
  app.add_option("--retention-bytes", o.retention_bytes,
                 "recorder retention_bytes, the continuous budget (default 128 MiB)")
      ->check(CLI::PositiveNumber);
  app.add_option("--event-retention-bytes", o.event_retention_bytes,
                 "recorder event_retention_bytes, the capture budget (default 8 MiB)")
      ->check(CLI::PositiveNumber);
  app.add_option("--capture-interval-s", o.capture_interval_s,
                 "monitoring captures.interval_s: an event capture per channel this often, s of "
                 "signal (default 3600; 0 off)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--publisher-queue", o.publisher_queue, "blocks per publisher ring (default 4096)")
      ->check(CLI::PositiveNumber);
  app.add_option("--dir", o.dir, "recorder directory (default: a fresh temporary one, removed)");
  app.add_flag("--keep", o.keep, "keep the recorder directory");
  app.add_flag("--json", o.json, "print one JSON object instead of the table");
  if (const int rc = vibfuse::bench::parse_args(app, args); rc >= 0) return rc;
  if (o.speed != "max" && o.speed != "realtime" && std::atof(o.speed.c_str()) <= 0) {
    std::fprintf(stderr, "vibfuse-bench soak: --speed: max, realtime or a positive factor\n");
    return 2;
  }

  // The scenario's drift model, from the generator itself rather than copied constants.
  scenarios::ScenarioSpec spec;
  spec.name = "mine";
  spec.fs2_hz = o.rate_hz;
  spec.ratio = 128;
  const scenarios::ScenarioInfo info = scenarios::Scenario::make(spec)->info();
  ProbeShared& probe = ProbeShared::instance();
  probe.fs_hz = o.rate_hz;
  probe.period_samples = std::llround(o.period_s * o.rate_hz);
  probe.drift_c1 = info.drift_exp_c1;
  probe.drift_c2 = info.drift_exp_c2;
  probe.drift_t_s = info.drift_exp_t_s;
  const auto n_periods = static_cast<std::size_t>(std::floor(o.seconds() / o.period_s));
  if (n_periods == 0) {
    std::fprintf(stderr, "vibfuse-bench soak: the run is shorter than one --period-s\n");
    return 2;
  }
  probe.periods.assign(n_periods + 1, {});
  const auto warmup =
      std::min(n_periods - 1, static_cast<std::size_t>(std::ceil(o.warmup_s / o.period_s)));

  daemon::PluginRegistries reg;
  daemon::register_builtin_plugins(reg);
  reg.publishers.push_back(bench::probe_descriptor<bench::soak::Probe>(
      "soak-probe", "bench: drift error per period, alarm rises"));

  const bool own_dir = o.dir.empty();
  const fs::path dir =
      own_dir ? fs::temp_directory_path() / ("vibfuse-bench-soak-" + std::to_string(::getpid()))
              : fs::path(o.dir);
  fs::create_directories(dir);
  struct RemoveDir {
    fs::path p;
    ~RemoveDir() {
      std::error_code ec;
      if (!p.empty()) fs::remove_all(p, ec);
    }
  } remove_dir{own_dir && !o.keep ? dir : fs::path()};

  config::Diagnostics diag("soak");
  const YAML::Node root = config::load_string(make_config(o, dir.string()), diag);
  auto cfg = daemon::load_config(root, diag, reg);
  if (!cfg) {
    std::fprintf(stderr, "%s", diag.to_string().c_str());
    return 1;
  }
  daemon::setup_logging(cfg->logging.level, "off");
  std::signal(SIGINT, on_interrupt);
  std::signal(SIGTERM, on_interrupt);
  daemon::Daemon d(reg);
  const auto t0 = std::chrono::steady_clock::now();
  auto wall = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  d.start(*cfg);
  std::vector<Sample> samples;
  samples.reserve(n_periods);
  Disk period_max;
  auto last_progress = t0;
  std::size_t last_done = 0;
  int tick = 0;
  if (!o.json) {
    std::printf(
        "vibfuse-bench soak: %d x mine at fs2 %.0f Hz (low %.1f Hz), %.2f days of signal, "
        "speed %s, publishers monitoring + recorder (+ probe), metrics on\n",
        o.channels, o.rate_hz, o.rate_hz / 128, o.seconds() / 86400, o.speed.c_str());
    std::printf("%6s %8s %8s %7s %4s %9s %9s %6s %6s %9s %9s %5s\n", "period", "signal_h", "wall_s",
                "rss_MiB", "fds", "drift_rms", "drift_max", "alarms", "flagd", "cont_MiB",
                "event_MiB", "capt");
    std::fflush(stdout);
  }
  for (;;) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    if (++tick % 4 == 0) d.housekeeping();  // metrics, degraded-mode logs: every 200 ms
    const Disk now_disk = disk_use(dir);
    period_max.continuous = std::max(period_max.continuous, now_disk.continuous);
    period_max.events = std::max(period_max.events, now_disk.events);
    period_max.largest_event = std::max(period_max.largest_event, now_disk.largest_event);
    period_max.files = std::max(period_max.files, now_disk.files);
    const std::size_t done =
        std::min(probe.periods_done.load(std::memory_order_acquire), n_periods);
    while (samples.size() < done) {
      const bench::soak::PeriodStats& st = probe.periods[samples.size()];
      Sample s;
      s.period = samples.size() + 1;
      s.wall_s = wall();
      s.rss = rss_bytes();
      s.fds = open_fds();
      s.blocks = st.n;
      s.fused = st.samples;
      s.flagged = st.flagged;
      s.drift_rms = st.n > 0 ? std::sqrt(st.sum_sq / static_cast<double>(st.n))
                             : std::numeric_limits<double>::quiet_NaN();
      s.drift_max = st.max_abs;
      s.alarms = probe.vibration_rises.load() + probe.health_rises.load();
      s.captures = probe.captures_written.load();
      s.disk = now_disk;
      s.disk_max = period_max;
      period_max = now_disk;
      samples.push_back(s);
      if (!o.json) {
        std::printf("%6zu %8.1f %8.1f %7.1f %4d %9.5f %9.5f %6llu %6llu %9.2f %9.2f %5llu\n",
                    s.period, static_cast<double>(s.period) * o.period_s / 3600.0, s.wall_s,
                    s.rss / 1048576.0, s.fds, s.drift_rms, s.drift_max,
                    static_cast<unsigned long long>(s.alarms),
                    static_cast<unsigned long long>(s.flagged), s.disk_max.continuous / 1048576.0,
                    s.disk_max.events / 1048576.0, static_cast<unsigned long long>(s.captures));
        std::fflush(stdout);
      }
    }
    const auto now = std::chrono::steady_clock::now();
    if (done != last_done) {
      last_done = done;
      last_progress = now;
    }
    if (samples.size() >= n_periods || g_interrupted != 0) break;
    // No period finished for 2 min of wall time: the pipeline is stuck (reported below).
    if (now - last_progress > std::chrono::minutes(2)) break;
  }
  const double wall_s = wall();
  // Alarms and captures up to the last sample: what follows is the end of the signal (every
  // stream stalls once its source has played its duration), not the soak.
  const std::uint64_t vib_alarms = probe.vibration_rises.load();
  const std::uint64_t health_alarms = probe.health_rises.load();
  std::uint64_t fused = 0;
  std::uint64_t gaps = 0;
  for (const auto& c : d.engine()->channels()) {
    fused += c.status->fused.load();
    gaps += c.status->high_gap_samples.load() + c.status->low_gap_samples.load();
  }
  d.housekeeping();  // publisher counters into the registry
  const auto pub_drops =
      bench::per_publisher(d.registry(), "vibfuse_publisher_dropped_blocks_total");
  const auto pub_errors = bench::per_publisher(d.registry(), "vibfuse_publisher_errors_total");
  double ring_drops = 0.0;
  std::string pub_json;
  std::string pub_text;
  for (const auto& [name, dropped] : pub_drops) {
    const double errors = pub_errors.count(name) ? pub_errors.at(name) : 0.0;
    ring_drops += dropped;
    pub_json += std::string(pub_json.empty() ? "" : ", ") + "\"" + name +
                "\": {\"dropped\": " + bench::json_number(dropped) +
                ", \"errors\": " + bench::json_number(errors) + "}";
    pub_text += " " + name + " " + bench::json_number(dropped) + "/" + bench::json_number(errors);
  }
  const double rec_lost = counter_total(d.registry(), "vibfuse_recorder_lost_samples_total") +
                          counter_total(d.registry(), "vibfuse_recorder_write_errors_total");
  // float32 WAV: 4 bytes per recorded sample, before retention deleted any.
  const double recorded = 4.0 * counter_total(d.registry(), "vibfuse_recorder_samples_total");
  d.stop();
  const std::size_t notes =
      std::min(probe.note_count.load(std::memory_order_acquire), probe.notes.size());

  // ---- checks ----
  const double sim_s = static_cast<double>(samples.size()) * o.period_s;
  const auto expected_per_period =
      static_cast<double>(o.channels) * static_cast<double>(probe.period_samples);
  std::vector<Check> checks;
  {
    // The probe saw every sample of every channel in every period (its ring dropped none).
    bool all_fused = true;
    for (const auto& smp : samples) {
      all_fused = all_fused && static_cast<double>(smp.fused) == expected_per_period;
    }
    Check c{
        "complete",
        samples.size() == n_periods && all_fused && ring_drops == 0 && gaps == 0 && rec_lost == 0,
        static_cast<double>(samples.size()), static_cast<double>(n_periods),
        "every period sampled whole (not interrupted); no ring drop, gap or recorder loss"};
    checks.push_back(c);
  }
  if (samples.size() > warmup) {
    // The state at the end of the warm-up (of the first period without one) is the reference.
    const Sample& base = samples[warmup > 0 ? warmup - 1 : 0];
    double rss_growth = 0.0;
    int fd_growth = 0;
    double drift_worst = 0.0;
    for (std::size_t i = warmup; i < samples.size(); ++i) {
      rss_growth = std::max(rss_growth, samples[i].rss - base.rss);
      fd_growth = std::max(fd_growth, samples[i].fds - base.fds);
      drift_worst = std::max(drift_worst, samples[i].drift_max);
    }
    checks.push_back({"rss", rss_growth <= o.rss_tolerance_mib * 1048576.0, rss_growth / 1048576.0,
                      o.rss_tolerance_mib, "largest RSS growth after warm-up, MiB"});
    checks.push_back({"fds", fd_growth <= o.fd_tolerance, static_cast<double>(fd_growth),
                      static_cast<double>(o.fd_tolerance), "largest fd growth after warm-up"});
    checks.push_back({"drift", drift_worst <= o.drift_max_m_s2, drift_worst, o.drift_max_m_s2,
                      "largest |drift error| after warm-up, m/s^2"});
  } else {
    checks.push_back({"warmup", false, static_cast<double>(samples.size()),
                      static_cast<double>(warmup + 1), "no sample after warm-up"});
  }
  checks.push_back({"false_alarms", vib_alarms + health_alarms == 0,
                    static_cast<double>(vib_alarms + health_alarms), 0.0,
                    "alarm rises (vibration + sensor health)"});
  double cont_max = 0.0;
  double event_max = 0.0;
  double largest_event = 0.0;
  for (const auto& s : samples) {
    cont_max = std::max(cont_max, s.disk_max.continuous);
    event_max = std::max(event_max, s.disk_max.events);
    largest_event = std::max(largest_event, s.disk_max.largest_event);
  }
  const double cont_limit = static_cast<double>(o.retention_bytes + o.rotate_bytes);
  const double event_limit = static_cast<double>(o.event_retention_bytes) + largest_event;
  checks.push_back({"disk_continuous", cont_max <= cont_limit, cont_max, cont_limit,
                    "largest continuous bytes vs retention_bytes + rotate_bytes"});
  checks.push_back({"disk_events", event_max <= event_limit, event_max, event_limit,
                    "largest capture bytes vs event_retention_bytes + the largest capture"});
  bool ok = true;
  for (const auto& c : checks) ok = ok && c.ok;

  const double days_per_wall_h = sim_s / 86400.0 / (wall_s / 3600.0);
  if (o.json) {
    std::string j =
        "{\"command\": \"soak\", \"scenario\": \"mine\", \"channels\": " +
        std::to_string(o.channels) + ", \"rate_hz\": " + bench::json_number(o.rate_hz) +
        ", \"speed\": \"" + o.speed + "\", \"period_s\": " + bench::json_number(o.period_s) +
        ", \"warmup_periods\": " + std::to_string(warmup) +
        ", \"signal_s\": " + bench::json_number(sim_s) +
        ", \"wall_s\": " + bench::json_number(wall_s) +
        ", \"sim_days_per_wall_hour\": " + bench::json_number(days_per_wall_h) +
        ", \"fused_samples\": " + std::to_string(fused) +
        ", \"expected_samples_per_period\": " + bench::json_number(expected_per_period) +
        ", \"publisher_ring_drops\": " + bench::json_number(ring_drops) + ", \"publishers\": {" +
        pub_json + "}" + ", \"recorder_lost_or_errors\": " + bench::json_number(rec_lost) +
        ", \"recorded_bytes\": " + bench::json_number(recorded) +
        ", \"gap_samples\": " + std::to_string(gaps) +
        ", \"vibration_alarms\": " + std::to_string(vib_alarms) +
        ", \"health_alarms\": " + std::to_string(health_alarms) +
        ", \"events_lost\": " + std::to_string(probe.events_lost.load()) + ", \"samples\": [";
    for (std::size_t i = 0; i < samples.size(); ++i) {
      const Sample& s = samples[i];
      j += std::string(i ? ", " : "") + "{\"period\": " + std::to_string(s.period) +
           ", \"wall_s\": " + bench::json_number(s.wall_s) +
           ", \"rss_bytes\": " + bench::json_number(s.rss) + ", \"fds\": " + std::to_string(s.fds) +
           ", \"blocks\": " + std::to_string(s.blocks) +
           ", \"fused_samples\": " + std::to_string(s.fused) +
           ", \"flagged_blocks\": " + std::to_string(s.flagged) +
           ", \"drift_rms_m_s2\": " + bench::json_number(s.drift_rms) +
           ", \"drift_max_m_s2\": " + bench::json_number(s.drift_max) +
           ", \"alarms\": " + std::to_string(s.alarms) +
           ", \"captures\": " + std::to_string(s.captures) +
           ", \"continuous_bytes\": " + bench::json_number(s.disk.continuous) +
           ", \"continuous_bytes_max\": " + bench::json_number(s.disk_max.continuous) +
           ", \"event_bytes\": " + bench::json_number(s.disk.events) +
           ", \"event_bytes_max\": " + bench::json_number(s.disk_max.events) +
           ", \"files\": " + std::to_string(s.disk.files) + "}";
    }
    j += "], \"checks\": {";
    for (std::size_t i = 0; i < checks.size(); ++i) {
      const Check& c = checks[i];
      j += std::string(i ? ", " : "") + "\"" + c.name +
           "\": {\"ok\": " + (c.ok ? "true" : "false") +
           ", \"value\": " + bench::json_number(c.value) +
           ", \"limit\": " + bench::json_number(c.limit) + "}";
    }
    j += std::string("}, \"ok\": ") + (ok ? "true" : "false") + "}\n";
    std::fputs(j.c_str(), stdout);
  } else {
    std::printf(
        "  signal %.2f days in %.0f s wall: %.2f simulated days per wall hour; %llu samples "
        "fused (%.3g /s)\n",
        sim_s / 86400.0, wall_s, days_per_wall_h, static_cast<unsigned long long>(fused),
        static_cast<double>(fused) / wall_s);
    std::printf(
        "  recorded %.0f MiB in all; publisher ring drops %.0f (dropped/errors:%s), recorder "
        "lost samples + write errors %.0f, "
        "gap samples %llu, bus events lost %llu\n",
        recorded / 1048576.0, ring_drops, pub_text.c_str(), rec_lost,
        static_cast<unsigned long long>(gaps),
        static_cast<unsigned long long>(probe.events_lost.load()));
    for (std::size_t i = 0; i < notes; ++i) {
      const auto& n = probe.notes[i];
      std::printf("  alarm rise: channel %u %s -> %s at signal %.1f s%s\n", n.channel,
                  n.name.data(), n.to == 2 ? "danger" : "alert",
                  static_cast<double>(n.sample_index) / o.rate_hz, n.health ? " (health)" : "");
    }
    std::printf("  checks (warm-up: first %zu periods):\n", warmup);
    for (const auto& c : checks) {
      std::printf("    %-16s %s  %.6g (limit %.6g): %s\n", c.name.c_str(), c.ok ? "PASS" : "FAIL",
                  c.value, c.limit, c.what.c_str());
    }
    std::printf("  verdict %s\n", ok ? "PASS" : "FAIL");
  }
  return ok ? 0 : 1;
}

const vibfuse::bench::Registrar registrar{
    "soak", "days of signal through the real pipeline: RSS, fds, drift, false alarms, disk", run};

}  // namespace
#endif
