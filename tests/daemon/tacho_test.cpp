// Tacho streams in the daemon: the configuration checks of `kind: pulses` streams and channel
// tachos, and the fusion engine handing each channel the decoded pulses, the tacho's state and
// speed in its fused blocks (one tacho shared by two channels; a lost tacho).
#include <gtest/gtest.h>

#include <cmath>

#include "fake_source.hpp"
#include "vibfuse/daemon/config.hpp"
#include "vibfuse/daemon/engine.hpp"

// Named per file: the test binary is one unity translation unit (tests/CMakeLists.txt).
namespace vibfuse::daemon::tacho_test {
namespace {

const std::string kConfig = R"(sources:
  - name: s1
    type: fake
    settings:
      streams: [hi, lo, kp]
streams:
  - {name: hi, rate_hz: 25600}
  - {name: lo, rate_hz: 200}
  - {name: kp, rate_hz: 25600, kind: pulses, tacho: {pulses_per_rev: 2}}
channels:
  - {name: c1, high: hi, low: lo, ratio: 128, tacho: kp}
)";

std::string replace(std::string s, const std::string& from, const std::string& to) {
  const auto at = s.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) s.replace(at, from.size(), to);
  return s;
}

struct Loaded {
  std::optional<DaemonConfig> cfg;
  config::Diagnostics diag{"t.yaml"};
};

Loaded load(const std::string& text) {
  Loaded r;
  r.cfg = load_config(config::load_string(text, r.diag), r.diag, testing::fake_registries());
  return r;
}

bool has(const Loaded& r, const std::string& key, const std::string& words) {
  for (const auto& d : r.diag.items()) {
    if (d.key_path == key && d.message.find(words) != std::string::npos) return true;
  }
  return false;
}

TEST(TachoConfig, PulseStreamAndChannelTachoLoad) {
  const auto r = load(kConfig);
  ASSERT_TRUE(r.cfg) << r.diag.to_string();
  EXPECT_EQ(r.cfg->channels[0].tacho, "kp");
  const StreamConfig* kp = r.cfg->find_stream("kp");
  ASSERT_TRUE(kp && kp->tacho);
  EXPECT_EQ(kp->kind, "pulses");
  EXPECT_EQ(kp->tacho->pulses_per_rev, 2);
}

TEST(TachoConfig, MistakesAreNamedAtTheirKey) {
  auto r = load(replace(kConfig, "tacho: kp}", "tacho: lo}"));
  EXPECT_TRUE(has(r, "channels[0].tacho", "no stream of kind: pulses named 'lo'"))
      << r.diag.to_string();
  r = load(replace(kConfig, "high: hi,", "high: kp,"));
  EXPECT_TRUE(has(r, "channels[0].high", "is a pulse stream")) << r.diag.to_string();
  r = load(replace(kConfig, "{name: kp, rate_hz: 25600", "{name: kp, rate_hz: 51200"));
  EXPECT_TRUE(has(r, "channels[0].tacho", "on the high stream's clock")) << r.diag.to_string();
  r = load(replace(kConfig, "{name: lo, rate_hz: 200}", "{name: lo, rate_hz: 200, tacho: {}}"));
  EXPECT_TRUE(has(r, "streams[1].tacho", "only for a stream of kind: pulses"))
      << r.diag.to_string();
  r = load(replace(kConfig, "pulses_per_rev: 2", "pulses_per_rev: 0"));
  EXPECT_FALSE(r.cfg);
  r = load(replace(kConfig, "pulses_per_rev: 2", "pulses_per_rev: 2, bogus: 1"));
  EXPECT_FALSE(r.cfg);
}

fusion::ChannelParams params() {
  fusion::ChannelParams p;
  p.fs2_hz = 1000.0;
  p.ratio = 10;
  p.drift.method = fusion::DriftMethod::local_poly;
  p.drift.order_q = 1;
  p.drift.observation_var = 1e-4;
  p.denoise.method = fusion::DenoiseMethod::none;
  p.denoise.measurement_var = 1e-4;
  return p;
}

// Two channels on one tacho (1 pulse per revolution at 10 Hz, fs 1000 Hz): each gets every
// pulse once, with the speed; when the pulses stop, the state turns lost and the speed NaN.
TEST(TachoEngine, SharedTachoPulsesReachEveryChannelThenItIsLost) {
  acquisition::StreamQueue hi1{64}, lo1{64}, hi2{64}, lo2{64}, kp{64};
  FusedRing ring{4096};
  orders::TachoSettings ts;
  ts.timeout_s = 0.5;
  auto link = std::make_shared<TachoLink>("kp", ts, 1000.0, &kp);
  std::vector<EngineChannel> chans;
  acquisition::StreamQueue* qs[2][2] = {{&hi1, &lo1}, {&hi2, &lo2}};
  for (std::uint32_t c = 0; c < 2; ++c) {
    EngineChannel ch;
    ch.info.id = c;
    ch.info.name = "c" + std::to_string(c);
    ch.info.fs_hz = 1000.0;
    ch.state = std::make_unique<ChannelState>(params(), 4096, 50);
    ch.high = qs[c][0];
    ch.low = qs[c][1];
    ch.tacho = link;
    chans.push_back(std::move(ch));
  }
  Engine engine(std::move(chans), {&ring});
  std::int64_t k2 = 0;
  std::int64_t pulse_n = 0;
  auto step = [&](bool pulses) {  // 100 ms: one high and one low block per channel
    for (int c = 0; c < 2; ++c) {
      auto* b = qs[c][0]->acquire();
      b->first_index = k2;
      b->count = 100;
      for (int i = 0; i < 100; ++i)
        b->samples[static_cast<std::size_t>(i)] = std::sin(0.1 * (k2 + i));
      qs[c][0]->publish(b);
      auto* l = qs[c][1]->acquire();
      l->first_index = k2 / 10;
      l->count = 10;
      for (int i = 0; i < 10; ++i)
        l->samples[static_cast<std::size_t>(i)] = std::sin(0.1 * (k2 + 10 * i));
      qs[c][1]->publish(l);
    }
    if (pulses) {
      auto* p = kp.acquire();
      p->first_index = pulse_n;
      p->count = 1;
      p->samples[0] = static_cast<double>(k2) + 50.0;  // mid-block, every 100 samples: 10 Hz
      ++pulse_n;
      kp.publish(p);
    }
    k2 += 100;
    engine.run_once();
  };
  for (int i = 0; i < 30; ++i) step(true);
  std::map<std::uint32_t, std::vector<std::uint64_t>> seqs;
  double speed = 0;
  int state = 0;
  while (const auto* b = ring.next()) {
    EXPECT_EQ(b->pulses_per_rev, 1U);
    for (std::uint32_t i = 0; i < b->pulse_count; ++i) seqs[b->channel].push_back(b->pulse_seq[i]);
    speed = b->shaft_speed_hz;
    state = b->tacho_state;
  }
  ASSERT_EQ(seqs.size(), 2U);
  for (const auto& [c, v] : seqs) {
    ASSERT_EQ(v.size(), 30U) << "channel " << c;
    for (std::size_t i = 0; i < v.size(); ++i) EXPECT_EQ(v[i], i);
  }
  EXPECT_DOUBLE_EQ(speed, 10.0);
  EXPECT_EQ(state, static_cast<int>(orders::TachoState::ok));
  EXPECT_EQ(link->status()->accepted.load(), 30U);

  for (int i = 0; i < 10; ++i) step(false);  // 1 s without a pulse (> timeout 0.5 s)
  while (const auto* b = ring.next()) {
    speed = b->shaft_speed_hz;
    state = b->tacho_state;
  }
  EXPECT_EQ(state, static_cast<int>(orders::TachoState::lost));
  EXPECT_TRUE(std::isnan(speed));
  EXPECT_EQ(link->status()->lost.load(), 1U);
}

}  // namespace
}  // namespace vibfuse::daemon::tacho_test
