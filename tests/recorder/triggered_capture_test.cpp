// Triggered captures: every trigger kind (interval, state change, indicator change from the
// monitoring publisher; an operator's request; an alarm) writes exactly [T - pre, T + post) and
// a sidecar whose fields follow from the blocks and events fed in. The WAV files are read back
// with sox (wav_read.hpp); the decisions of when to trigger are tested on CaptureTriggers.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "vibfuse/alarms/capture_triggers.hpp"
#include "vibfuse/recorder/recorder.hpp"
#include "wav_read.hpp"

namespace vibfuse::recorder {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using test::value;

class TriggeredCapture : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = vibfuse::recorder::test::fresh_test_dir("vibfuse-trig-"); }
  void TearDown() override { fs::remove_all(dir_); }
  RecorderSettings settings() const {
    RecorderSettings s;
    s.dir = dir_.string();
    s.continuous = false;
    s.event_pre_s = 0.2;  // 200 samples at 1 kHz
    s.event_post_s = 0.3;
    return s;
  }
  static outputs::FusedBlock block(std::int64_t first, std::uint32_t n) {
    outputs::FusedBlock b;
    b.channel = 0;
    b.first_index = first;
    b.count = n;
    b.mono_time_ns = first * 1'000'000;  // 1 kHz
    for (std::uint32_t i = 0; i < n; ++i) b.samples[i] = value(first + i);
    return b;
  }
  static outputs::Event info(std::int64_t at, const std::string& name, double v) {
    outputs::Event e;
    e.kind = outputs::EventKind::kCaptureInfo;
    e.sample_index = at;
    e.set_name(name);
    e.value = v;
    return e;
  }
  std::vector<fs::path> files(const std::string& ext) const {
    std::vector<fs::path> out;
    for (const auto& e : fs::directory_iterator(dir_ / "events")) {
      if (e.path().extension() == ext) out.push_back(e.path());
    }
    std::sort(out.begin(), out.end());
    return out;
  }
  fs::path dir_;
  const std::vector<outputs::ChannelInfo> chans_{
      {0, "mill/de", 1000.0, {{"machine", "mill"}, {"point", "de"}}}};
};

TEST_F(TriggeredCapture, EveryKindWritesExactlyItsWindowAndASidecar) {
  struct Kind {
    outputs::EventKind kind;
    const char* name;      // the event's name (kCaptureRequest: the trigger)
    const char* reason;    // expected in the file name and sidecar
    std::int64_t at;       // the event's sample index (-1: from the next sample)
    std::int64_t trigger;  // the expected trigger index
  };
  const Kind kinds[] = {
      {outputs::EventKind::kCaptureRequest, "interval", "interval", 700, 700},
      {outputs::EventKind::kCaptureRequest, "state_change", "state_change", 1850, 1850},
      {outputs::EventKind::kCaptureRequest, "indicator_change", "indicator_change", 3010, 3010},
      {outputs::EventKind::kManual, "", "manual", -1, 4400},  // fed while the recorder is at 4400
      {outputs::EventKind::kAlarm, "velocity_rms_mm_s", "alarm", 5555, 5555},
  };
  {
    outputs::EventBus bus;
    outputs::EventBus::Reader announced(bus);
    Recorder r(settings(), chans_, nullptr);
    r.announce_captures_on(&bus);
    std::int64_t pos = 0;
    auto feed_to = [&](std::int64_t end) {
      for (; pos < end; pos += 100) r.consume(block(pos, 100));
    };
    for (const auto& k : kinds) {
      // Events arrive once the recorder is past the moment (monitoring lags by a window), except
      // the operator's request, which means "now".
      feed_to(k.at < 0 ? k.trigger : k.at + 300);
      const std::int64_t facts_at = k.at < 0 ? k.trigger - 250 : k.at;
      r.on_event(info(facts_at, "state=full_load", 1));
      r.on_event(info(facts_at, "speed_hz", 24.5));
      r.on_event(info(facts_at, "velocity_rms_mm_s", 1.25 + static_cast<double>(facts_at)));
      outputs::Event e;
      e.kind = k.kind;
      e.channel = 0;
      e.sample_index = k.at;
      e.set_name(k.name);
      if (k.kind == outputs::EventKind::kAlarm) {
        e.from = 0;
        e.to = 1;
      }
      r.on_event(e);
    }
    feed_to(7000);
    EXPECT_EQ(r.stats().events_written, 5U);
    EXPECT_EQ(r.stats().sidecars_written, 5U);
    // Each finished capture is announced on the bus with its trigger.
    outputs::Event e;
    std::vector<std::string> seen;
    while (announced.next(e)) {
      if (e.kind == outputs::EventKind::kCaptureWritten) seen.emplace_back(e.name_view());
    }
    EXPECT_EQ(seen.size(), 5U);
  }
  const auto wavs = files(".wav");
  const auto sides = files(".json");
  ASSERT_EQ(wavs.size(), 5U);
  ASSERT_EQ(sides.size(), 5U);
  for (const auto& k : kinds) {
    SCOPED_TRACE(k.reason);
    const std::string suffix = "-" + std::to_string(k.trigger) + "-" + k.reason + ".wav";
    const auto it = std::find_if(wavs.begin(), wavs.end(), [&](const fs::path& p) {
      return p.filename().string().ends_with(suffix);
    });
    ASSERT_NE(it, wavs.end()) << suffix;
    // [T - 200, T + 300): 500 samples, each the signal value of its index.
    const auto x = test::sox_read(*it);
    ASSERT_EQ(x.size(), 500U);
    for (std::size_t i = 0; i < x.size(); ++i) {
      ASSERT_EQ(x[i], static_cast<float>(value(k.trigger - 200 + static_cast<std::int64_t>(i))))
          << i;
    }
    std::ifstream in(sidecar_path(it->string()));
    const json j = json::parse(in);
    EXPECT_EQ(j["format"], "vibfuse-capture");
    EXPECT_EQ(j["version"], 1);
    EXPECT_EQ(j["wav"], it->filename().string());
    EXPECT_EQ(j["channel"], "mill/de");
    EXPECT_EQ(j["labels"]["machine"], "mill");
    EXPECT_EQ(j["labels"]["point"], "de");
    EXPECT_EQ(j["unit"], "m/s^2");
    EXPECT_EQ(j["sample_rate_hz"], 1000.0);
    EXPECT_EQ(j["first_index"], k.trigger - 200);
    EXPECT_EQ(j["samples"], 500);
    EXPECT_EQ(j["trigger"]["reason"], k.reason);
    EXPECT_EQ(j["trigger"]["index"], k.trigger);
    // Block times are index * 1 ms on the monotonic clock: the first sample lies 0.2 s before
    // the trigger on the wall clock too.
    const double first_s = j["first_time_unix_s"];
    const double trig_s = j["trigger"]["time_unix_s"];
    EXPECT_GT(first_s, 1.6e9);
    EXPECT_NEAR(trig_s - first_s, 0.2, 1e-6);
    EXPECT_EQ(std::string(j["first_time"]).size(),
              std::string("2026-12-17T02:57:32.123456789Z").size());
    EXPECT_EQ(j["state"], "full_load");
    EXPECT_EQ(j["speed_hz"], 24.5);
    const std::int64_t facts_at = k.at < 0 ? k.trigger - 250 : k.at;
    EXPECT_EQ(j["indicators"]["velocity_rms_mm_s"], 1.25 + static_cast<double>(facts_at));
    EXPECT_EQ(j["indicators_index"], facts_at);
  }
}

TEST_F(TriggeredCapture, RetentionDeletesTheSidecarWithItsCapture) {
  auto s = settings();
  s.event_retention_bytes = 4096;  // room for about one 500-sample capture (2 kB + header)
  {
    Recorder r(s, chans_, nullptr);
    std::int64_t pos = 0;
    for (const std::int64_t at : {500, 1500, 2500}) {
      for (; pos < at + 300; pos += 100) r.consume(block(pos, 100));
      outputs::Event e;
      e.kind = outputs::EventKind::kCaptureRequest;
      e.sample_index = at;
      e.set_name("interval");
      r.on_event(e);
    }
    for (; pos < 3500; pos += 100) r.consume(block(pos, 100));
  }
  const auto wavs = files(".wav");
  const auto sides = files(".json");
  ASSERT_EQ(wavs.size(), sides.size());
  ASSERT_LT(wavs.size(), 3U);
  for (std::size_t i = 0; i < wavs.size(); ++i) {
    EXPECT_EQ(sidecar_path(wavs[i].string()), sides[i].string());
  }
}

// ---- when the monitoring publisher asks (CaptureTriggers, pure) ----

TEST(CaptureTriggers, IntervalStateChangeAndIndicatorChange) {
  const std::vector<std::string> names = {"acceleration_rms_m_s2", "velocity_rms_mm_s"};
  std::vector<double> v = {1.0, 2.0};
  {
    alarms::CaptureTriggerSettings s;
    s.interval_s = 10.0;
    alarms::CaptureTriggers t(s, names);
    std::vector<double> fired;
    for (int k = 0; k <= 80; ++k) {
      if (t.on_window(0.5 * k, false, v) != nullptr) fired.push_back(0.5 * k);
    }
    // From the first window (t = 0) on, every 10 s.
    EXPECT_EQ(fired, (std::vector<double>{10, 20, 30, 40}));
  }
  {
    alarms::CaptureTriggerSettings s;
    s.on_state_change = true;
    alarms::CaptureTriggers t(s, names);
    EXPECT_EQ(t.on_window(0, false, v), nullptr);
    EXPECT_STREQ(t.on_window(1, true, v), "state_change");
    EXPECT_EQ(t.on_window(2, false, v), nullptr);
  }
  {
    alarms::CaptureTriggerSettings s;
    s.indicator_change_pct = 20.0;
    alarms::CaptureTriggers t(s, names);
    EXPECT_EQ(t.on_window(0, false, v), nullptr);  // reference 2.0 mm/s
    v[1] = 2.39;                                   // +19.5 %
    EXPECT_EQ(t.on_window(1, false, v), nullptr);
    v[1] = 2.41;  // +20.5 %
    EXPECT_STREQ(t.on_window(2, false, v), "indicator_change");
    // The reference is now 2.41: 2.0 is -17 % of it.
    v[1] = 2.0;
    EXPECT_EQ(t.on_window(3, false, v), nullptr);
    v[1] = 1.9;  // -21 %
    EXPECT_STREQ(t.on_window(4, false, v), "indicator_change");
  }
  alarms::CaptureTriggerSettings bad;
  bad.indicators = {"nope"};
  EXPECT_THROW(alarms::CaptureTriggers(bad, names), std::invalid_argument);
}

}  // namespace
}  // namespace vibfuse::recorder
