// vibfuse-bench mqtt-fleet [gateways=200] [channels=16] [seconds=20] [gateway_channels=64]
//
// Two measurements of the MQTT uplink (docs/mqtt.md, docs/fleet.md), both with the real `mqtt`
// publisher (spool, network thread, libmosquitto) against a real local broker (Debian mosquitto,
// started here on a free loopback port):
//  1. fleet: `gateways` simulated gateways, each its own publisher (own registry with
//     `channels` channels x 9 indicators, own spool, own connection), indicators every 1 s and
//     one capture (10 s at 25.6 kHz) per gateway per hour; a libmosquitto subscriber counts what
//     the broker delivers. Reports messages/s, bytes/s and the broker's CPU.
//  2. one gateway: a single publisher with `gateway_channels` channels (and a registry about as
//     big as the daemon's for them); reports the process CPU it costs, % of one core.
#ifdef VIBFUSE_BENCH_HAVE_MQTT
#include <arpa/inet.h>
#include <mosquitto.h>
#include <netinet/in.h>
#include <prometheus/gauge.h>
#include <prometheus/registry.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <random>
#include <sstream>
#include <thread>

#include "command.hpp"
#include "vibfuse/mqtt/publisher.hpp"
#include "vibfuse/outputs/events.hpp"
#include "vibfuse/outputs/indicator_series.hpp"
#include "vibfuse/recorder/wav.hpp"

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double ticks_of(pid_t pid) {  // utime + stime of a process, s
  std::ifstream f("/proc/" + std::to_string(pid) + "/stat");
  std::string s;
  std::getline(f, s);
  const auto p = s.rfind(')');
  if (p == std::string::npos) return 0;
  std::istringstream in(s.substr(p + 2));
  std::string tok;
  double ut = 0, st = 0;
  for (int i = 3; i <= 15 && in >> tok; ++i) {
    if (i == 14) ut = std::stod(tok);
    if (i == 15) st = std::stod(tok);
  }
  return (ut + st) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

double process_cpu_s() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + static_cast<double>(t.tv_nsec) * 1e-9;
}

int free_port() {
  const int s = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::bind(s, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t n = sizeof a;
  ::getsockname(s, reinterpret_cast<sockaddr*>(&a), &n);
  ::close(s);
  return ntohs(a.sin_port);
}

pid_t start_broker(const fs::path& dir, int port) {
  const auto conf = dir / "mosquitto.conf";
  std::ofstream(conf) << "listener " << port << " 127.0.0.1\nallow_anonymous true\n"
                      << "persistence false\nmax_queued_messages 0\nmax_connections -1\n"
                      << "log_dest none\n";
  const pid_t pid = fork();
  if (pid == 0) {
    execl("/usr/sbin/mosquitto", "mosquitto", "-c", conf.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  return pid;
}

// Counts what the broker delivers on vibfuse/#.
struct Counter {
  std::atomic<std::uint64_t> msgs{0}, bytes{0};
  mosquitto* m = nullptr;
  explicit Counter(int port) {
    m = mosquitto_new("bench-counter", true, this);
    mosquitto_message_callback_set(m, [](mosquitto*, void* self, const mosquitto_message* msg) {
      auto* c = static_cast<Counter*>(self);
      c->msgs.fetch_add(1, std::memory_order_relaxed);
      c->bytes.fetch_add(static_cast<std::uint64_t>(msg->payloadlen), std::memory_order_relaxed);
    });
    mosquitto_connect_callback_set(
        m, [](mosquitto* mm, void*, int) { mosquitto_subscribe(mm, nullptr, "vibfuse/#", 0); });
    mosquitto_connect(m, "127.0.0.1", port, 30);
    mosquitto_loop_start(m);
  }
  ~Counter() {
    mosquitto_disconnect(m);
    mosquitto_loop_stop(m, false);
    mosquitto_destroy(m);
  }
};

// One simulated gateway: a registry with indicator series, its own event bus, the real
// publisher on its own thread.
struct Gateway {
  std::shared_ptr<prometheus::Registry> reg = std::make_shared<prometheus::Registry>();
  vibfuse::outputs::EventBus bus;
  std::unique_ptr<vibfuse::outputs::Publisher> pub;
  vibfuse::outputs::PublisherContext ctx;
  std::atomic<std::uint64_t> errors{0};
  std::jthread thread;

  Gateway(int id, int channels, int port, const fs::path& spool, bool big_registry) {
    static const char* names[] = {"acceleration_rms_m_s2", "acceleration_peak_m_s2",
                                  "crest_factor",          "kurtosis",
                                  "velocity_rms_mm_s",     "velocity_peak_mm_s",
                                  "displacement_pk2pk_um", "band_1x_rms_m_s2",
                                  "envelope_rms_m_s2"};
    std::mt19937 rng(static_cast<unsigned>(id));
    std::uniform_real_distribution<double> u(0.1, 10.0);
    auto& run = prometheus::BuildGauge().Name("vibfuse_machine_running").Help("x").Register(*reg);
    auto& other = prometheus::BuildGauge().Name("vibfuse_other").Help("x").Register(*reg);
    for (int c = 0; c < channels; ++c) {
      vibfuse::outputs::ChannelInfo info;
      info.id = static_cast<std::uint32_t>(c);
      info.name = "ch" + std::to_string(c);
      info.fs_hz = 25600;
      info.labels = {{"machine", "m" + std::to_string(c / 4)}, {"point", "p" + std::to_string(c)}};
      ctx.channels.push_back(info);
      prometheus::Labels l{{"channel", info.name}, {"machine", info.labels["machine"]}};
      // The monitoring publisher's per-indicator families, in base units (docs/metrics.md).
      for (const char* n : names) {
        const auto s = vibfuse::outputs::indicator_series(n);
        auto ll = l;
        if (!s->label_key.empty()) ll[s->label_key] = s->label_value;
        prometheus::BuildGauge()
            .Name(s->value_family())
            .Help("x")
            .Register(*reg)
            .Add(ll)
            .Set(u(rng) / s->per_base);
      }
      run.Add(l).Set(1);
      // The daemon's registry also holds baselines, alarm states, thresholds and channel series
      // (~40 per channel): the publisher's Collect() walks them all.
      for (int k = 0; big_registry && k < 40; ++k) {
        auto ll = l;
        ll["k"] = std::to_string(k);
        other.Add(ll).Set(k);
      }
    }
    const auto& d = vibfuse::mqtt::mqtt_publisher_descriptor();
    std::ostringstream yaml;
    yaml << "{host: 127.0.0.1, port: " << port << ", site: bench, gateway: gw" << id
         << ", period_s: 1, spool_dir: \"" << spool.string() << "\", fsync: interval}";
    vibfuse::config::Diagnostics diag;
    const auto node = vibfuse::config::load_string(yaml.str(), diag);
    pub = d.create(vibfuse::config::RawNode{node, "settings"},
                   vibfuse::config::Context{diag, "settings"});
    if (!pub) {
      std::fprintf(stderr, "mqtt-fleet: bad publisher settings\n");
      std::exit(2);
    }
    ctx.registry = reg.get();
    ctx.events = &bus;
    ctx.errors = &errors;
    ctx.next = [] { return static_cast<const vibfuse::outputs::FusedBlock*>(nullptr); };
  }
  void start() {
    thread = std::jthread([this](const std::stop_token& st) {
      ctx.stop = st;
      pub->run(ctx);
    });
  }
};

std::string make_capture(const fs::path& dir) {
  const auto path = (dir / "capture.wav").string();
  vibfuse::recorder::WavWriter w;
  std::string err;
  fs::remove(path);
  if (!w.open(path, 25600, err)) return {};
  std::vector<double> x(256000);
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = std::sin(static_cast<double>(i) * 0.05);
  w.write(x.data(), x.size());
  w.close();
  return path;
}

int run(const std::vector<std::string>& args) {
  int gateways = 200;
  int channels = 16;
  double seconds = 20.0;
  int big = 64;
  CLI::App app{"MQTT uplink: simulated gateways into a local mosquitto",
               "vibfuse-bench mqtt-fleet"};
  app.add_option("gateways,--gateways", gateways, "simulated gateways")->check(CLI::PositiveNumber);
  app.add_option("channels,--channels", channels, "channels per gateway")
      ->check(CLI::PositiveNumber);
  app.add_option("seconds,--seconds", seconds, "measured run, s")->check(CLI::PositiveNumber);
  app.add_option("gateway-channels,--gateway-channels", big, "channels of the one big gateway")
      ->check(CLI::PositiveNumber);
  if (const int rc = vibfuse::bench::parse_args(app, args); rc >= 0) return rc;
  mosquitto_lib_init();
  char tmpl[] = "/tmp/vibfuse-mqtt-fleet-XXXXXX";
  const fs::path dir = mkdtemp(tmpl);
  const int port = free_port();
  const pid_t broker = start_broker(dir, port);
  const std::string capture = make_capture(dir);
  std::printf("mqtt-fleet: broker mosquitto pid %d on 127.0.0.1:%d\n", broker, port);

  // 1. The fleet.
  {
    Counter counter(port);
    std::vector<std::unique_ptr<Gateway>> gw;
    for (int g = 0; g < gateways; ++g) {
      gw.push_back(
          std::make_unique<Gateway>(g, channels, port, dir / ("spool" + std::to_string(g)), false));
    }
    for (auto& g : gw) g->start();
    std::this_thread::sleep_for(std::chrono::seconds(3));  // connect, first messages
    const auto m0 = counter.msgs.load();
    const auto b0 = counter.bytes.load();
    const double bc0 = ticks_of(broker);
    const double pc0 = process_cpu_s();
    const auto t0 = Clock::now();
    // One capture per gateway per hour: gateways * seconds / 3600 captures, spread evenly.
    const double every_s = 3600.0 / gateways;
    double next_capture = 0.0;
    int captures = 0;
    while (std::chrono::duration<double>(Clock::now() - t0).count() < seconds) {
      const double t = std::chrono::duration<double>(Clock::now() - t0).count();
      if (t >= next_capture && !capture.empty()) {
        vibfuse::outputs::Event e;
        e.kind = vibfuse::outputs::EventKind::kCaptureWritten;
        e.channel = 0;
        e.sample_index = 1000;
        e.trigger_index = 1000 + 128000;
        e.set_name("alarm");
        e.set_path(capture);
        gw[static_cast<std::size_t>(captures) % gw.size()]->bus.publish(e);
        ++captures;
        next_capture += every_s;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
    const double msgs = static_cast<double>(counter.msgs.load() - m0) / wall;
    const double bytes = static_cast<double>(counter.bytes.load() - b0) / wall;
    const double bcpu = (ticks_of(broker) - bc0) / wall;
    const double pcpu = (process_cpu_s() - pc0) / wall;
    for (auto& g : gw) g->thread.request_stop();
    gw.clear();
    std::printf(
        "fleet: %d gateways x %d channels, indicators every 1 s, %d captures (10 s at 25.6 kHz) in "
        "%.0f s\n  delivered %.0f messages/s, %.0f bytes/s (%.1f kB/s per gateway)\n"
        "  broker CPU %.1f %% of a core; the %d simulated gateways %.1f %% (bench process)\n",
        gateways, channels, captures, wall, msgs, bytes, bytes / gateways / 1000.0, 100 * bcpu,
        gateways, 100 * pcpu);
    std::printf(
        "{\"gateways\":%d,\"channels\":%d,\"messages_per_s\":%s,\"bytes_per_s\":%s,"
        "\"broker_cpu_core\":%s}\n",
        gateways, channels, vibfuse::bench::json_number(msgs).c_str(),
        vibfuse::bench::json_number(bytes).c_str(), vibfuse::bench::json_number(bcpu).c_str());
  }

  // 2. One gateway with `big` channels: what the uplink costs inside the daemon.
  {
    Gateway g(9999, big, port, dir / "spool-one", true);
    g.start();
    std::this_thread::sleep_for(std::chrono::seconds(3));
    const double pc0 = process_cpu_s();
    const auto t0 = Clock::now();
    std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
    const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
    const double pcpu = (process_cpu_s() - pc0) / wall;
    g.thread.request_stop();
    g.thread.join();
    std::printf(
        "one gateway: %d channels, indicators every 1 s: uplink CPU %.2f %% of a core "
        "(publisher thread + vf-mqtt-net, spool fsync every 1 s)\n",
        big, 100 * pcpu);
    std::printf("{\"gateway_channels\":%d,\"uplink_cpu_core\":%s}\n", big,
                vibfuse::bench::json_number(pcpu).c_str());
  }
  kill(broker, SIGTERM);
  waitpid(broker, nullptr, 0);
  fs::remove_all(dir);
  return 0;
}

const vibfuse::bench::Registrar reg{
    "mqtt-fleet",
    "MQTT uplink: N simulated gateways into a local mosquitto (messages/s, bytes/s, broker CPU); "
    "one 64-channel gateway's CPU",
    run};

}  // namespace
#endif
