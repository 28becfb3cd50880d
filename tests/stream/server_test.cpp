// Stream server behaviour over real loopback sockets: several clients with one that never reads,
// the connection limit, the HTTP waveform/spectrum API (checked with curl, an independent client)
// and vibfuse-tap's CSV and WAV output (WAV read back with sox, an independent reader).
// Over 400 lines: the socket, HTTP and vibfuse-tap tests share one server harness (harness.hpp)
// and its child-process helpers.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <latch>
#include <numbers>
#include <sstream>
#include <thread>

#include "harness.hpp"
#include "vibfuse/stream/client.hpp"

using namespace vibfuse;
using namespace vibfuse::stream;
using vibfuse::test::PublisherHarness;
using vibfuse::test::test_value;

namespace {

std::vector<outputs::ChannelInfo> two_channels() {
  return {{0, "mill.de.x", 25600.0, {}}, {1, "mill.nde.y", 25600.0, {}}};
}

StreamSettings local_settings() {
  StreamSettings s;
  s.listen = "127.0.0.1:0";
  s.poll_period_s = 0.0005;
  return s;
}

std::string run_capture(const std::string& cmd) {
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (p == nullptr) return out;
  char buf[65536];
  std::size_t n = 0;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  pclose(p);
  return out;
}

/// GET via curl; returns {status, body}.
std::pair<int, std::string> http_get(std::uint16_t port, const std::string& target) {
  const auto out = run_capture(
      "curl -s -m 5 -w '\\n%{http_code}' 'http://127.0.0.1:" + std::to_string(port) + target + "'");
  const auto nl = out.rfind('\n');
  if (nl == std::string::npos) return {0, out};
  return {std::atoi(out.c_str() + nl + 1), out.substr(0, nl)};
}

/// The numbers of the JSON array `"key":[...]` (a flat array of numbers).
std::vector<double> json_array(const std::string& body, const std::string& key) {
  std::vector<double> v;
  auto at = body.find("\"" + key + "\":[");
  if (at == std::string::npos) return v;
  const char* p = body.c_str() + at + key.size() + 4;
  while (*p != ']' && *p != '\0') {
    char* end = nullptr;
    v.push_back(std::strtod(p, &end));
    if (end == p) break;
    p = end;
    if (*p == ',') ++p;
  }
  return v;
}

/// What one reading client saw.
struct Seen {
  std::uint64_t blocks = 0;
  std::uint64_t dropped = 0;
  std::uint64_t bad_samples = 0;
  std::uint64_t out_of_order = 0;
  std::int64_t next_index[2] = {-1, -1};
  std::atomic<std::uint64_t> progress{0};

  void take(const Received& r) {
    const auto& d = r.data;
    ++blocks;
    dropped += d.dropped;
    if (d.channel > 1) {
      ++bad_samples;
      return;
    }
    // Every block holds 512 samples, so a loss reported in `dropped` accounts exactly for the
    // jump in first_index.
    if (next_index[d.channel] >= 0 &&
        d.first_index != next_index[d.channel] + 512 * static_cast<std::int64_t>(d.dropped)) {
      ++out_of_order;
    }
    next_index[d.channel] = d.first_index + d.count;
    for (std::uint32_t i = 0; i < d.count; ++i) {
      if (r.samples[i] != static_cast<float>(test_value(d.channel, d.first_index + i))) {
        ++bad_samples;
      }
    }
    progress.store(blocks);
  }
};

}  // namespace

TEST(StreamServer, SlowClientLosesOnlyItsOwnBlocks) {
  auto s = local_settings();
  s.client_queue_blocks = 64;
  s.send_buffer_bytes = 16384;
  PublisherHarness h(s, two_channels());
  constexpr int kFast = 3;
  constexpr std::uint32_t kBlocks = 1500;  // per channel, 512 samples each: ~3 MB per client
  std::latch subscribed(kFast + 1);
  std::vector<std::unique_ptr<Seen>> seen;
  for (int i = 0; i < kFast; ++i) seen.push_back(std::make_unique<Seen>());
  std::vector<std::thread> readers;
  for (int i = 0; i < kFast; ++i) {
    readers.emplace_back([&, i] {
      StreamClient c;
      c.connect("127.0.0.1", h.port());
      EXPECT_TRUE(c.accepted());
      EXPECT_EQ(c.subscribe({}).size(), 2U);
      subscribed.count_down();
      Received r;
      while (seen[i]->blocks < 2 * kBlocks && c.read(r, 10.0)) {
        if (r.type == MsgType::kData) seen[i]->take(r);
      }
    });
  }
  StreamClient slow;
  slow.connect("127.0.0.1", h.port());
  ASSERT_TRUE(slow.accepted());
  ASSERT_EQ(slow.subscribe({"mill.de.x", "mill.nde.y"}).size(), 2U);
  subscribed.count_down();
  subscribed.wait();

  // Feed in bursts of 16 blocks, each burst only after every fast client has read the previous
  // one: the fast clients can never be the ones that fall behind, the slow one never reads.
  std::uint64_t fed = 0;
  for (std::uint32_t k = 0; k < kBlocks; ++k) {
    for (std::uint32_t ch = 0; ch < 2; ++ch) {
      h.feed(ch, static_cast<std::int64_t>(k) * 512, 512);
      ++fed;
    }
    if (k % 8 == 7) {
      const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
      for (auto& x : seen) {
        while (x->progress.load() < fed && std::chrono::steady_clock::now() < deadline) {
          std::this_thread::sleep_for(std::chrono::microseconds(100));
        }
      }
    }
  }
  for (auto& t : readers) t.join();
  // The publisher took every block while the slow client still had not read a byte.
  ASSERT_TRUE(h.wait_processed());
  for (const auto& x : seen) {
    EXPECT_EQ(x->blocks, 2U * kBlocks);
    EXPECT_EQ(x->dropped, 0U);
    EXPECT_EQ(x->bad_samples, 0U);
    EXPECT_EQ(x->out_of_order, 0U);
  }
  const double dropped_metric = h.metric("vibfuse_wavestream_blocks_total", "dropped");
  EXPECT_GT(dropped_metric, 0.0);

  // Now the slow client reads what it was sent, then one marker block that carries the count of
  // blocks dropped at the end: received + dropped must be every block fed.
  Seen late;
  Received r;
  while (slow.read(r, 1.0)) {
    if (r.type == MsgType::kData) late.take(r);
  }
  for (std::uint32_t ch = 0; ch < 2; ++ch) {
    h.feed(ch, static_cast<std::int64_t>(kBlocks) * 512, 512);
    ASSERT_TRUE(slow.read(r, 5.0));
    ASSERT_EQ(r.type, MsgType::kData);
    late.take(r);
  }
  EXPECT_EQ(late.blocks + late.dropped, 2U * kBlocks + 2);
  EXPECT_GT(late.dropped, 0U);
  EXPECT_EQ(late.bad_samples, 0U);
  EXPECT_EQ(late.out_of_order, 0U);
  EXPECT_EQ(static_cast<double>(late.dropped),
            h.metric("vibfuse_wavestream_blocks_total", "dropped"));
}

TEST(StreamServer, ConnectionLimitRefusesPolitelyAndCounts) {
  auto s = local_settings();
  s.max_clients = 2;
  PublisherHarness h(s, two_channels());
  auto a = std::make_unique<StreamClient>();
  StreamClient b;
  StreamClient c;
  a->connect("127.0.0.1", h.port());
  b.connect("127.0.0.1", h.port());
  c.connect("127.0.0.1", h.port());
  EXPECT_TRUE(a->accepted());
  EXPECT_TRUE(b.accepted());
  ASSERT_FALSE(c.accepted());
  EXPECT_EQ(c.refusal().code, ErrorCode::kServerFull);
  EXPECT_THAT(c.refusal().text, testing::HasSubstr("max_clients=2"));
  EXPECT_EQ(h.metric("vibfuse_wavestream_connections_total", "refused"), 1.0);
  // A freed slot is reusable once the server has seen the close.
  a.reset();
  bool accepted = false;
  for (int i = 0; i < 1000 && !accepted; ++i) {
    StreamClient d;
    d.connect("127.0.0.1", h.port());
    accepted = d.accepted();
    if (!accepted) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  EXPECT_TRUE(accepted);
}

// An idle connection (connected, never subscribed) and a stalled one (subscribed, reads nothing)
// are closed after their timeouts and counted, so neither can hold a max_clients slot forever;
// a subscribed client that reads is never touched.
TEST(StreamServer, IdleAndStalledClientsAreClosedAndFreeTheirSlots) {
  auto s = local_settings();
  s.max_clients = 2;
  s.subscribe_timeout_s = 0.3;
  s.stall_timeout_s = 0.5;
  s.send_buffer_bytes = 4096;
  s.client_queue_blocks = 8;
  PublisherHarness h(s, two_channels());
  StreamClient idle;
  idle.connect("127.0.0.1", h.port());
  ASSERT_TRUE(idle.accepted());
  StreamClient reader;
  reader.connect("127.0.0.1", h.port());
  ASSERT_TRUE(reader.accepted());
  ASSERT_EQ(reader.subscribe({"mill.de.x"}).size(), 1U);
  // Full: a third is refused until the idle one has been closed.
  bool accepted = false;
  auto stalled = std::make_unique<StreamClient>();
  for (int i = 0; i < 300 && !accepted; ++i) {
    stalled = std::make_unique<StreamClient>();
    stalled->connect("127.0.0.1", h.port());
    accepted = stalled->accepted();
    if (!accepted) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_TRUE(accepted) << "the idle client kept its slot";
  EXPECT_EQ(h.metric("vibfuse_wavestream_clients_closed_total", "no_subscribe"), 1.0);
  ASSERT_EQ(stalled->subscribe({"mill.nde.y"}).size(), 1U);
  // Channel 1 goes only to the client that never reads: its writes stall and it is closed; the
  // reader of channel 0 gets every block meanwhile.
  std::int64_t next = 0;
  Received r;
  const auto limit = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (h.metric("vibfuse_wavestream_clients_closed_total", "stalled") < 1.0 &&
         std::chrono::steady_clock::now() < limit) {
    h.feed(1, next, 512);
    h.feed(0, next, 512);
    ASSERT_TRUE(reader.read(r, 5.0));
    ASSERT_EQ(r.data.first_index, next);
    next += 512;
  }
  EXPECT_EQ(h.metric("vibfuse_wavestream_clients_closed_total", "stalled"), 1.0);
  EXPECT_EQ(h.metric("vibfuse_wavestream_clients_closed_total", "no_subscribe"), 1.0);
  // The reader is still served after both timeouts passed.
  std::this_thread::sleep_for(std::chrono::milliseconds(700));
  h.feed(0, next, 512);
  ASSERT_TRUE(reader.read(r, 5.0));
  EXPECT_EQ(r.data.first_index, next);
}

TEST(StreamServer, UnknownChannelAndMalformedMessages) {
  PublisherHarness h(local_settings(), two_channels());
  StreamClient c;
  c.connect("127.0.0.1", h.port());
  ASSERT_TRUE(c.accepted());
  ASSERT_EQ(c.hello().channels.size(), 2U);
  EXPECT_EQ(c.hello().channels[1].name, "mill.nde.y");
  const auto ids = c.subscribe({"mill.nde.y", "nope"});
  EXPECT_EQ(ids, std::vector<std::uint32_t>{1});
  ASSERT_EQ(c.warnings().size(), 1U);
  EXPECT_EQ(c.warnings()[0].code, ErrorCode::kUnknownChannel);
  // Only channel 1 arrives.
  h.feed(0, 0, 100);
  h.feed(1, 0, 100);
  Received r;
  ASSERT_TRUE(c.read(r, 5.0));
  EXPECT_EQ(r.type, MsgType::kData);
  EXPECT_EQ(r.data.channel, 1U);
  EXPECT_EQ(r.data.count, 100U);
  EXPECT_EQ(r.data.fs_hz, 25600.0);

  // A peer speaking another protocol gets an error and is disconnected; the server lives on.
  const auto out =
      run_capture("printf 'GET / HTTP/1.0\\r\\n\\r\\n' | timeout 5 socat -t 2 - TCP:127.0.0.1:" +
                  std::to_string(h.port()) + " | od -An -tx1 | tr -d ' \\n'");
  // hello (type 1) first, then an error (type 4) with code 2 (bad message).
  EXPECT_THAT(out, testing::HasSubstr("5646575301040000"));
  EXPECT_EQ(h.metric("vibfuse_wavestream_protocol_errors_total"), 1.0);
  StreamClient again;
  again.connect("127.0.0.1", h.port());
  EXPECT_TRUE(again.accepted());
}

namespace {
constexpr double kFs = 1024.0;
constexpr double kToneHz = 64.0;  // bin 64 of a 1024-point FFT at 1024 Hz: bin-centred
constexpr double kToneAmp = 3.0;
constexpr double kDc = 0.5;
double sine_value(std::uint32_t, std::int64_t idx) {
  return kDc +
         kToneAmp * std::sin(2.0 * std::numbers::pi * kToneHz * static_cast<double>(idx) / kFs);
}
// The history's 16-bit block floating point bound (outputs/history.hpp) for samples whose blocks
// peak at most at kDc + kToneAmp: 3.5 / 32767.5 = 1.1e-4 m/s^2. A windowed spectrum's bin moves by
// at most twice that (2 / sum(w) x sum(w |error|)): 2.1e-4 m/s^2, 70 ppm of the tone.
constexpr double kSineHistoryBound = (kDc + kToneAmp) / 32767.5;
constexpr double kSineSpectrumBound = 2 * kSineHistoryBound;
}  // namespace

TEST(StreamHttp, WaveformAndSpectrumEndpoints) {
  auto s = local_settings();
  s.history_samples = 1024;
  PublisherHarness h(s, {{0, "sine", kFs, {}}});
  ASSERT_NE(h.http_port(), 0);
  // No data yet: a clear 503, not an empty or made-up answer.
  EXPECT_EQ(http_get(h.http_port(), "/api/v1/waveform?channel=sine").first, 503);
  for (int k = 0; k < 3; ++k) h.feed(0, k * 512, 512, sine_value);
  ASSERT_TRUE(h.wait_processed());

  auto [code, body] = http_get(h.http_port(), "/api/v1/waveform?channel=sine&samples=256");
  ASSERT_EQ(code, 200) << body;
  const auto w = json_array(body, "samples");
  ASSERT_EQ(w.size(), 256U);
  // The history is 16-bit block floating point ("{:.9g}" round-trips its float32 values): each
  // sample within the history's bound of the fused one (1.1e-4 m/s^2 here; docs/recorder.md,
  // "Precision of what is captured", compares it with the sensors' noise), plus float32's 2^-24.
  for (std::size_t i = 0; i < w.size(); ++i) {
    const double want = sine_value(0, 1536 - 256 + static_cast<std::int64_t>(i));
    EXPECT_NEAR(w[i], want, kSineHistoryBound + std::abs(want) * 0x1p-24) << i;
  }
  EXPECT_THAT(body, testing::HasSubstr("\"first_index\":1280"));

  std::tie(code, body) =
      http_get(h.http_port(), "/api/v1/waveform?channel=sine&format=csv&samples=4");
  ASSERT_EQ(code, 200);
  std::istringstream csv(body);
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "index,time_s,accel_m_s2");
  for (std::int64_t i = 1532; i < 1536; ++i) {
    ASSERT_TRUE(std::getline(csv, line));
    const auto c1 = line.find(',');
    const auto c2 = line.rfind(',');
    EXPECT_EQ(std::stoll(line.substr(0, c1)), i);
    EXPECT_NEAR(std::stod(line.substr(c2 + 1)), sine_value(0, i),
                kSineHistoryBound + 3.5 * 0x1p-24);
  }

  std::tie(code, body) = http_get(h.http_port(), "/api/v1/spectrum?channel=sine");
  ASSERT_EQ(code, 200) << body;
  const auto a = json_array(body, "amplitude");
  ASSERT_EQ(a.size(), 513U);  // 1024-point FFT (the whole history)
  EXPECT_THAT(body, testing::HasSubstr("\"df_hz\":1"));
  // Analytic: a bin-centred tone under a Hann window reads its amplitude at its bin and half of it
  // at each neighbour; the DC offset reads at bin 0 with half at bin 1; all else is zero; each to
  // the history's bound on a bin (the tone repeats every 16 samples, so its quantisation error
  // does too: it lands on the tone's harmonics, not spread as noise).
  EXPECT_NEAR(a[64], kToneAmp, kSineSpectrumBound);
  EXPECT_NEAR(a[63], kToneAmp / 2, kSineSpectrumBound);
  EXPECT_NEAR(a[65], kToneAmp / 2, kSineSpectrumBound);
  EXPECT_NEAR(a[0], kDc, kSineSpectrumBound);
  EXPECT_NEAR(a[1], kDc, kSineSpectrumBound);  // single-sided doubling of the half leakage
  for (std::size_t k = 3; k < a.size(); ++k) {
    if (k < 62 || k > 66) {
      EXPECT_NEAR(a[k], 0.0, kSineSpectrumBound) << "bin " << k;
    }
  }
  std::tie(code, body) =
      http_get(h.http_port(), "/api/v1/spectrum?channel=sine&format=csv&samples=256");
  ASSERT_EQ(code, 200);
  EXPECT_EQ(body.substr(0, body.find('\n')), "frequency_hz,amplitude_m_s2");
  EXPECT_EQ(std::count(body.begin(), body.end(), '\n'), 1 + 129);
  // Bin 16 of 256 points = 64 Hz: the tone's amplitude, to the history's bound on a bin, as in
  // the JSON spectrum above.
  const auto at64 = body.find("\n64,");
  ASSERT_NE(at64, std::string::npos) << body;
  EXPECT_NEAR(std::stod(body.substr(at64 + 4)), kToneAmp, kSineSpectrumBound);

  EXPECT_EQ(http_get(h.http_port(), "/api/v1/waveform").first, 400);
  EXPECT_EQ(http_get(h.http_port(), "/api/v1/waveform?channel=nope").first, 404);
  EXPECT_EQ(http_get(h.http_port(), "/api/v1/waveform?channel=sine&format=xml").first, 400);
  EXPECT_EQ(http_get(h.http_port(), "/api/v1/waveform?channel=sine&samples=-3").first, 400);
  EXPECT_EQ(http_get(h.http_port(), "/nothing").first, 404);
  std::tie(code, body) = http_get(h.http_port(), "/api/v1/channels");
  EXPECT_EQ(code, 200);
  EXPECT_THAT(body, testing::HasSubstr("\"name\":\"sine\""));
  // The publisher counts its own routes' answers, the server the rest.
  EXPECT_GE(h.metric("vibfuse_http_api_requests_total", "404"), 1.0);
  EXPECT_GE(h.metric("vibfuse_http_requests_total", "404"), 1.0);
}

namespace {
/// Runs vibfuse-tap with `args` while feeding channel 0 until it exits; returns its exit code.
int run_tap_while_feeding(PublisherHarness& h, const std::string& args) {
  std::atomic<bool> done{false};
  int rc = -1;
  std::thread tap([&] {
    rc = std::system((std::string(VIBFUSE_TAP_PATH) + " --connect 127.0.0.1:" +
                      std::to_string(h.port()) + " " + args + " 2>/dev/null")
                         .c_str());
    done = true;
  });
  std::int64_t k = 0;
  while (!done && k < 20000) {
    h.feed(0, k * 512, 512);
    h.feed(1, k * 512, 512);
    ++k;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  tap.join();
  return rc;
}
}  // namespace

TEST(VibfuseTap, CsvAndWavMatchTheStream) {
  PublisherHarness h(local_settings(), two_channels());
  const auto dir =
      std::filesystem::temp_directory_path() / ("vibfuse-tap-test-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto csv = (dir / "out.csv").string();
  ASSERT_EQ(run_tap_while_feeding(h, "--channel mill.nde.y --blocks 5 --csv " + csv), 0);
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "channel,index,time_ns,accel_m_s2");
  std::int64_t prev = -1;
  int rows = 0;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string name, idx, t, v;
    std::getline(ss, name, ',');
    std::getline(ss, idx, ',');
    std::getline(ss, t, ',');
    std::getline(ss, v, ',');
    EXPECT_EQ(name, "mill.nde.y");
    const auto i = std::stoll(idx);
    if (prev >= 0) {
      EXPECT_EQ(i, prev + 1);
    }
    prev = i;
    EXPECT_EQ(static_cast<float>(std::stod(v)), static_cast<float>(test_value(1, i)));
    ++rows;
  }
  EXPECT_EQ(rows, 5 * 512);

  const auto prefix = (dir / "tap-").string();
  ASSERT_EQ(run_tap_while_feeding(h, "--channel mill.de.x --blocks 4 --wav " + prefix), 0);
  const auto wav = prefix + "mill.de.x.wav";
  EXPECT_EQ(run_capture("soxi -s " + wav), "2048\n");
  EXPECT_EQ(run_capture("soxi -e " + wav), "Floating Point PCM\n");
  EXPECT_EQ(run_capture("soxi -b " + wav), "32\n");
  EXPECT_EQ(run_capture("soxi -r " + wav), "25600\n");
  const auto raw = run_capture("sox " + wav + " -t f32 -");
  ASSERT_EQ(raw.size(), 2048U * 4);
  std::vector<float> x(2048);
  std::memcpy(x.data(), raw.data(), raw.size());
  // The first sample's index is unknown to the WAV; find it from the signal and check the rest.
  std::int64_t first = -1;
  for (std::int64_t cand = 0; cand < 4096 && first < 0; ++cand) {
    if (x[0] == static_cast<float>(test_value(0, cand)) &&
        x[1] == static_cast<float>(test_value(0, cand + 1))) {
      first = cand;
    }
  }
  ASSERT_GE(first, 0);
  for (std::size_t i = 0; i < x.size(); ++i) {
    ASSERT_EQ(x[i], static_cast<float>(test_value(0, first + static_cast<std::int64_t>(i))));
  }
  std::filesystem::remove_all(dir);
}
