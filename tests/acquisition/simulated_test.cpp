// The `simulated` source plugin: settings validation, determinism against the scenario generator
// called directly, pacing behaviour, CSV replay with malformed rows, precomputed looping.
// Over 400 lines: one test per plugin behaviour, all on the same plugin-host harness.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "helpers.hpp"
#include "vibfuse/acquisition/host.hpp"
#include "vibfuse/acquisition/simulated.hpp"
#include "vibfuse/scenarios/scenario.hpp"

namespace vibfuse::acquisition {
namespace {

using namespace std::chrono_literals;
using test::Received;

config::RawNode raw(const std::string& yaml) {
  return config::RawNode{YAML::Load(yaml), "sources[0].settings"};
}

std::vector<std::string> errors_of(const std::string& yaml) {
  config::Diagnostics diag("t.yaml");
  auto names = validate_source(simulated_source_descriptor(), raw(yaml),
                               config::Context{diag, "sources[0].settings"});
  std::vector<std::string> out;
  for (const auto& d : diag.items()) out.push_back(d.key_path + ": " + d.message);
  EXPECT_EQ(names.has_value(), out.empty());
  return out;
}

bool mentions(const std::vector<std::string>& errs, const std::string& what) {
  for (const auto& e : errs) {
    if (e.find(what) != std::string::npos) return true;
  }
  return false;
}

TEST(SimulatedSettings, ValidAndInvalid) {
  EXPECT_TRUE(errors_of("{channels: [{piezo_stream: p, quartz_stream: q}]}").empty());
  EXPECT_TRUE(mentions(errors_of("{channels: [{piezo_stream: p}], sped: max}"),
                       "sources[0].settings.sped: unknown key (did you mean 'speed'?)"));
  EXPECT_TRUE(mentions(errors_of("{channels: [{piezo_stream: p}], speed: fast}"),
                       "sources[0].settings.speed"));
  EXPECT_TRUE(mentions(errors_of("{channels: [{piezo_stream: p}], speed: -2}"),
                       "sources[0].settings.speed"));
  EXPECT_TRUE(errors_of("{channels: [{piezo_stream: p}], speed: 2.5}").empty());
  EXPECT_TRUE(mentions(errors_of("{mode: replay, channels: [{piezo_stream: p}]}"),
                       "replay mode needs `file`"));
  EXPECT_TRUE(mentions(
      errors_of("{mode: replay, file: x.csv, channels: [{piezo_stream: p, scenario: {seed: 2}}]}"),
      "sources[0].settings.channels[0].scenario"));
  EXPECT_TRUE(
      mentions(errors_of("{channels: [{piezo_stream: p, quartz_stream: p}]}"), "must differ"));
  EXPECT_TRUE(
      mentions(errors_of("{channels: [{piezo_stream: p}, {piezo_stream: p}]}"), "fed twice"));
  EXPECT_TRUE(mentions(errors_of("{channels: [{piezo_stream: p}], loop: true}"), "loop"));
  EXPECT_TRUE(mentions(errors_of("{}"), "channels"));
  EXPECT_TRUE(mentions(errors_of("{channels: [{piezo_stream: p, scenario: {name: nonesuch}}]}"),
                       "scenario"));
}

TEST(SimulatedSettings, StreamNamesInChannelOrder) {
  config::Diagnostics diag("t.yaml");
  auto names = validate_source(
      simulated_source_descriptor(),
      raw("{channels: [{piezo_stream: p1, quartz_stream: q1}, {quartz_stream: q2}]}"),
      config::Context{diag, "s"});
  ASSERT_TRUE(names.has_value()) << diag.to_string();
  EXPECT_EQ(*names, (std::vector<std::string>{"p1", "q1", "q2"}));
}

TEST(SimulatedSettings, MarkdownListsEveryKey) {
  const auto md = simulated_source_descriptor().settings_markdown();
  for (const char* key : {"`mode`", "`speed`", "`block_period_s`", "`duration_s`", "`loop`",
                          "`precompute_s`", "`file`", "`channels`"}) {
    EXPECT_NE(md.find(key), std::string::npos) << key;
  }
}

TEST(SimulatedSettings, DocsTablesMatchTheSchemas) {
  std::ifstream f(std::string(VIBFUSE_DOCS_DIR) + "/acquisition.md");
  ASSERT_TRUE(f) << "docs/acquisition.md not found";
  std::stringstream buf;
  buf << f.rdbuf();
  const std::string doc = buf.str();
  // On failure, paste the printed table into docs/acquisition.md.
  const auto sim = simulated_source_descriptor().settings_markdown();
  EXPECT_NE(doc.find(sim), std::string::npos) << "simulated settings table is stale:\n" << sim;
  const auto backoff = Backoff::schema().markdown();
  EXPECT_NE(doc.find(backoff), std::string::npos) << "backoff table is stale:\n" << backoff;
}

/// Runs a simulated source through a SourceHost and collects blocks per stream until `enough`
/// says so (or 20 s pass), then stops it.
struct SourceRun {
  std::map<std::string, std::vector<Received>> blocks;
  std::uint64_t bad_input = 0;
  std::uint64_t restarts = 0;
  double wall_s = 0.0;

  [[nodiscard]] std::size_t samples(const std::string& s) const {
    std::size_t n = 0;
    if (auto it = blocks.find(s); it != blocks.end()) {
      for (const auto& b : it->second) n += b.samples.size();
    }
    return n;
  }
  /// index -> value for one stream.
  [[nodiscard]] std::map<std::int64_t, double> values(const std::string& s) const {
    std::map<std::int64_t, double> out;
    for (const auto& b : blocks.at(s)) {
      for (std::size_t i = 0; i < b.samples.size(); ++i) {
        EXPECT_TRUE(out.emplace(b.first_index + static_cast<long>(i), b.samples[i]).second)
            << "duplicate index";
      }
    }
    return out;
  }
};

SourceRun run_source(const std::string& yaml, const std::vector<std::string>& streams,
                     const std::function<bool(const SourceRun&)>& enough,
                     std::vector<Calibration> cal = {}, std::vector<double> rates_hz = {}) {
  std::vector<std::unique_ptr<StreamQueue>> queues;
  SourceSpec spec;
  spec.name = "sim";
  spec.descriptor = &simulated_source_descriptor();
  spec.settings = raw(yaml);
  spec.backoff = Backoff{0.01, 0.05, 2.0, 60.0};
  for (std::size_t i = 0; i < streams.size(); ++i) {
    queues.push_back(std::make_unique<StreamQueue>(1024));
    spec.streams.push_back(
        StreamSetup{static_cast<std::uint32_t>(i),
                    StreamBinding{streams[i], i < rates_hz.size() ? rates_hz[i] : 0.0,
                                  i < cal.size() ? cal[i] : Calibration{}},
                    queues.back().get()});
  }
  SourceRun r;
  SourceHost host(std::move(spec));
  const auto t0 = std::chrono::steady_clock::now();
  host.start();
  auto collect = [&] {
    for (std::size_t i = 0; i < streams.size(); ++i) {
      for (auto& b : test::drain(*queues[i])) r.blocks[streams[i]].push_back(std::move(b));
    }
    r.restarts = host.restarts();
    r.bad_input = host.counters().bad_input.load();
  };
  test::wait_for([&] {
    collect();
    return enough(r);
  });
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_TRUE(host.stop());
  collect();
  r.bad_input = host.counters().bad_input.load();
  r.restarts = host.restarts();
  return r;
}

/// The reference: the scenario generator driven directly, in one chunk.
struct Reference {
  std::vector<double> x2, x1;
  scenarios::ScenarioInfo info;
};
Reference reference(const scenarios::ScenarioSpec& spec, std::size_t n) {
  auto g = scenarios::Scenario::make(spec);
  Reference ref;
  ref.info = g->info();
  ref.x2.resize(n);
  ref.x1.resize(g->low_capacity(n));
  const auto idx = g->next(ref.x2, {}, {}, ref.x1);
  ref.x1.resize(idx.n_x1);
  return ref;
}

TEST(SimulatedSource, MatchesTheGeneratorAndSeedsDiffer) {
  // paper-sec4: fs2 = 10 kHz, r = 50; 0.5 s = 5000 high-rate and 100 low-rate samples.
  scenarios::ScenarioSpec s1;
  s1.seed = 1;
  scenarios::ScenarioSpec s2;
  s2.seed = 2;
  const auto ref1 = reference(s1, 5000);
  const auto ref2 = reference(s2, 5000);
  ASSERT_EQ(ref1.info.fs2_hz, 10000.0);
  ASSERT_EQ(ref1.x1.size(), 100U);
  const std::string yaml =
      "{speed: max, duration_s: 0.5, channels: ["
      "{piezo_stream: p1, quartz_stream: q1, scenario: {name: paper-sec4, seed: 1}},"
      "{piezo_stream: p2, quartz_stream: q2, scenario: {name: paper-sec4, seed: 2}}]}";
  const std::vector<std::string> names{"p1", "q1", "p2", "q2"};
  auto done = [](const SourceRun& r) {
    return r.samples("p1") == 5000 && r.samples("p2") == 5000 && r.samples("q1") == 100 &&
           r.samples("q2") == 100;
  };
  const SourceRun a = run_source(yaml, names, done);
  ASSERT_TRUE(done(a));
  // The plugin generates in 200-sample steps, the reference in one chunk; they may differ only
  // by rounding in the generator's tone re-anchoring.
  for (const auto& [stream, ref] : std::vector<std::pair<std::string, const std::vector<double>*>>{
           {"p1", &ref1.x2}, {"q1", &ref1.x1}, {"p2", &ref2.x2}, {"q2", &ref2.x1}}) {
    const auto v = a.values(stream);
    ASSERT_EQ(v.size(), ref->size()) << stream;
    for (std::size_t k = 0; k < ref->size(); ++k) {
      ASSERT_NEAR(v.at(static_cast<long>(k)), (*ref)[k], 1e-9 * (1.0 + std::abs((*ref)[k])))
          << stream << " k=" << k;
    }
  }
  EXPECT_NE(a.values("p1").at(100), a.values("p2").at(100)) << "different seeds";
  // The same settings run again give bit-identical streams.
  const SourceRun b = run_source(yaml, names, done);
  for (const auto& n : names) EXPECT_EQ(a.values(n), b.values(n)) << n;
  // Blocks are flushed every block period (0.02 s = 200 samples) and never flagged as gaps.
  for (const auto& blk : a.blocks.at("p1")) {
    EXPECT_LE(blk.samples.size(), 200U);
    EXPECT_FALSE(blk.flags & kBlockGapBefore);
  }
}

TEST(SimulatedSource, RealtimeNeverRunsAheadOfTheClock) {
  const std::string yaml =
      "{block_period_s: 0.01, channels: [{piezo_stream: p, scenario: {name: paper-sec4}}]}";
  const SourceRun r =
      run_source(yaml, {"p"}, [](const SourceRun& run) { return run.samples("p") >= 3000; });
  ASSERT_GE(r.samples("p"), 3000U);
  // Paced by CLOCK_MONOTONIC: by wall time t at most t*fs2 plus one step can have been produced
  // (a slow machine only produces less, so this bound cannot flake).
  EXPECT_LE(static_cast<double>(r.samples("p")), r.wall_s * 10000.0 + 100.0 + 1.0);
  // Each block is stamped with its scheduled acquisition time: index / fs2 after the start.
  const auto& blocks = r.blocks.at("p");
  for (const auto& b : blocks) {
    const double dt_ns = static_cast<double>(b.mono_time_ns - blocks.front().mono_time_ns);
    const double expect_ns = static_cast<double>(b.first_index - blocks.front().first_index) * 1e5;
    EXPECT_NEAR(dt_ns, expect_ns, 2.0);
  }
}

TEST(SimulatedSource, SpeedFactorCompressesTime) {
  // 1 s of signal at 20x real time cannot finish in under 50 ms of wall time.
  const std::string yaml =
      "{speed: 20, duration_s: 1.0, channels: [{piezo_stream: p, scenario: {name: paper-sec4}}]}";
  const SourceRun r =
      run_source(yaml, {"p"}, [](const SourceRun& run) { return run.samples("p") >= 10000; });
  EXPECT_EQ(r.samples("p"), 10000U) << "duration_s ends the stream exactly";
  EXPECT_GE(r.wall_s, 0.05 - 0.005);
  const auto& blocks = r.blocks.at("p");
  const auto& last = blocks.back();
  // Stamps advance at 1/20 of signal time.
  EXPECT_NEAR(static_cast<double>(last.mono_time_ns - blocks.front().mono_time_ns),
              static_cast<double>(last.first_index) * 1e5 / 20.0, 2.0);
}

TEST(SimulatedSource, ConfiguredRateMustMatchTheSimulation) {
  // paper-sec4 produces 10 kHz / 200 Hz; the matching rates run, a wrong one is a failure.
  const std::string yaml =
      "{speed: max, duration_s: 0.1, channels: [{piezo_stream: p, quartz_stream: q}]}";
  const SourceRun good =
      run_source(yaml, {"p", "q"}, [](const SourceRun& run) { return run.samples("p") == 1000; },
                 {}, {10000.0, 200.0});
  EXPECT_EQ(good.samples("p"), 1000U);
  EXPECT_EQ(good.restarts, 0U);
  const SourceRun bad =
      run_source(yaml, {"p", "q"}, [](const SourceRun& run) { return run.restarts >= 2; }, {},
                 {10000.0, 100.0});
  EXPECT_GE(bad.restarts, 2U);
  EXPECT_EQ(bad.samples("p"), 0U);
}

TEST(SimulatedSource, PrecomputedLoopsWithContinuingIndices) {
  // 0.1 s precomputed = 1000 high-rate and 20 low-rate samples, looped 3.5 times.
  scenarios::ScenarioSpec spec;
  spec.seed = 5;
  const auto ref = reference(spec, 1000);
  ASSERT_EQ(ref.x1.size(), 20U);
  const std::string yaml =
      "{mode: precomputed, precompute_s: 0.1, speed: max, duration_s: 0.35, channels: "
      "[{piezo_stream: p, quartz_stream: q, scenario: {name: paper-sec4, seed: 5}}]}";
  const SourceRun r = run_source(yaml, {"p", "q"}, [](const SourceRun& run) {
    return run.samples("p") == 3500 && run.samples("q") == 70;
  });
  const auto p = r.values("p");
  const auto q = r.values("q");
  ASSERT_EQ(p.size(), 3500U);
  ASSERT_EQ(q.size(), 70U);
  for (std::int64_t k = 0; k < 3500; ++k) ASSERT_EQ(p.at(k), ref.x2[k % 1000]) << k;
  for (std::int64_t k = 0; k < 70; ++k) ASSERT_EQ(q.at(k), ref.x1[k % 20]) << k;
}

class Replay : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ = std::filesystem::temp_directory_path() /
            ("vibfuse-replay-" + std::to_string(::getpid()) + ".csv");
  }
  void TearDown() override { std::filesystem::remove(path_); }

  /// 40 rows at 1 kHz, r = 4: p = 0.5 k, q = 100 + k1 on rows k = 4 k1; seven malformed entries.
  void write_file() {
    std::ofstream f(path_);
    f << "# vibfuse-csv v1 rate_hz=1000 ratio=4\n";
    f << "p,q,note\n";
    for (int k = 0; k < 40; ++k) {
      const std::string p = std::to_string(0.5 * k);
      const std::string q = k % 4 == 0 ? std::to_string(100 + k / 4) : "";
      switch (k) {
        case 5:
          f << p << ",\n";
          break;  // too few fields
        case 8:
          f << p << ",,x\n";
          break;  // low-rate value missing
        case 9:
          f << "abc,,x\n";
          break;  // not a number
        case 10:
          f << p << ",7,x\n";
          break;  // low-rate value off the grid
        case 13:
          f << "\n";
          break;  // blank line
        case 16:
          f << "nan," << q << ",x\r\n";
          break;  // not finite (CRLF line)
        case 20:
          f << "# a comment is not a row\n";
          break;  // one field
        default:
          f << p << "," << q << ",x\n";
      }
    }
  }
  std::filesystem::path path_;
};

TEST_F(Replay, MalformedRowsAreCountedAndNeverShiftTheStream) {
  write_file();
  const std::string yaml = "{mode: replay, speed: max, block_period_s: 0.01, file: '" +
                           path_.string() + "', channels: [{piezo_stream: p, quartz_stream: q}]}";
  const std::set<std::int64_t> p_missing{5, 9, 13, 16, 20};
  const std::set<std::int64_t> q_missing{2, 5};  // rows 8 and 20
  // Calibration on p: (raw - 1) / 2.
  const SourceRun r = run_source(
      yaml, {"p", "q"},
      [&](const SourceRun& run) { return run.samples("p") == 35 && run.samples("q") == 8; },
      {Calibration{2.0, 1.0, 1.0, 1.0}});
  EXPECT_EQ(r.bad_input, 7U);
  const auto p = r.values("p");
  const auto q = r.values("q");
  ASSERT_EQ(p.size(), 35U);
  ASSERT_EQ(q.size(), 8U);
  for (std::int64_t k = 0; k < 40; ++k) {
    if (p_missing.count(k)) {
      EXPECT_EQ(p.count(k), 0U) << k;
    } else {
      EXPECT_DOUBLE_EQ(p.at(k), (0.5 * static_cast<double>(k) - 1.0) / 2.0) << k;
    }
  }
  for (std::int64_t k1 = 0; k1 < 10; ++k1) {
    if (q_missing.count(k1)) {
      EXPECT_EQ(q.count(k1), 0U) << k1;
    } else {
      EXPECT_DOUBLE_EQ(q.at(k1), 100.0 + static_cast<double>(k1)) << k1;
    }
  }
  // A block starting after a hole says so.
  for (const auto& b : r.blocks.at("p")) {
    const bool after_hole = p_missing.count(b.first_index - 1) != 0;
    EXPECT_EQ((b.flags & kBlockGapBefore) != 0, after_hole) << b.first_index;
  }
  EXPECT_EQ(r.restarts, 0U);
}

TEST_F(Replay, LoopContinuesIndices) {
  write_file();
  const std::string yaml = "{mode: replay, speed: max, loop: true, duration_s: 0.12, file: '" +
                           path_.string() + "', channels: [{piezo_stream: p}]}";
  const SourceRun r =
      run_source(yaml, {"p"}, [](const SourceRun& run) { return run.samples("p") == 105; });
  const auto p = r.values("p");
  ASSERT_EQ(p.size(), 105U);
  const std::set<std::int64_t> missing{5, 9, 13, 16, 20};
  for (std::int64_t k = 0; k < 120; ++k) {
    if (missing.count(k % 40)) {
      EXPECT_EQ(p.count(k), 0U) << k;
    } else {
      EXPECT_DOUBLE_EQ(p.at(k), 0.5 * static_cast<double>(k % 40)) << k;
    }
  }
  EXPECT_EQ(r.bad_input, 3U * 5U) << "rows 5, 9, 13, 16, 20 per pass (q is not read)";
}

TEST_F(Replay, MissingFileOrBadHeaderRestartsWithoutCrashing) {
  {
    std::ofstream f(path_);
    f << "time,p\n1,2\n";
  }
  const std::string yaml =
      "{mode: replay, speed: max, file: '" + path_.string() + "', channels: [{piezo_stream: p}]}";
  const SourceRun r =
      run_source(yaml, {"p"}, [](const SourceRun& run) { return run.restarts >= 2; });
  EXPECT_GE(r.restarts, 2U);
  EXPECT_GE(r.bad_input, 2U);
  EXPECT_EQ(r.samples("p"), 0U);
}

TEST(Csv, MagicLine) {
  std::string err;
  auto h = csv::parse_magic("# vibfuse-csv v1 rate_hz=25600 ratio=128", err);
  ASSERT_TRUE(h.has_value()) << err;
  EXPECT_EQ(h->rate_hz, 25600.0);
  EXPECT_EQ(h->ratio, 128);
  EXPECT_FALSE(csv::parse_magic("# vibfuse-csv v2 rate_hz=1 ratio=1", err));
  EXPECT_FALSE(csv::parse_magic("# vibfuse-csv v1 rate_hz=-1 ratio=1", err));
  EXPECT_FALSE(csv::parse_magic("# vibfuse-csv v1 rate_hz=100 ratio=1.5", err));
  EXPECT_FALSE(csv::parse_magic("# vibfuse-csv v1 rate_hz=100", err));
  EXPECT_FALSE(csv::parse_magic("# vibfuse-csv v1 rate_hz=100 ratio=2 colour=red", err));
}

}  // namespace
}  // namespace vibfuse::acquisition
