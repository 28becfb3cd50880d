// Reloads apply a difference (issue 15): an unchanged source, channel and publisher go on running
// through any number of reloads without losing a sample, and a changed publisher that cannot come
// up (its port is taken, its setup throws) leaves the running pipeline as it was, the reload
// failing with the reason.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <stdexcept>
#include <thread>
#include <vector>

#include "vibfuse/daemon/config.hpp"
#include "vibfuse/daemon/daemon.hpp"

// Named per file: the test binary is one unity translation unit (tests/CMakeLists.txt).
namespace vibfuse::daemon::reload_test {
namespace {

/// What the sequence probe saw of channel 0. Thread-safety: guarded by `mu`.
struct SeqLog {
  std::mutex mu;
  std::vector<std::int64_t> first;  ///< per block, in arrival order
  std::vector<std::uint32_t> count;
  std::atomic<int> runs{0};  ///< times a probe instance's run() was entered
};
SeqLog& seq_log() {
  static SeqLog log;
  return log;
}

/// Records the index range of every fused block of channel 0. Its publisher host thread only.
class SeqProbe final : public outputs::Publisher {
 public:
  void run(outputs::PublisherContext& ctx) override {
    seq_log().runs.fetch_add(1);
    while (!ctx.stop.stop_requested()) {
      const outputs::FusedBlock* b = ctx.next();
      if (b == nullptr) {
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
        continue;
      }
      if (b->channel != 0) continue;
      std::lock_guard lock(seq_log().mu);
      seq_log().first.push_back(b->first_index);
      seq_log().count.push_back(b->count);
    }
  }
};

/// Drains its ring and counts its runs (a publisher that comes and goes between reloads).
std::atomic<int> idle_runs{0};
class IdleProbe final : public outputs::Publisher {
 public:
  void run(outputs::PublisherContext& ctx) override {
    idle_runs.fetch_add(1);
    while (!ctx.stop.stop_requested()) {
      if (ctx.next() == nullptr) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }
};

/// Fails its setup every time (as a stream publisher whose port is taken does).
class FailingProbe final : public outputs::Publisher {
 public:
  void run(outputs::PublisherContext&) override {
    throw std::runtime_error("cannot listen: address in use (test)");
  }
};

template <class P>
outputs::PublisherDescriptor probe(const char* type) {
  outputs::PublisherDescriptor d;
  d.type = type;
  d.summary = "test probe";
  d.settings_markdown = [] { return std::string(); };
  d.create = [](const config::RawNode&, const config::Context&) { return std::make_unique<P>(); };
  return d;
}

PluginRegistries registries() {
  PluginRegistries reg;
  register_builtin_plugins(reg);
  reg.publishers.push_back(probe<SeqProbe>("seq-probe"));
  reg.publishers.push_back(probe<FailingProbe>("failing-probe"));
  reg.publishers.push_back(probe<IdleProbe>("idle-probe"));
  return reg;
}

/// paper-sec4 (10 kHz piezo, 200 Hz quartz) on two channels, paced in real time; `extra` is
/// appended to the publisher list and `c1_fusion` to channel c1's entry.
std::string config_text(const std::string& extra = "", const std::string& c1_fusion = "") {
  return "sources:\n"
         "  - name: sim\n    type: simulated\n    settings:\n"
         "      speed: realtime\n      block_period_s: 0.02\n"
         "      channels:\n"
         "        - {piezo_stream: p0, quartz_stream: q0, scenario: {name: paper-sec4, seed: 3}}\n"
         "        - {piezo_stream: p1, quartz_stream: q1, scenario: {name: paper-sec4, seed: 4}}\n"
         "streams:\n"
         "  - {name: p0, rate_hz: 10000}\n  - {name: q0, rate_hz: 200}\n"
         "  - {name: p1, rate_hz: 10000}\n  - {name: q1, rate_hz: 200}\n"
         "channels:\n"
         "  - {name: c0, high: p0, low: q0, ratio: 50}\n"
         "  - {name: c1, high: p1, low: q1, ratio: 50" +
         c1_fusion +
         "}\n"
         "http: {enabled: false}\n"
         "outputs:\n"
         "  publishers:\n"
         "    - {name: seq, type: seq-probe, queue_blocks: 4096}\n" +
         extra + "logging: {level: warn}\n";
}

DaemonConfig parse(const PluginRegistries& reg, const std::string& text) {
  config::Diagnostics diag("test");
  const YAML::Node root = config::load_string(text, diag);
  auto cfg = load_config(root, diag, reg);
  EXPECT_TRUE(cfg) << diag.to_string();
  return cfg ? *cfg : DaemonConfig{};
}

std::size_t blocks_seen() {
  std::lock_guard lock(seq_log().mu);
  return seq_log().first.size();
}

void wait_blocks(std::size_t more) {
  const std::size_t want = blocks_seen() + more;
  const auto limit = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (blocks_seen() < want && std::chrono::steady_clock::now() < limit) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

void reset_log() {
  std::lock_guard lock(seq_log().mu);
  seq_log().first.clear();
  seq_log().count.clear();
  seq_log().runs.store(0);
}

/// Every block starts where the previous one ended: not one sample lost or repeated.
void expect_continuous() {
  std::lock_guard lock(seq_log().mu);
  const auto& f = seq_log().first;
  const auto& n = seq_log().count;
  ASSERT_GE(f.size(), 10U);
  for (std::size_t i = 1; i < f.size(); ++i) {
    ASSERT_EQ(f[i], f[i - 1] + static_cast<std::int64_t>(n[i - 1])) << "block " << i;
  }
}

TEST(DiffReload, TwentyReloadsLoseNoSampleOfAnUnchangedChannel) {
  reset_log();
  idle_runs.store(0);
  const PluginRegistries reg = registries();
  Daemon d(reg);
  d.start(parse(reg, config_text()));
  wait_blocks(5);
  for (int i = 0; i < 20; ++i) {
    // Unchanged, with a second publisher added, and removed again: the probe and the channels
    // are untouched every time.
    const std::string extra =
        i % 3 == 1 ? "    - {name: idle, type: idle-probe, queue_blocks: 64}\n" : "";
    d.reload(parse(reg, config_text(extra)));
    EXPECT_EQ(d.kept_channels().size(), 2U) << "reload " << i;
    wait_blocks(2);
  }
  // A changed filter on c1 rebuilds c1 only; c0 and the probe go on.
  d.reload(parse(reg, config_text("", ", fusion: {method: two_stage}")));
  ASSERT_EQ(d.kept_channels().size(), 1U);
  EXPECT_EQ(d.kept_channels()[0], "c0");
  wait_blocks(5);
  d.stop();
  // The probe's instance of the first start ran all along; the idle one came and went 7 times.
  EXPECT_EQ(seq_log().runs.load(), 1);
  EXPECT_EQ(idle_runs.load(), 7);
  expect_continuous();
}

TEST(DiffReload, APublisherThatCannotComeUpLeavesThePipelineRunning) {
  reset_log();
  const PluginRegistries reg = registries();
  Daemon d(reg);
  d.start(parse(reg, config_text()));
  wait_blocks(5);
  const auto bad = parse(reg, config_text("    - {name: bad, type: failing-probe}\n"));
  try {
    d.reload(bad);
    FAIL() << "a reload with a publisher that cannot start succeeded";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("bad"), std::string::npos) << e.what();
  }
  EXPECT_EQ(d.config().outputs.publishers.size(), 1U) << "the failed configuration was applied";
  const std::size_t before = blocks_seen();
  wait_blocks(5);
  EXPECT_GE(blocks_seen(), before + 5) << "fusion stopped after the failed reload";
  d.stop();
  EXPECT_EQ(seq_log().runs.load(), 1);
  expect_continuous();
}

}  // namespace
}  // namespace vibfuse::daemon::reload_test
