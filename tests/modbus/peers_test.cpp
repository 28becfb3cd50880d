// The modbus plugin against independent peers: Debian's pymodbus server (peer_server.py) over
// TCP on loopback and over a socat pty pair in RTU mode, and a TCP listener that never answers.
// Expected values come from the peer's documented layout (encoded there by Python's struct
// module), never from the plugin. Every child process dies with this test process
// (PR_SET_PDEATHSIG) and is killed and reaped by its owner's destructor; a SIGALRM watchdog bounds
// the whole binary.
// Over 400 lines: one fixture per peer (TCP server, RTU over a pty pair, a silent listener) and
// the tests that share them; a split would start the peers twice.
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "vibfuse/acquisition/modbus/modbus_source.hpp"
#include "vibfuse/acquisition/source.hpp"
#include "vibfuse/config/schema.hpp"

namespace acq = vibfuse::acquisition;
namespace mb = vibfuse::acquisition::modbus;
using namespace std::chrono_literals;

namespace {

// Bounds the binary even if a peer or the plugin hangs: the default SIGALRM action terminates
// the process, and the children follow through PR_SET_PDEATHSIG.
const bool kWatchdog = [] {
  alarm(120);
  return true;
}();

constexpr const char* kPython = "/usr/bin/python3";  // Debian's, where python3-pymodbus lives

/// A child process with its stdout on a pipe. Killed (SIGKILL) and reaped on destruction.
class Child {
 public:
  explicit Child(std::vector<std::string> argv) {
    int fds[2];
    if (pipe2(fds, O_CLOEXEC) != 0) throw std::runtime_error("pipe failed");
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
  }
  ~Child() {
    kill_now();
    if (out_ >= 0) close(out_);
  }
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;

  void kill_now() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
      pid_ = -1;
    }
  }
  /// The first stdout line starting with `prefix` (without it), or "" after `timeout`.
  std::string wait_line(const std::string& prefix, std::chrono::milliseconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    std::string buf;
    while (std::chrono::steady_clock::now() < end) {
      pollfd p{out_, POLLIN, 0};
      if (::poll(&p, 1, 50) <= 0) continue;
      char c;
      const auto n = read(out_, &c, 1);
      if (n <= 0) return {};
      if (c != '\n') {
        buf += c;
        continue;
      }
      if (buf.rfind(prefix, 0) == 0) return buf.substr(prefix.size());
      buf.clear();
    }
    return {};
  }

 private:
  pid_t pid_ = -1;
  int out_ = -1;
};

/// peer_server.py over TCP on loopback; reports its port.
struct TcpPeer {
  explicit TcpPeer(int want_port = 0, double epoch = 0, int block = 64, double rate = 200) {
    std::vector<std::string> a{
        kPython,   VIBFUSE_MODBUS_PEER,   "--tcp-port", std::to_string(want_port),
        "--block", std::to_string(block), "--rate",     std::to_string(rate)};
    if (epoch > 0) {
      char e[64];
      std::snprintf(e, sizeof e, "%.6f", epoch);
      a.insert(a.end(), {"--epoch", e});
    }
    child = std::make_unique<Child>(a);
    const auto p = child->wait_line("READY ", 15s);
    if (p.empty()) throw std::runtime_error("peer_server.py did not start (python3-pymodbus?)");
    port = std::stoi(p);
  }
  std::unique_ptr<Child> child;
  int port = 0;
};

// The peer's waveform (peer_server.py docstring): w(i) = (37 i mod 2001) - 1000.
double w(std::int64_t i) {
  return static_cast<double>((37 * i) % 2001) - 1000.0;
}

struct Got {
  std::int64_t index;
  double value;
  std::uint32_t flags;
};

/// One plugin instance with real StreamQueues/StreamWriters, its run() on a thread and a
/// consumer thread draining the queues into vectors.
class Harness {
 public:
  explicit Harness(const std::string& settings_yaml, double rate_hz = 0.0) {
    vibfuse::config::Diagnostics d("test");
    const auto node = vibfuse::config::load_string(settings_yaml, d);
    auto plugin = acq::modbus_source_descriptor().create(vibfuse::config::RawNode{node, "settings"},
                                                         vibfuse::config::Context{d, "settings"});
    if (!plugin) throw std::runtime_error("settings rejected:\n" + d.to_string());
    source_.reset(static_cast<mb::ModbusSource*>(plugin.release()));
    const auto names = source_->stream_names();
    got_.resize(names.size());
    for (std::size_t i = 0; i < names.size(); ++i) {
      queues_.push_back(std::make_unique<acq::StreamQueue>(64));
      acq::StreamBinding b;
      b.name = names[i];
      b.nominal_rate_hz = rate_hz;
      writers_.push_back(
          std::make_unique<acq::StreamWriter>(static_cast<std::uint32_t>(i), b, *queues_.back()));
      ctx_.writers.push_back(writers_.back().get());
    }
    ctx_.counters = &counters_;
    ctx_.metrics = &metrics_;
    ctx_.source_name = "test";
  }
  ~Harness() { stop(); }

  void start() {
    runner_ = std::jthread([this](std::stop_token st) {
      ctx_.stop = st;
      try {
        source_->run(ctx_);
      } catch (const std::exception& e) {
        std::lock_guard l(m_);
        error_ = e.what();
      }
    });
    drainer_ = std::jthread([this](std::stop_token st) {
      while (!st.stop_requested()) {
        drain();
        std::this_thread::sleep_for(2ms);
      }
    });
  }
  void stop() {
    if (runner_.joinable()) {
      runner_.request_stop();
      runner_.join();
    }
    if (drainer_.joinable()) {
      drainer_.request_stop();
      drainer_.join();
    }
    drain();
  }
  std::vector<Got> got(std::size_t stream) {
    std::lock_guard l(m_);
    return got_.at(stream);
  }
  std::size_t count(std::size_t stream) {
    std::lock_guard l(m_);
    return got_.at(stream).size();
  }
  std::string error() {
    std::lock_guard l(m_);
    return error_;
  }
  /// Waits (bounded) until `pred` holds; returns whether it did.
  static bool wait_for(const std::function<bool()>& pred, std::chrono::milliseconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      if (pred()) return true;
      std::this_thread::sleep_for(10ms);
    }
    return pred();
  }

  const mb::ModbusCounters& mc() const { return source_->counters(); }
  acq::SourceCounters& sc() { return counters_; }
  /// The value of the plugin's series `name` with `labels` (as the daemon would export it), or
  /// -1 when the plugin did not declare it.
  double series(std::string_view name, const acq::MetricLabels& labels = {}) const {
    const acq::MetricSeries* s = metrics_.find(name, labels);
    return s != nullptr ? s->cell.value() : -1.0;
  }
  /// The connection-state series' state index (ConnectionState), -1 when not declared.
  double state() const { return series("vibfuse_source_connection_state"); }

 private:
  void drain() {
    for (std::size_t i = 0; i < queues_.size(); ++i) {
      while (auto* b = queues_[i]->pop()) {
        {
          std::lock_guard l(m_);
          for (std::uint32_t k = 0; k < b->count; ++k) {
            got_[i].push_back({b->first_index + k, b->samples[k], k == 0 ? b->flags : 0U});
          }
        }
        queues_[i]->recycle(b);
      }
    }
  }

  std::unique_ptr<mb::ModbusSource> source_;
  std::vector<std::unique_ptr<acq::StreamQueue>> queues_;
  std::vector<std::unique_ptr<acq::StreamWriter>> writers_;
  acq::SourceContext ctx_;
  acq::SourceCounters counters_;
  acq::SourceMetrics metrics_;
  std::mutex m_;
  std::vector<std::vector<Got>> got_;
  std::string error_;
  std::jthread runner_, drainer_;
};

std::uint64_t load(const std::atomic<std::uint64_t>& a) {
  return a.load();
}

/// Every sample's value matches the waveform at its index, and indices strictly increase.
void expect_waveform(const std::vector<Got>& g, const std::function<double(std::int64_t)>& f) {
  for (std::size_t k = 0; k < g.size(); ++k) {
    ASSERT_EQ(g[k].value, f(g[k].index)) << "sample " << k << " index " << g[k].index;
    if (k > 0) {
      ASSERT_GT(g[k].index, g[k - 1].index);
    }
  }
}

const char* const kTypes[] = {"int16", "uint16", "int32", "uint32", "float32"};
const char* const kOrders[] = {"ABCD", "CDAB", "BADC", "DCBA"};
const double kStatic[] = {-12345, 54321, -123456789, 3000000000.0, -1234.5};

}  // namespace

TEST(ModbusPeerTcp, PlainRegistersEveryTypeOrderAndScaling) {
  TcpPeer peer;
  std::string yaml = "transport: tcp\nhost: 127.0.0.1\nport: " + std::to_string(peer.port) +
                     "\nresponse_timeout_s: 2\nstreams:\n";
  for (int t = 0; t < 5; ++t) {
    for (int o = 0; o < 4; ++o) {
      yaml += "  - {name: s" + std::to_string(t * 4 + o) +
              ", address: " + std::to_string(100 + 2 * (4 * t + o)) + ", type: " + kTypes[t] +
              ", order: " + kOrders[o] + ", scale: 0.5, offset: 3, poll_period_s: 0.2" +
              (o == 1 ? ", function: input" : "") + "}\n";
    }
  }
  yaml += "  - {name: nan, address: 200, type: float32, poll_period_s: 0.2}\n";
  yaml += "  - {name: inf, address: 202, type: float32, poll_period_s: 0.2}\n";
  yaml += "  - {name: ranged, address: 100, type: int16, valid_min: -100, poll_period_s: 0.2}\n";
  yaml += "  - {name: live, address: 300, type: float32, poll_period_s: 0.05}\n";
  Harness h(yaml);
  h.start();
  ASSERT_TRUE(Harness::wait_for(
      [&] {
        for (std::size_t s = 0; s < 20; ++s) {
          if (h.count(s) < 3) return false;
        }
        return h.count(23) >= 20;
      },
      10s));
  h.stop();
  EXPECT_EQ(h.error(), "");
  for (int t = 0; t < 5; ++t) {
    for (int o = 0; o < 4; ++o) {
      SCOPED_TRACE(std::string(kTypes[t]) + " " + kOrders[o]);
      for (const auto& g : h.got(static_cast<std::size_t>(t * 4 + o))) {
        ASSERT_EQ(g.value, kStatic[t] * 0.5 + 3);
      }
    }
  }
  EXPECT_EQ(h.count(20), 0U) << "NaN passed on";
  EXPECT_EQ(h.count(21), 0U) << "inf passed on";
  EXPECT_EQ(h.count(22), 0U) << "out-of-range value passed on";
  EXPECT_GE(load(h.mc().rejected_values), 9U);
  // The live register follows the waveform: each value is w(j)/8 for one j mod 2001 (37 is
  // invertible mod 2001 = 3 * 23 * 29), and j moves forward from poll to poll.
  int inv37 = 1;
  while ((37 * inv37) % 2001 != 1) ++inv37;
  const auto live = h.got(23);
  std::set<int> distinct;
  for (std::size_t k = 0; k < live.size(); ++k) {
    const double v8 = live[k].value * 8.0;
    ASSERT_EQ(v8, std::round(v8));
    ASSERT_GE(v8, -1000.0);
    ASSERT_LE(v8, 1000.0);
    const int j = static_cast<int>((static_cast<long>(v8 + 1000.0) * inv37) % 2001);
    distinct.insert(j);
    if (k > 0) {
      const int prev =
          static_cast<int>((static_cast<long>(live[k - 1].value * 8.0 + 1000.0) * inv37) % 2001);
      EXPECT_LT((j - prev + 2001) % 2001, 1000) << "live value went backwards at " << k;
    }
  }
  EXPECT_GE(distinct.size(), 10U);
  EXPECT_EQ(load(h.sc().reconnects), 0U);
}

TEST(ModbusPeerTcp, BlockModeWaveformIndicesAndSplitReads) {
  TcpPeer peer;
  // Block b of the peer at B = 1000 (b+1): uint32 counter at B, window at B+2, uint16 counter
  // after the window. Window of 64 float32 = 130 registers with its counter: 2 requests at 125,
  // and 4 at the 40-register limit of the second device setting below.
  const std::string common = "transport: tcp\nhost: 127.0.0.1\nport: " + std::to_string(peer.port) +
                             "\nresponse_timeout_s: 2\n";
  Harness h(common + R"(streams:
  - {name: f, address: 1002, type: float32, order: CDAB, scale: 2, offset: -1, poll_period_s: 0.05,
     block: {counter_address: 1000, counter_type: uint32, samples: 64}}
  - {name: i, address: 2002, type: int16, order: ABCD, poll_period_s: 0.05,
     block: {counter_address: 2066, counter_type: uint16, samples: 64}}
  - {name: u, address: 3002, type: uint32, order: DCBA, function: input, poll_period_s: 0.05,
     block: {counter_address: 3000, counter_type: uint32, samples: 64}}
)",
            200.0);
  Harness small(common + R"(max_registers_per_request: 40
streams:
  - {name: s, address: 4002, type: int32, order: BADC, poll_period_s: 0.05,
     block: {counter_address: 4000, counter_type: uint32, samples: 64}}
)",
                200.0);
  h.start();
  small.start();
  ASSERT_TRUE(Harness::wait_for(
      [&] {
        return h.count(0) >= 300 && h.count(1) >= 300 && h.count(2) >= 300 && small.count(0) >= 300;
      },
      15s));
  h.stop();
  small.stop();
  EXPECT_EQ(h.error(), "");
  // w/8 is exact in float32, so the float the peer packed is w/8 itself.
  expect_waveform(h.got(0), [](std::int64_t i) { return w(i) / 8.0 * 2.0 - 1.0; });
  expect_waveform(h.got(1), [](std::int64_t i) { return w(i); });
  expect_waveform(h.got(2), [](std::int64_t i) { return 100000.0 * (w(i) + 1000.0) + 7.0; });
  expect_waveform(small.got(0), [](std::int64_t i) { return 100000.0 * w(i); });
  // Indices are the device's sample numbers: the peer started 100 s in the past at 200 Hz.
  EXPECT_GT(h.got(0).front().index, 19000);
  // 64 int32 + counter = 130 registers at 40 per request: 4 requests plus the counter re-read.
  EXPECT_GE(load(small.mc().requests), 5U);
}

TEST(ModbusPeerTcp, ServerRestartReconnectsCountsGapKeepsIndices) {
  const double epoch =
      std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count() -
      50.0;
  auto peer = std::make_unique<TcpPeer>(0, epoch);
  const int port = peer->port;
  Harness h("transport: tcp\nhost: 127.0.0.1\nport: " + std::to_string(port) + R"(
response_timeout_s: 0.5
reconnect_initial_s: 0.05
reconnect_max_s: 0.2
streams:
  - {name: i, address: 2002, type: int16, poll_period_s: 0.05,
     block: {counter_address: 2066, counter_type: uint16, samples: 64}}
)",
            200.0);
  h.start();
  ASSERT_TRUE(Harness::wait_for([&] { return h.count(0) >= 100; }, 10s));
  constexpr double kConnected = static_cast<double>(acq::ConnectionState::connected);
  constexpr double kDisconnected = static_cast<double>(acq::ConnectionState::disconnected);
  EXPECT_EQ(h.state(), kConnected);
  peer->child->kill_now();  // a DAQ whose Modbus side reboots; acquisition runs on
  ASSERT_TRUE(Harness::wait_for([&] { return h.sc().connected.load() == 0; }, 5s));
  // Between attempts the state series reads disconnected (a connect attempt briefly reads
  // connecting: loopback refuses at once, so waiting for disconnected is bounded).
  EXPECT_TRUE(Harness::wait_for([&] { return h.state() == kDisconnected; }, 5s));
  std::this_thread::sleep_for(1s);  // 200 samples, more than the 64-sample window
  const std::size_t before = h.count(0);
  peer = std::make_unique<TcpPeer>(port, epoch);
  ASSERT_TRUE(Harness::wait_for([&] { return h.count(0) >= before + 100; }, 10s));
  EXPECT_EQ(h.state(), kConnected);
  const acq::MetricLabels dev{{"device", "127.0.0.1:" + std::to_string(port)}};
  EXPECT_GE(h.series("vibfuse_source_modbus_connect_failures_total", dev), 1.0);
  h.stop();
  EXPECT_EQ(h.state(), kDisconnected);  // a stopped source is not connected
  // The exported series carry exactly the plugin's own counts.
  EXPECT_EQ(h.series("vibfuse_source_modbus_lost_samples_total", dev),
            static_cast<double>(load(h.mc().lost_samples)));
  EXPECT_EQ(h.series("vibfuse_source_modbus_samples_total", dev),
            static_cast<double>(load(h.mc().samples)));
  EXPECT_EQ(h.series("vibfuse_source_modbus_connect_failures_total", dev),
            static_cast<double>(load(h.mc().connect_failures)));
  // An outage is shown by the connection state, not reported as falling behind: the window open
  // at the failure is dropped and the first after the reconnect excludes the outage's gap.
  EXPECT_EQ(h.series("vibfuse_source_behind_nominal_rate_windows_total", dev), 0.0);
  EXPECT_EQ(h.error(), "");
  EXPECT_GE(load(h.sc().reconnects), 1U);
  EXPECT_GT(load(h.sc().errors), 0U);
  EXPECT_GE(load(h.mc().lost_samples), 200U - 64U);
  EXPECT_EQ(load(h.sc().gaps), load(h.mc().lost_samples));
  const auto g = h.got(0);
  expect_waveform(g, [](std::int64_t i) { return w(i); });
  // Exactly one hole, flagged, spanning at least the outage.
  int holes = 0;
  for (std::size_t k = 1; k < g.size(); ++k) {
    if (g[k].index != g[k - 1].index + 1) {
      ++holes;
      EXPECT_GE(g[k].index - g[k - 1].index - 1, 200 - 64);
      EXPECT_NE(g[k].flags & acq::kBlockGapBefore, 0U);
    }
  }
  EXPECT_EQ(holes, 1);
}

TEST(ModbusPeerTcp, ExceptionResponsesCountedByCodeConnectionKept) {
  TcpPeer peer;
  Harness h("transport: tcp\nhost: 127.0.0.1\nport: " + std::to_string(peer.port) + R"(
streams:
  - {name: missing, address: 7000, type: float32, poll_period_s: 0.05}
  - {name: ok, address: 116, type: int32, order: ABCD, poll_period_s: 0.05}
)");
  h.start();
  ASSERT_TRUE(
      Harness::wait_for([&] { return load(h.mc().exceptions[2]) >= 5 && h.count(1) >= 5; }, 10s));
  // An exception keeps the connection: the state series reads connected throughout.
  EXPECT_EQ(h.state(), static_cast<double>(acq::ConnectionState::connected));
  h.stop();
  EXPECT_EQ(h.error(), "");
  EXPECT_EQ(h.count(0), 0U);
  for (std::size_t code = 0; code < h.mc().exceptions.size(); ++code) {
    if (code != 2) {
      EXPECT_EQ(load(h.mc().exceptions[code]), 0U) << "code " << code;
    }
  }
  // The exported series: code="2" moved (as many as the plugin counted, at least the 5 waited
  // for), every other code stayed at zero; an exception is not a timeout or a bad frame.
  const std::string device = "127.0.0.1:" + std::to_string(peer.port);
  const char* const kExc = "vibfuse_source_modbus_exceptions_total";
  EXPECT_GE(h.series(kExc, {{"device", device}, {"code", "2"}}), 5.0);
  EXPECT_EQ(h.series(kExc, {{"device", device}, {"code", "2"}}),
            static_cast<double>(load(h.mc().exceptions[2])));
  for (const char* code : {"1", "3", "4", "5", "6", "7", "8", "9", "10", "11", "other"}) {
    EXPECT_EQ(h.series(kExc, {{"device", device}, {"code", code}}), 0.0) << "code " << code;
  }
  EXPECT_EQ(h.series("vibfuse_source_modbus_timeouts_total"), 0.0);
  EXPECT_EQ(h.series("vibfuse_source_modbus_bad_frames_total"), 0.0);
  for (const auto& g : h.got(1)) ASSERT_EQ(g.value, -123456789.0);  // int32 ABCD static
  EXPECT_EQ(load(h.sc().reconnects), 0U);
  EXPECT_EQ(load(h.mc().timeouts), 0U);
}

TEST(ModbusPeerTcp, BehindNominalRateWhenPollsOverrunTheDeviceWindow) {
  // The peer adds 200 samples/s to a 64-sample window (0.32 s). Polling every 0.5 s loses
  // 100 - 64 = 36 samples per poll (36 % of the nominal samples): behind. Polling every 0.05 s
  // loses nothing: not behind.
  TcpPeer peer;
  const std::string head = "transport: tcp\nhost: 127.0.0.1\nport: " + std::to_string(peer.port);
  const auto stream = [](const char* period) {
    return std::string("\nstreams:\n  - {name: i, address: 2002, type: int16, poll_period_s: ") +
           period + ", block: {counter_address: 2066, counter_type: uint16, samples: 64}}\n";
  };
  Harness slow(head + stream("0.5"), 200.0);
  Harness fast(head + stream("0.05"), 200.0);
  slow.start();
  fast.start();
  const char* const kWindows = "vibfuse_source_behind_nominal_rate_windows_total";
  const char* const kBehind = "vibfuse_source_behind_nominal_rate";
  // Two closed windows each (the first opens after the first poll): bounded, not a timing test.
  ASSERT_TRUE(Harness::wait_for([&] { return slow.series(kWindows) >= 2.0; }, 15s));
  EXPECT_EQ(slow.series(kBehind), 1.0);
  EXPECT_GT(load(slow.mc().lost_samples), 0U);
  ASSERT_TRUE(Harness::wait_for([&] { return fast.count(0) >= 500; }, 15s));  // 2.5 s of samples
  fast.stop();
  slow.stop();
  EXPECT_EQ(fast.series(kBehind), 0.0);
  EXPECT_EQ(fast.series(kWindows), 0.0);
  EXPECT_EQ(load(fast.mc().lost_samples), 0U);
}

TEST(ModbusPeerTcp, SilentServerTimesOutWhileAnotherDeviceDelivers) {
  // A listener that never accepts: the kernel completes the handshake, nobody ever answers.
  const int lsock = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  ASSERT_GE(lsock, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(bind(lsock, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  ASSERT_EQ(listen(lsock, 16), 0);
  socklen_t len = sizeof a;
  getsockname(lsock, reinterpret_cast<sockaddr*>(&a), &len);
  const int silent_port = ntohs(a.sin_port);
  TcpPeer peer(0, 0, 64, 100);
  Harness dead("transport: tcp\nhost: 127.0.0.1\nport: " + std::to_string(silent_port) + R"(
response_timeout_s: 0.2
reconnect_initial_s: 0.05
reconnect_max_s: 0.1
streams:
  - {name: d, address: 2002, type: int16, poll_period_s: 0.05,
     block: {counter_address: 2066, samples: 64}}
)",
               100.0);
  Harness live("transport: tcp\nhost: 127.0.0.1\nport: " + std::to_string(peer.port) + R"(
streams:
  - {name: l, address: 2002, type: int16, poll_period_s: 0.05,
     block: {counter_address: 2066, samples: 64}}
)",
               100.0);
  dead.start();
  live.start();
  ASSERT_TRUE(Harness::wait_for(
      [&] { return load(dead.mc().timeouts) >= 3 && live.count(0) >= 150; }, 15s));
  dead.stop();
  live.stop();
  close(lsock);
  EXPECT_EQ(dead.count(0), 0U);
  EXPECT_GE(load(dead.sc().reconnects), 2U);
  EXPECT_EQ(dead.sc().connected.load(), 0);
  // The live device's 0.64 s window at 100 Hz is polled every 0.05 s: it loses nothing while the
  // dead device's requests time out on their own thread.
  EXPECT_EQ(load(live.mc().lost_samples), 0U);
  EXPECT_EQ(load(live.sc().gaps), 0U);
  EXPECT_EQ(load(live.mc().timeouts), 0U);
  expect_waveform(live.got(0), [](std::int64_t i) { return w(i); });
}

TEST(ModbusPeerRtu, PymodbusOverSocatPtyPair) {
  char tmpl[] = "/tmp/vibfuse-modbus-rtu-XXXXXX";
  ASSERT_NE(mkdtemp(tmpl), nullptr);
  const std::filesystem::path dir(tmpl);
  const std::string server_end = (dir / "server").string(), client_end = (dir / "client").string();
  struct Cleanup {
    std::filesystem::path d;
    ~Cleanup() {
      std::error_code ec;
      std::filesystem::remove_all(d, ec);
    }
  } cleanup{dir};
  Child socat({"/usr/bin/socat", "-d", "-d", "pty,raw,echo=0,link=" + server_end,
               "pty,raw,echo=0,link=" + client_end});
  ASSERT_TRUE(Harness::wait_for(
      [&] { return std::filesystem::exists(server_end) && std::filesystem::exists(client_end); },
      5s));
  Child server({kPython, VIBFUSE_MODBUS_PEER, "--rtu", server_end, "--baud", "38400", "--parity",
                "N", "--block", "16"});
  ASSERT_FALSE(server.wait_line("READY ", 15s).empty()) << "RTU peer did not start";
  Harness h("transport: rtu\ndevice: " + client_end + R"(
baud: 38400
parity: N  # a pty rejects parity (EINVAL); a real RS-485 line would use E
unit_id: 1
response_timeout_s: 1
pause_between_requests_s: 0.005
streams:
  - {name: f, address: 138, type: float32, order: DCBA, poll_period_s: 0.1}
  - {name: b, address: 2002, type: int16, poll_period_s: 0.05,
     block: {counter_address: 2018, samples: 16}}
)",
            200.0);
  h.start();
  ASSERT_TRUE(Harness::wait_for([&] { return h.count(0) >= 5 && h.count(1) >= 60; }, 15s));
  h.stop();
  EXPECT_EQ(h.error(), "");
  for (const auto& g : h.got(0)) ASSERT_EQ(g.value, -1234.5);
  expect_waveform(h.got(1), [](std::int64_t i) { return w(i); });
  EXPECT_EQ(load(h.mc().bad_frames), 0U);
}
