// vibfuse-bench daemon: the real daemon pipeline in-process (simulated sources replaying
// precomputed blocks -> stream queues -> fusion thread -> publisher rings), reporting fused
// samples/s, CPU seconds per second of signal, peak RSS, drops and the p99 acquisition->fused
// delay (from the acquisition of a block's last sample to the end of its fusion).
// `--publishers full` adds the shipped examples' publishers (monitoring = indicators with envelope
// and displacement + alarms, stream = TCP/HTTP waveform servers, recorder = event captures as in
// config/examples/mine-loads.yaml, in a temporary directory) and the metrics endpoint, so the
// figures are those of the whole daemon rather than of the fusion path alone; `monitoring`,
// `stream` or `recorder` adds one of them (with metrics), to attribute the cost.
// Over 400 lines: the generated configuration, the run and the report are one measurement.
#ifdef VIBFUSE_BENCH_HAVE_ENGINE
#include <sys/resource.h>

#include <prometheus/metric_family.h>
#include <prometheus/registry.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>

#include "command.hpp"
#include "live_clients.hpp"
#include "publisher_counters.hpp"
#include "vibfuse/daemon/config.hpp"
#include "vibfuse/daemon/daemon.hpp"

namespace {

using namespace vibfuse;

/// One fused block as the probe saw it.
struct ProbeRecord {
  double delay_s = 0.0;  ///< fused_time - acquisition of the block's last sample, s
  std::uint32_t channel = 0;
  std::int64_t first_index = 0;
};

/// Records per-block delays into a preallocated array (its own thread; no allocation in run()).
class LatencyProbe final : public outputs::Publisher {
 public:
  static std::vector<ProbeRecord>& delays() {
    static std::vector<ProbeRecord> v;
    return v;
  }
  static std::atomic<std::size_t>& count() {
    static std::atomic<std::size_t> n{0};
    return n;
  }
  void run(outputs::PublisherContext& ctx) override {
    auto& v = delays();
    while (!ctx.stop.stop_requested()) {
      const outputs::FusedBlock* b = ctx.next();
      if (b == nullptr) {
        // 5 ms like the shipped publishers (alarms, orders): the delay is stamped by the fusion
        // thread, so polling faster measures nothing better and costs ~20 us of CPU per wake-up
        // on a VM (0.04 core at 500 us), which the process total would charge to the daemon.
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
        continue;
      }
      const double fs = ctx.channels[b->channel].fs_hz;
      const double last = static_cast<double>(b->mono_time_ns) + (b->count - 1) * 1e9 / fs;
      const std::size_t i = count().load(std::memory_order_relaxed);
      if (i < v.size()) {
        v[i] = {(static_cast<double>(b->fused_time_ns) - last) * 1e-9, b->channel, b->first_index};
        count().store(i + 1, std::memory_order_relaxed);
      }
    }
  }
};

std::string make_config(int channels, double rate_hz, double seconds, const std::string& speed,
                        bool monitoring, bool stream, bool recorder, int publisher_queue,
                        const std::string& monitoring_settings, const std::string& recorder_dir) {
  const int ratio = 128;
  std::string s = "sources:\n";
  // One source per 8 channels, like a gateway with several DAQ modules.
  const int per_source = 8;
  for (int src = 0; src * per_source < channels; ++src) {
    s += "  - name: daq" + std::to_string(src) + "\n    type: simulated\n    settings:\n" +
         "      mode: precomputed\n      precompute_s: 0.05\n      speed: " + speed +
         "\n      block_period_s: 0.01\n      duration_s: " + std::to_string(seconds) +
         "\n      channels:\n";
    for (int c = src * per_source; c < std::min(channels, (src + 1) * per_source); ++c) {
      s += "        - {piezo_stream: p" + std::to_string(c) + ", quartz_stream: q" +
           std::to_string(c) + ", scenario: {name: mine, seed: " + std::to_string(c + 1) +
           ", fs2_hz: " + std::to_string(rate_hz) + ", ratio: " + std::to_string(ratio) + "}}\n";
    }
  }
  s += "streams:\n";
  for (int c = 0; c < channels; ++c) {
    s += "  - {name: p" + std::to_string(c) + ", rate_hz: " + std::to_string(rate_hz) +
         ", queue_blocks: 16}\n";
    s += "  - {name: q" + std::to_string(c) + ", rate_hz: " + std::to_string(rate_hz / ratio) +
         ", queue_blocks: 8}\n";
  }
  s += "channels:\n";
  for (int c = 0; c < channels; ++c) {
    s += "  - {name: ch" + std::to_string(c) + ", high: p" + std::to_string(c) + ", low: q" +
         std::to_string(c) + ", ratio: " + std::to_string(ratio) +
         ", max_low_delay_s: 0.05, labels: {machine: bench}}\n";
  }
  // Every publisher ring (the probe's too) holds the same time of every channel's blocks,
  // --publisher-queue-s (0.16 s: 1024 blocks at 64 x 51.2 kHz, 6 400 blocks/s, where the 256-block
  // default of 40 ms was too short for the monitor on a loaded machine; 128 at 16 x 25.6 kHz),
  // unless --publisher-queue gives a block count.
  const bool any = monitoring || stream || recorder;
  s += any ? "http: {listen: \"127.0.0.1:0\"}\noutputs:\n" : "http: {enabled: false}\noutputs:\n";
  s += "  publishers:\n    - {name: probe, type: latency-probe, queue_blocks: " +
       std::to_string(publisher_queue) + "}\n";
  if (monitoring) {
    s +=
        "    - {name: monitor, type: monitoring, queue_blocks: " + std::to_string(publisher_queue) +
        ", settings: " + monitoring_settings + "}\n";
  }
  if (stream) {
    s += "    - {name: waveforms, type: stream, queue_blocks: " + std::to_string(publisher_queue) +
         ",\n"
         "       settings: {listen: \"127.0.0.1:0\"}}\n";
  }
  if (recorder) {
    s += "    - {name: recorder, type: recorder, queue_blocks: " + std::to_string(publisher_queue) +
         ",\n       settings: {dir: \"" + recorder_dir +
         "\", continuous: false, event_pre_s: 2, event_post_s: 3}}\n";
  }
  // The alarms publisher logs every alarm transition; at the end of the run every stream stops
  // and trips `stream_stalled`, so the full set logs errors only.
  s += monitoring ? "logging: {level: error}\n" : "logging: {level: warn}\n";
  return s;
}

/// CPU seconds of each thread of this process, largest first, with its name (from
/// /proc/self/task/*/stat; the daemon names its fusion and publisher threads "vf-...").
std::vector<std::pair<double, std::string>> thread_cpu_seconds() {
  std::vector<std::pair<double, std::string>> out;
  const double tick = static_cast<double>(sysconf(_SC_CLK_TCK));
  for (const auto& e : std::filesystem::directory_iterator("/proc/self/task")) {
    std::ifstream in(e.path() / "stat");
    std::string line;
    if (!std::getline(in, line)) continue;
    const auto open = line.find('(');
    const auto close = line.rfind(')');
    if (open == std::string::npos || close == std::string::npos) continue;
    // Fields after the parenthesised name: state is field 3, utime 14, stime 15.
    std::istringstream rest(line.substr(close + 2));
    std::string f;
    double ut = 0;
    double st = 0;
    for (int field = 3; field <= 15 && rest >> f; ++field) {
      if (field == 14) ut = std::stod(f);
      if (field == 15) st = std::stod(f);
    }
    out.emplace_back((ut + st) / tick, line.substr(open + 1, close - open - 1));
  }
  std::sort(out.rbegin(), out.rend());
  return out;
}

double cpu_seconds() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return static_cast<double>(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) +
         static_cast<double>(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec) * 1e-6;
}

int run(const std::vector<std::string>& args) {
  int channels = 64;
  double rate = 51200.0;
  double seconds = 10.0;
  std::string speed = "realtime";
  std::string publishers = "probe";
  std::string dump;
  int publisher_queue = 0;  // 0: from publisher_queue_s
  double publisher_queue_s = 0.16;
  int live_clients = 0;
  // The monitoring publisher's settings as one YAML flow mapping (default: the example's {}),
  // e.g. to measure operating states, learned baselines and spectral alarms (bench/RESULTS.md).
  // `full` monitors with envelope analysis on (the issue 14 set); `monitoring` alone with the
  // example's {} unless given.
  std::string monitoring_settings;
  // A trailing option without its value used to be dropped silently (pairs were read two by
  // two): CLI11 reports it.
  CLI::App app{"the real daemon pipeline on simulated channels: CPU, memory, delay",
               "vibfuse-bench daemon"};
  app.add_option("--channels", channels, "simulated channels")->check(CLI::PositiveNumber);
  app.add_option("--rate", rate, "sample rate of each channel, Hz")->check(CLI::PositiveNumber);
  app.add_option("--seconds", seconds, "signal to run, s")->check(CLI::PositiveNumber);
  app.add_option("--speed", speed,
                 "the simulated source's replay speed: realtime, max or a factor");
  app.add_option("--publishers", publishers, "the publishers beside the probe")
      ->check(CLI::IsMember({"probe", "full", "monitoring", "stream", "recorder"}));
  app.add_option("--dump", dump, "write each block's delay to this CSV file")->option_text("CSV");
  app.add_option("--publisher-queue", publisher_queue,
                 "blocks per publisher queue (default: --publisher-queue-s of blocks)")
      ->check(CLI::PositiveNumber);
  app.add_option("--publisher-queue-s", publisher_queue_s,
                 "seconds of every channel's blocks per publisher queue")
      ->check(CLI::PositiveNumber);
  app.add_option("--monitoring-settings", monitoring_settings,
                 "the monitoring publisher's settings as one YAML flow mapping");
  app.add_option("--live-clients", live_clients, "WebSocket live clients to attach")
      ->check(CLI::NonNegativeNumber);
  if (const int rc = vibfuse::bench::parse_args(app, args); rc >= 0) return rc;
  if (publisher_queue == 0) {
    // Seconds of wall time: a replay at speed x fills the ring x times faster. At `max` the
    // speed is unknown beforehand (the probe wakes every 5 ms): at least 1024 blocks then.
    const bool max_speed = speed == "max";
    const double factor = max_speed || speed == "realtime" ? 1.0 : std::atof(speed.c_str());
    publisher_queue =
        std::max(max_speed ? 1024 : 16,
                 static_cast<int>(std::ceil(channels * rate / acquisition::kBlockCapacity *
                                            publisher_queue_s * std::max(factor, 1.0))));
  }
  const bool monitoring = publishers == "full" || publishers == "monitoring";
  const bool stream = publishers == "full" || publishers == "stream";
  const bool recorder = publishers == "full" || publishers == "recorder";
  if (monitoring_settings.empty()) {
    monitoring_settings = publishers == "full" ? "{indicators: {envelope: {enabled: true}}}" : "{}";
  }
  if ((live_clients > 0 && !stream) || live_clients > channels) {
    std::fprintf(stderr,
                 "vibfuse-bench daemon: --live-clients needs --publishers stream or full "
                 "and at most one client per channel\n");
    return 2;
  }
  daemon::PluginRegistries reg;
  daemon::register_builtin_plugins(reg);
  auto probe = bench::probe_descriptor<LatencyProbe>("latency-probe",
                                                     "bench: records acquisition->fused delays");
  probe.float32_samples =
      true;  // it reads no samples at all: a header ring when there is a history
  reg.publishers.push_back(probe);

  const double blocks_expected = channels * rate * seconds / 512.0;
  LatencyProbe::delays().assign(static_cast<std::size_t>(blocks_expected * 1.5 + 1024), {});

  // The recorder's directory: fresh, removed at the end (event captures only, none expected).
  std::filesystem::path recorder_dir;
  if (recorder) {
    recorder_dir = std::filesystem::temp_directory_path() /
                   ("vibfuse-bench-recorder-" + std::to_string(::getpid()));
    std::filesystem::create_directories(recorder_dir);
  }
  struct RemoveDir {
    std::filesystem::path p;
    ~RemoveDir() {
      std::error_code ec;
      if (!p.empty()) std::filesystem::remove_all(p, ec);
    }
  } remove_dir{recorder_dir};
  config::Diagnostics diag("bench");
  const YAML::Node root =
      config::load_string(make_config(channels, rate, seconds, speed, monitoring, stream, recorder,
                                      publisher_queue, monitoring_settings, recorder_dir.string()),
                          diag);
  auto cfg = daemon::load_config(root, diag, reg);
  if (!cfg) {
    std::fprintf(stderr, "%s", diag.to_string().c_str());
    return 1;
  }
  daemon::Daemon d(reg);
  const double cpu0 = cpu_seconds();
  const auto t0 = std::chrono::steady_clock::now();
  d.start(*cfg);
  // Emulated browsers' live views, one channel each (the UI's default 1000 points).
  std::unique_ptr<bench::LiveClients> live;
  if (live_clients > 0) {
    std::vector<std::string> names;
    for (int c = 0; c < live_clients; ++c) names.push_back("ch" + std::to_string(c));
    live = std::make_unique<bench::LiveClients>(d.http().port(), names, 1000);
  }
  const auto expected = static_cast<std::uint64_t>(channels * rate * seconds);
  auto fused = [&] {
    std::uint64_t n = 0;
    for (const auto& c : d.engine()->channels()) n += c.status->fused.load();
    return n;
  };
  auto accounted = [&] {  // fused or known lost (index gaps)
    std::uint64_t n = fused();
    for (const auto& c : d.engine()->channels()) n += c.status->high_gap_samples.load();
    return n;
  };
  // Bounded: the signal duration plus generous slack, or 1 s without progress once the signal
  // time is over (samples lost at the end of a stream leave no gap to count them by).
  const auto limit = t0 + std::chrono::duration<double>(seconds * 3 + 20);
  const auto signal_end = t0 + std::chrono::duration<double>(seconds);
  std::uint64_t last_n = 0;
  auto last_progress = t0;
  while (accounted() < expected && std::chrono::steady_clock::now() < limit) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    d.housekeeping();
    const auto now = std::chrono::steady_clock::now();
    if (const std::uint64_t n = fused(); n != last_n) {
      last_n = n;
      last_progress = now;
    } else if (now > signal_end && now - last_progress > std::chrono::seconds(1)) {
      break;
    }
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double cpu = cpu_seconds() - cpu0;
  const std::uint64_t n_fused = fused();
  std::uint64_t drops = 0;
  std::uint64_t gaps = 0;
  std::uint64_t degraded = 0;
  for (const auto& c : d.engine()->channels()) {
    drops += c.status->overlap.load() + c.status->unpaired.load();
    gaps += c.status->high_gap_samples.load() + c.status->low_gap_samples.load();
    degraded += c.status->degraded_events.load();
  }
  const auto per_thread = thread_cpu_seconds();
  const std::uint64_t live_frames = live ? live->frames() : 0;
  const std::uint64_t live_polls = live ? live->polls() : 0;
  live.reset();
  double client_cpu = 0.0;
  for (const auto& [s_cpu, name] : per_thread) client_cpu += name == "bench-live" ? s_cpu : 0.0;
  d.housekeeping();  // publisher counters into the registry
  const auto pub_blocks = bench::per_publisher(d.registry(), "vibfuse_publisher_blocks_total");
  const auto pub_drops =
      bench::per_publisher(d.registry(), "vibfuse_publisher_dropped_blocks_total");
  // Recoverable errors, e.g. a shared-history read that came too late (docs/threads.md).
  const auto pub_errors = bench::per_publisher(d.registry(), "vibfuse_publisher_errors_total");
  d.stop();
  // Queue drops show up as index gaps; publisher ring drops in the daemon's counters.
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  auto& v = LatencyProbe::delays();
  const std::size_t nd = std::min(LatencyProbe::count().load(), v.size());
  std::vector<double> del;
  del.reserve(nd);
  // Per step (all channels' blocks with the same first index): the slowest block, to tell a
  // late step (a source or the fusion thread descheduled) from late channels.
  std::map<std::int64_t, double> step_max;
  for (std::size_t i = 0; i < nd; ++i) {
    del.push_back(v[i].delay_s);
    auto [it, fresh] = step_max.emplace(v[i].first_index, v[i].delay_s);
    if (!fresh) it->second = std::max(it->second, v[i].delay_s);
  }
  if (!dump.empty()) {
    if (FILE* f = std::fopen(dump.c_str(), "w")) {
      std::fprintf(f, "channel,first_index,delay_s\n");
      for (std::size_t i = 0; i < nd; ++i) {
        std::fprintf(f, "%u,%lld,%.9f\n", v[i].channel, static_cast<long long>(v[i].first_index),
                     v[i].delay_s);
      }
      std::fclose(f);
    }
  }
  std::sort(del.begin(), del.end());
  auto pct = [&](double p) {
    return del.empty() ? 0.0
                       : del[std::min(del.size() - 1, static_cast<std::size_t>(p * del.size()))];
  };
  std::size_t late_steps = 0;
  for (const auto& [k, d_s] : step_max) late_steps += d_s > 2e-3 ? 1 : 0;
  std::printf(
      "vibfuse-bench daemon: %d channels x %.0f Hz (low %.0f Hz), %.1f s of signal, speed %s, "
      "publishers %s\n",
      channels, rate, rate / 128, seconds, speed.c_str(),
      monitoring && stream ? "full (probe, monitoring, stream, recorder; metrics on)"
      : monitoring         ? "probe + monitoring (metrics on)"
      : stream             ? "probe + stream (metrics on)"
      : recorder           ? "probe + recorder (metrics on)"
                           : "probe only (metrics off)");
  std::printf("  fused samples        %llu of %llu expected\n",
              static_cast<unsigned long long>(n_fused), static_cast<unsigned long long>(expected));
  std::printf("  fused samples/s      %.3g (wall %.2f s)\n", static_cast<double>(n_fused) / wall,
              wall);
  std::printf("  CPU s per signal s   %.3f (process total, all threads; %.2f CPU s)\n",
              cpu / seconds, cpu);
  if (live_clients > 0) {
    std::printf(
        "  live clients         %d, %llu frames (%.1f /s each), %llu spectrum/overview answers; "
        "their own thread %.4f CPU s per signal s; daemon without them %.4f\n",
        live_clients, static_cast<unsigned long long>(live_frames),
        static_cast<double>(live_frames) / wall / live_clients,
        static_cast<unsigned long long>(live_polls), client_cpu / seconds,
        (cpu - client_cpu) / seconds);
  }
  std::printf("  busiest threads      ");
  for (std::size_t i = 0; i < per_thread.size() && i < 4; ++i) {
    std::printf("%s%s %.3f", i ? ", " : "", per_thread[i].second.c_str(),
                per_thread[i].first / seconds);
  }
  std::printf(" CPU s per signal s (of %zu threads)\n", per_thread.size());
  std::printf("  peak RSS             %.1f MiB\n", static_cast<double>(ru.ru_maxrss) / 1024.0);
  std::printf(
      "  drops                %llu samples lost in the pipeline (gaps %llu, overlap+unpaired "
      "%llu)\n",
      static_cast<unsigned long long>(gaps + drops), static_cast<unsigned long long>(gaps),
      static_cast<unsigned long long>(drops));
  std::printf("  degraded events      %llu (low-rate data later than degraded_after_periods)\n",
              static_cast<unsigned long long>(degraded));
  double ring_drops = 0.0;
  for (const auto& [name, blocks] : pub_blocks) {
    const double dropped = pub_drops.count(name) ? pub_drops.at(name) : 0.0;
    ring_drops += dropped;
    std::printf(
        "  publisher %-10s %.0f blocks handed over, %.0f dropped (ring full), %.0f errors\n",
        name.c_str(), blocks, dropped, pub_errors.count(name) ? pub_errors.at(name) : 0.0);
  }
  std::printf("  delay p50 / p99 / max %.3f / %.3f / %.3f ms (last sample of a block -> fused)\n",
              pct(0.5) * 1e3, pct(0.99) * 1e3, del.empty() ? 0.0 : del.back() * 1e3);
  std::printf(
      "  delay p90 / p95 / p99.9 %.3f / %.3f / %.3f ms; %zu of %zu steps had a block "
      "> 2 ms\n",
      pct(0.9) * 1e3, pct(0.95) * 1e3, pct(0.999) * 1e3, late_steps, step_max.size());
  return n_fused >= expected && ring_drops == 0.0 ? 0 : 1;
}

const vibfuse::bench::Registrar registrar{
    "daemon", "the real daemon pipeline in-process: throughput, CPU, RSS, drops, delay", run};

}  // namespace
#endif
