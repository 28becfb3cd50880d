// vibfuse-bench modbus-poll [seconds] [plain_streams]: the Modbus source plugin's achieved poll
// rate against Debian's pymodbus server (tests/modbus/peer_server.py) on loopback, in plain mode
// (float32 registers at the schema's shortest poll period, 1 ms, one stream and several) and in
// block mode (one 100-register request: uint32 counter + 98 int16 samples; one stream and
// several). The plugin does not
// time its requests, so round trips are measured with the same library (libmodbus) in a
// back-to-back loop around each call. The peer is single-threaded Python: its CPU share (from
// /proc/<pid>/stat) is printed next to every figure, since near one core it is the bottleneck.
#include <fcntl.h>
#include <modbus.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "command.hpp"
#include "vibfuse/acquisition/block.hpp"
#include "vibfuse/acquisition/modbus/modbus_source.hpp"
#include "vibfuse/acquisition/source.hpp"
#include "vibfuse/config/schema.hpp"

namespace {

namespace acq = vibfuse::acquisition;
namespace mb = vibfuse::acquisition::modbus;
using Clock = std::chrono::steady_clock;

constexpr const char* kPython = "/usr/bin/python3";  // Debian's, where python3-pymodbus lives
// Peer block windows of 98 samples: the int16 block (b = 1, at 2000) is then exactly 100
// registers (2 counter + 98 samples), one request.
constexpr int kBlockSamples = 98;
constexpr int kBlockAddress = 2000;
// The peer's sample clock in block mode. Its updater moves the counter every ~4 ms, so 10 kHz
// puts ~40 new samples in each update, well inside the 98-sample window (no overruns expected).
constexpr double kPeerRateHz = 10000.0;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// User + system CPU seconds of process `pid`, from /proc/<pid>/stat (fields 14, 15).
double proc_cpu_s(pid_t pid) {
  // read(2), not an ifstream: GCC 12's -Wnull-dereference trips over istreambuf_iterator.
  const int fd = open(("/proc/" + std::to_string(pid) + "/stat").c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return 0.0;
  char buf[1024];
  const ssize_t n = read(fd, buf, sizeof buf - 1);
  close(fd);
  if (n <= 0) return 0.0;
  const std::string all(buf, static_cast<std::size_t>(n));
  const auto close_paren = all.rfind(')');  // the command name may contain spaces
  if (close_paren == std::string::npos) return 0.0;
  std::istringstream rest(all.substr(close_paren + 2));
  std::string field;
  unsigned long utime_ticks = 0;
  unsigned long stime_ticks = 0;
  for (int i = 3; i <= 15 && rest >> field; ++i) {
    if (i == 14) utime_ticks = std::stoul(field);
    if (i == 15) stime_ticks = std::stoul(field);
  }
  return static_cast<double>(utime_ticks + stime_ticks) / static_cast<double>(sysconf(_SC_CLK_TCK));
}

double self_cpu_s() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + static_cast<double>(t.tv_nsec) * 1e-9;
}

/// peer_server.py on loopback, killed (SIGKILL) and reaped on destruction; dies with us too.
class Peer {
 public:
  Peer() {
    int fds[2];
    if (pipe2(fds, O_CLOEXEC) != 0) throw std::runtime_error("pipe failed");
    std::vector<std::string> argv{
        kPython,   VIBFUSE_MODBUS_PEER,           "--tcp-port", "0",
        "--block", std::to_string(kBlockSamples), "--rate",     std::to_string(kPeerRateHz)};
    std::vector<char*> args;
    for (auto& a : argv) args.push_back(a.data());
    args.push_back(nullptr);
    pid_ = fork();
    if (pid_ == 0) {
      prctl(PR_SET_PDEATHSIG, SIGKILL);
      dup2(fds[1], STDOUT_FILENO);
      execv(args[0], args.data());
      _exit(127);
    }
    close(fds[1]);
    out_ = fds[0];
    const std::string line = wait_line(std::chrono::seconds(15));
    if (line.rfind("READY ", 0) != 0) {
      throw std::runtime_error("peer_server.py did not start (python3-pymodbus installed?)");
    }
    port_ = std::stoi(line.substr(6));
  }
  ~Peer() {
    ::kill(pid_, SIGKILL);
    waitpid(pid_, nullptr, 0);
    close(out_);
  }
  Peer(const Peer&) = delete;
  Peer& operator=(const Peer&) = delete;
  [[nodiscard]] int port() const { return port_; }
  [[nodiscard]] pid_t pid() const { return pid_; }

 private:
  std::string wait_line(std::chrono::milliseconds timeout) {
    const auto end = Clock::now() + timeout;
    std::string buf;
    while (Clock::now() < end) {
      pollfd p{out_, POLLIN, 0};
      if (::poll(&p, 1, 50) <= 0) continue;
      char c;
      if (read(out_, &c, 1) <= 0) return {};
      if (c == '\n') return buf;
      buf += c;
    }
    return {};
  }
  pid_t pid_ = -1;
  int out_ = -1;
  int port_ = 0;
};

struct Shares {
  double peer_core = 0.0;  ///< peer CPU seconds per wall second
  double self_core = 0.0;  ///< this process (plugin + consumer thread)
};

/// Runs the real plugin with `yaml` settings for `duration_s` on its own thread, with real
/// StreamQueues/StreamWriters and a consumer thread counting samples, and prints the figures.
void run_plugin(const char* label, const std::string& yaml, double nominal_rate_hz,
                unsigned registers_per_request, double duration_s, const Peer& peer) {
  vibfuse::config::Diagnostics d("modbus-poll");
  const auto node = vibfuse::config::load_string(yaml, d);
  auto plugin = acq::modbus_source_descriptor().create(vibfuse::config::RawNode{node, "settings"},
                                                       vibfuse::config::Context{d, "settings"});
  if (!plugin) throw std::runtime_error("settings rejected:\n" + d.to_string());
  auto* source = static_cast<mb::ModbusSource*>(plugin.get());
  const auto names = source->stream_names();
  std::vector<std::unique_ptr<acq::StreamQueue>> queues;
  std::vector<std::unique_ptr<acq::StreamWriter>> writers;
  acq::SourceContext ctx;
  acq::SourceCounters sc;
  acq::SourceMetrics metrics;
  for (std::size_t i = 0; i < names.size(); ++i) {
    queues.push_back(std::make_unique<acq::StreamQueue>(64));
    acq::StreamBinding b;
    b.name = names[i];
    b.nominal_rate_hz = nominal_rate_hz;
    writers.push_back(
        std::make_unique<acq::StreamWriter>(static_cast<std::uint32_t>(i), b, *queues.back()));
    ctx.writers.push_back(writers.back().get());
  }
  ctx.counters = &sc;
  ctx.metrics = &metrics;
  ctx.source_name = label;

  std::atomic<std::uint64_t> consumed{0};
  const auto drain = [&] {
    for (auto& q : queues) {
      while (auto* blk = q->pop()) {
        consumed.fetch_add(blk->count, std::memory_order_relaxed);
        q->recycle(blk);
      }
    }
  };
  const auto& mc = source->counters();
  // Counters from the moment the first poll went out: connection setup is not polling.
  {
    std::jthread runner([&](std::stop_token st) {
      ctx.stop = st;
      source->run(ctx);
    });
    std::jthread drainer([&](std::stop_token st) {
      while (!st.stop_requested()) {
        drain();
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
      }
    });
    while (mc.requests.load() == 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    const std::uint64_t req0 = mc.requests.load();
    const std::uint64_t samples0 = mc.samples.load();
    const double peer0 = proc_cpu_s(peer.pid());
    const double self0 = self_cpu_s();
    const auto t0 = Clock::now();
    std::this_thread::sleep_for(std::chrono::duration<double>(duration_s));
    const double wall_s = seconds_since(t0);
    const auto requests = static_cast<double>(mc.requests.load() - req0);
    const auto samples = static_cast<double>(mc.samples.load() - samples0);
    const Shares sh{(proc_cpu_s(peer.pid()) - peer0) / wall_s, (self_cpu_s() - self0) / wall_s};
    runner.request_stop();
    runner.join();
    drainer.request_stop();
    drainer.join();
    drain();
    std::uint64_t exceptions = 0;
    for (const auto& e : mc.exceptions) exceptions += e.load();
    std::printf(
        "%-26s %9.0f req/s %10.0f reg/s %9.0f samples/s %7.3f ms/req  peer %.2f core  "
        "bench %.2f core\n",
        label, requests / wall_s, requests * registers_per_request / wall_s, samples / wall_s,
        requests > 0 ? wall_s * 1e3 / requests : 0.0, sh.peer_core, sh.self_core);
    std::printf(
        "%-26s counters: timeouts %llu link_errors %llu bad_frames %llu exceptions %llu "
        "lost_samples %llu repeated_reads %llu torn_reads %llu reconnects %llu index_gaps %llu; "
        "consumed %llu "
        "of %llu samples\n",
        "", static_cast<unsigned long long>(mc.timeouts.load()),
        static_cast<unsigned long long>(mc.link_errors.load()),
        static_cast<unsigned long long>(mc.bad_frames.load()),
        static_cast<unsigned long long>(exceptions),
        static_cast<unsigned long long>(mc.lost_samples.load()),
        static_cast<unsigned long long>(mc.repeated_reads.load()),
        static_cast<unsigned long long>(mc.torn_reads.load()),
        static_cast<unsigned long long>(sc.reconnects.load()),
        static_cast<unsigned long long>(sc.gaps.load()),
        static_cast<unsigned long long>(consumed.load()),
        static_cast<unsigned long long>(mc.samples.load()));
  }
}

/// Back-to-back libmodbus reads of `count` registers for `duration_s`: the round-trip
/// distribution that the plugin's poll loop sees (it calls the same function, one request at a
/// time on one connection).
void run_round_trips(int count, double duration_s, const Peer& peer) {
  std::unique_ptr<modbus_t, void (*)(modbus_t*)> m(
      modbus_new_tcp_pi("127.0.0.1", std::to_string(peer.port()).c_str()), [](modbus_t* c) {
        modbus_close(c);
        modbus_free(c);
      });
  if (!m || modbus_connect(m.get()) == -1) throw std::runtime_error("libmodbus connect failed");
  modbus_set_response_timeout(m.get(), 2, 0);
  std::vector<std::uint16_t> regs(static_cast<std::size_t>(count));
  std::vector<double> rtt_us;
  rtt_us.reserve(200000);
  unsigned long errors = 0;
  const double peer0 = proc_cpu_s(peer.pid());
  const auto t0 = Clock::now();
  const int address = count == 2 ? 300 : kBlockAddress;
  while (seconds_since(t0) < duration_s) {
    const auto a = Clock::now();
    const int rc = modbus_read_registers(m.get(), address, count, regs.data());
    const auto b = Clock::now();
    if (rc != count) {
      ++errors;
      continue;
    }
    rtt_us.push_back(std::chrono::duration<double, std::micro>(b - a).count());
  }
  const double wall_s = seconds_since(t0);
  const double peer_core = (proc_cpu_s(peer.pid()) - peer0) / wall_s;
  std::sort(rtt_us.begin(), rtt_us.end());
  double sum = 0;
  for (double v : rtt_us) sum += v;
  const auto q = [&](double p) {
    return rtt_us.empty()
               ? 0.0
               : rtt_us[std::min(rtt_us.size() - 1,
                                 static_cast<std::size_t>(p * static_cast<double>(rtt_us.size())))];
  };
  const auto n = static_cast<double>(rtt_us.size());
  std::printf(
      "libmodbus %3d registers     %9.0f req/s  round trip mean %.0f us p50 %.0f us p99 %.0f us "
      "max %.0f us  errors %lu  peer %.2f core\n",
      count, n / wall_s, n > 0 ? sum / n : 0.0, q(0.50), q(0.99),
      rtt_us.empty() ? 0.0 : rtt_us.back(), errors, peer_core);
}

std::string tcp_header(int port) {
  return "transport: tcp\nhost: 127.0.0.1\nport: " + std::to_string(port) +
         "\nresponse_timeout_s: 1\nstreams:\n";
}

int run(const std::vector<std::string>& args) {
  double duration_s = 5.0;
  int plain_streams = 8;
  CLI::App app{"Modbus plugin poll rate against the pymodbus test peer",
               "vibfuse-bench modbus-poll"};
  app.add_option("seconds,--seconds", duration_s, "each case's run, s")->check(CLI::PositiveNumber);
  app.add_option("streams,--streams", plain_streams, "streams of the many-stream cases")
      ->check(CLI::PositiveNumber);
  if (const int rc = vibfuse::bench::parse_args(app, args); rc >= 0) return rc;
  Peer peer;
  std::printf(
      "pymodbus peer pid %d on 127.0.0.1:%d (block window %d samples at %.0f Hz); %.1f s per "
      "run\n",
      static_cast<int>(peer.pid()), peer.port(), kBlockSamples, kPeerRateHz, duration_s);
  // Plain mode: one float32 (2 registers) per request; 1 ms is the schema's shortest period,
  // so one stream is capped at 1000 polls/s and several streams share the one connection.
  const std::string plain =
      "{address: 300, type: float32, poll_period_s: 0.001}\n";  // the peer's live register
  run_plugin("plain 1 stream @1ms", tcp_header(peer.port()) + "  - {name: p0, " + plain.substr(1),
             1000.0, 2, duration_s, peer);
  std::string many = tcp_header(peer.port());
  for (int i = 0; i < plain_streams; ++i)
    many += "  - {name: p" + std::to_string(i) + ", " + plain.substr(1);
  const std::string many_label = "plain " + std::to_string(plain_streams) + " streams @1ms";
  run_plugin(many_label.c_str(), many, 1000.0, 2, duration_s, peer);
  // Block mode: counter (uint32 ABCD) at 2000, 98 int16 samples after it: one 100-register read.
  const std::string block =
      tcp_header(peer.port()) + "  - {name: b, address: " + std::to_string(kBlockAddress + 2) +
      ", type: int16, poll_period_s: 0.001, block: {counter_address: " +
      std::to_string(kBlockAddress) +
      ", counter_type: uint32, samples: " + std::to_string(kBlockSamples) + "}}\n";
  run_plugin("block 100 regs @1ms", block, kPeerRateHz, 100, duration_s, peer);
  // Several block streams on the one connection: block mode does not drop late ticks (a late
  // poll still reads the window), so this shows the connection's register ceiling.
  std::string blocks = tcp_header(peer.port());
  for (int i = 0; i < plain_streams; ++i) {
    blocks += "  - {name: b" + std::to_string(i) + block.substr(block.find(", address:"));
  }
  const std::string blocks_label = "block " + std::to_string(plain_streams) + " x 100 regs @1ms";
  run_plugin(blocks_label.c_str(), blocks, kPeerRateHz, 100, duration_s, peer);
  run_round_trips(2, duration_s, peer);
  run_round_trips(100, duration_s, peer);
  return 0;
}

const vibfuse::bench::Registrar kRegistrar{
    "modbus-poll",
    "Modbus plugin poll rate against the pymodbus test peer on loopback ([seconds] [streams])",
    run};

}  // namespace
