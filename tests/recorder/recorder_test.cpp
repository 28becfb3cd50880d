// Recorder tests. Every WAV file is read back with sox/soxi (an independent reader that handles
// IEEE-float format 3), never with our own parser.
// Over 400 lines: one test per recorder behaviour (file layout, sidecars, retention, rotation),
// all on the same publisher harness and WAV reader.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <regex>
#include <thread>

#include "vibfuse/config/diagnostics.hpp"
#include "vibfuse/recorder/recorder.hpp"
#include "wav_read.hpp"

using namespace vibfuse;
using namespace vibfuse::recorder;
namespace fs = std::filesystem;
using namespace vibfuse::recorder::test;  // NOLINT: value, sox_read, soxi_samples

namespace {

/// An alarm transition as the monitoring publisher publishes it.
outputs::Event alarm_event(std::uint32_t ch, std::int64_t index, std::uint8_t from, std::uint8_t to,
                           std::uint8_t health = 0) {
  outputs::Event e;
  e.kind = outputs::EventKind::kAlarm;
  e.channel = ch;
  e.sample_index = index;
  e.from = from;
  e.to = to;
  e.health = health;
  e.set_name("velocity_rms_mm_s");
  return e;
}

/// Fresh temporary directory per test, removed afterwards.
class RecorderTest : public testing::Test {
 protected:
  void SetUp() override { dir_ = vibfuse::recorder::test::fresh_test_dir("vibfuse-rec-"); }
  void TearDown() override { fs::remove_all(dir_); }

  RecorderSettings settings() const {
    RecorderSettings s;
    s.dir = dir_.string();
    s.event_pre_s = 0.2;
    s.event_post_s = 0.3;
    return s;
  }
  static outputs::FusedBlock block(std::uint32_t ch, std::int64_t first, std::uint32_t n,
                                   double (*fn)(std::int64_t) = value) {
    outputs::FusedBlock b;
    b.channel = ch;
    b.first_index = first;
    b.count = n;
    b.mono_time_ns = first * 1'000'000;  // 1 kHz
    for (std::uint32_t i = 0; i < n; ++i) b.samples[i] = fn(first + i);
    return b;
  }
  /// Recording files (not events), sorted by the first sample index in their name.
  std::vector<std::pair<std::int64_t, fs::path>> recordings() const {
    std::vector<std::pair<std::int64_t, fs::path>> out;
    const std::regex re(".*-([0-9]+)\\.wav");
    for (const auto& e : fs::directory_iterator(dir_)) {
      std::smatch m;
      const auto name = e.path().filename().string();
      if (e.is_regular_file() && std::regex_match(name, m, re)) {
        out.emplace_back(std::stoll(m[1]), e.path());
      }
    }
    std::sort(out.begin(), out.end());
    return out;
  }
  std::vector<fs::path> events() const {
    std::vector<fs::path> out;
    for (const auto& e : fs::directory_iterator(dir_ / "events")) {
      if (e.path().extension() == ".wav") out.push_back(e.path());  // sidecars sit beside them
    }
    std::sort(out.begin(), out.end());
    return out;
  }

  fs::path dir_;
  const std::vector<outputs::ChannelInfo> chans_{{0, "pump/de x", 1000.0, {}},
                                                 {1, "fan", 1000.0, {}}};
};

}  // namespace

TEST_F(RecorderTest, RotatesBySizeAndKeepsEverySample) {
  auto s = settings();
  // Header 58 bytes + 4 blocks of 512 float32 = 8250 bytes: a fifth block would exceed it.
  s.rotate_bytes = 58 + 4 * 512 * 4;
  {
    Recorder r(s, chans_, nullptr);
    for (int k = 0; k < 10; ++k) r.consume(block(0, k * 512, 512));
    r.close();
  }
  const auto files = recordings();
  ASSERT_EQ(files.size(), 3U);  // 4 + 4 + 2 blocks
  const std::int64_t firsts[] = {0, 2048, 4096};
  const long counts[] = {2048, 2048, 1024};
  for (std::size_t f = 0; f < files.size(); ++f) {
    EXPECT_EQ(files[f].first, firsts[f]);
    EXPECT_EQ(soxi_samples(files[f].second), counts[f]);
    EXPECT_EQ(run_capture("soxi -r '" + files[f].second.string() + "'"), "1000\n");
    EXPECT_LE(fs::file_size(files[f].second), s.rotate_bytes);
    const auto x = sox_read(files[f].second);
    ASSERT_EQ(static_cast<long>(x.size()), counts[f]);
    for (std::size_t i = 0; i < x.size(); ++i) {
      ASSERT_EQ(x[i], static_cast<float>(value(firsts[f] + static_cast<std::int64_t>(i))));
    }
  }
  // The channel name became a safe file-name prefix.
  EXPECT_THAT(files[0].second.filename().string(), testing::StartsWith("pump_de_x-"));
}

TEST_F(RecorderTest, RotatesBySignalDurationAndOnGaps) {
  auto s = settings();
  s.rotate_period_s = 1.0;  // 1000 samples at 1 kHz
  {
    Recorder r(s, chans_, nullptr);
    for (int k = 0; k < 5; ++k) r.consume(block(1, k * 400, 400));  // 400+400 | 400+400 | 400
    r.consume(block(1, 10000, 400));  // gap: a WAV has no timestamps, so a new file
    r.close();
  }
  const auto files = recordings();
  ASSERT_EQ(files.size(), 4U);
  EXPECT_EQ(files[0].first, 0);
  EXPECT_EQ(files[1].first, 800);
  EXPECT_EQ(files[2].first, 1600);
  EXPECT_EQ(files[3].first, 10000);
  EXPECT_EQ(soxi_samples(files[0].second), 800);
  EXPECT_EQ(soxi_samples(files[2].second), 400);
  EXPECT_EQ(soxi_samples(files[3].second), 400);
}

TEST_F(RecorderTest, RetentionDeletesOldestFirst) {
  auto s = settings();
  s.rotate_bytes = 58 + 2 * 512 * 4;  // 2 blocks per file, 4154 bytes
  s.retention_bytes = 3 * 4154;       // room for three files
  std::uint64_t deleted = 0;
  {
    Recorder r(s, chans_, nullptr);
    for (int k = 0; k < 20; ++k) r.consume(block(0, k * 512, 512));  // 10 files
    r.close();
    deleted = r.stats().files_deleted;
  }
  const auto files = recordings();
  ASSERT_EQ(files.size(), 3U);
  EXPECT_EQ(deleted, 7U);
  // The newest three remain: first indices 7*1024, 8*1024, 9*1024.
  EXPECT_EQ(files[0].first, 7 * 1024);
  EXPECT_EQ(files[2].first, 9 * 1024);
  std::uint64_t total = 0;
  for (const auto& f : files) total += fs::file_size(f.second);
  EXPECT_LE(total, s.retention_bytes);

  // A restart counts the files already there: two more files push out the two oldest.
  {
    Recorder r(s, chans_, nullptr);
    for (int k = 20; k < 24; ++k) r.consume(block(0, k * 512, 512));
    r.close();
  }
  const auto after = recordings();
  ASSERT_EQ(after.size(), 3U);
  EXPECT_EQ(after[0].first, 9 * 1024);
  EXPECT_EQ(after[2].first, 11 * 1024);
}

TEST_F(RecorderTest, SurvivesSigkillMidWriteAndRepairsOnRestart) {
  auto s = settings();
  s.rotate_bytes = 1ULL << 30;
  // Headers are refreshed once at the first tick and then not for an hour: the file's header is
  // certainly stale when the child dies, so the repair is what makes it readable.
  s.header_update_period_s = 3600.0;
  int pipefd[2];
  ASSERT_EQ(::pipe(pipefd), 0);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::close(pipefd[0]);
    Recorder r(s, chans_, nullptr);
    for (std::int64_t k = 0;; ++k) {
      r.consume(block(0, k * 512, 512));
      r.tick();
      // Report only after the write returned: the parent then knows that much is on disk.
      const std::int64_t done = k + 1;
      if (::write(pipefd[1], &done, sizeof done) != sizeof done) ::_exit(1);
    }
  }
  ::close(pipefd[1]);
  std::int64_t blocks = 0;
  while (blocks < 300) {
    ASSERT_EQ(::read(pipefd[0], &blocks, sizeof blocks), static_cast<ssize_t>(sizeof blocks));
  }
  ::kill(child, SIGKILL);
  int status = 0;
  ::waitpid(child, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status));
  // Drain what the child reported before it died.
  std::int64_t more = 0;
  while (::read(pipefd[0], &more, sizeof more) == static_cast<ssize_t>(sizeof more)) blocks = more;
  ::close(pipefd[0]);

  auto files = recordings();
  ASSERT_EQ(files.size(), 1U);
  // Before the repair a reader believes the stale header (refreshed only at the first tick).
  EXPECT_LT(soxi_samples(files[0].second), blocks * 512);
  // Tear the last sample, as a crash in the middle of write(2) can, unless the kill already did
  // (it may cut the write in flight short, even inside a sample).
  if (std::filesystem::file_size(files[0].second) % 4 == 0) {
    std::ofstream tail(files[0].second, std::ios::app | std::ios::binary);
    tail.write("\x01\x02", 2);
  }
  {
    Recorder r(s, chans_, nullptr);
    EXPECT_EQ(r.stats().files_repaired, 1U);
  }
  const auto x = sox_read(files[0].second);
  EXPECT_EQ(soxi_samples(files[0].second), static_cast<long>(x.size()));
  EXPECT_GE(static_cast<std::int64_t>(x.size()), blocks * 512);
  // The torn sample was cut: what remains are the child's whole samples, each the one it wrote
  // (a write the kill cut short leaves part of a block, never a wrong value).
  // Every sample of a write that returned is intact. In the write the kill interrupted the
  // kernel may leave zeros where it had not copied the data yet (seen here about once in 15
  // runs), never anything else.
  const auto confirmed = static_cast<std::size_t>(blocks) * 512;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const auto want = static_cast<float>(value(static_cast<std::int64_t>(i)));
    if (i >= confirmed && x[i] == 0.0F) continue;
    ASSERT_EQ(x[i], want) << "sample " << i << " of " << x.size() << "; " << blocks
                          << " blocks reported written";
  }
  // A second start finds nothing to repair.
  Recorder again(s, chans_, nullptr);
  EXPECT_EQ(again.stats().files_repaired, 0U);
}

TEST_F(RecorderTest, NonWavAndForeignFilesAreLeftAlone) {
  {
    std::ofstream junk(dir_ / "junk.wav");
    junk << "not a wav";
  }
  Recorder r(settings(), chans_, nullptr);
  EXPECT_EQ(r.stats().files_invalid, 1U);
  EXPECT_TRUE(fs::exists(dir_ / "junk.wav"));
}

TEST_F(RecorderTest, EventCaptureByTriggerHasPreAndPostSignal) {
  auto s = settings();
  s.continuous = false;
  {
    Recorder r(s, chans_, nullptr);
    for (int k = 0; k < 5; ++k) r.consume(block(1, k * 100, 100));
    // An alarm fires on another thread between blocks 499 and 500; its event carries no sample
    // position, so the capture starts at the next sample the recorder sees.
    outputs::EventBus bus;
    outputs::EventBus::Reader reader(bus);
    std::thread([&] { bus.publish(alarm_event(1, -1, 0, 1)); }).join();
    outputs::Event e;
    ASSERT_TRUE(reader.next(e));
    r.on_event(e);
    for (int k = 5; k < 12; ++k) r.consume(block(1, k * 100, 100));
    EXPECT_EQ(r.stats().events_written, 1U);
    r.close();
  }
  EXPECT_TRUE(recordings().empty());  // continuous: false
  const auto ev = events();
  ASSERT_EQ(ev.size(), 1U);
  EXPECT_THAT(ev[0].filename().string(), testing::EndsWith("-500-alarm.wav"));
  // 0.2 s before the trigger sample (index 500) and 0.3 s from it: indices 300..799.
  const auto x = sox_read(ev[0]);
  ASSERT_EQ(x.size(), 500U);
  for (std::size_t i = 0; i < x.size(); ++i) {
    ASSERT_EQ(x[i], static_cast<float>(value(300 + static_cast<std::int64_t>(i))));
  }
}

namespace {
double spike_at_1234(std::int64_t idx) {
  return idx == 1234 ? 0.75 : value(idx) / 128.0;
}

// The history's bound (outputs/history.hpp) for sample `idx` of spike_at_1234 written from index
// 0 into a fresh history (ring position = index): max(peak / 32767.5, 2^-142), peak the largest
// |x| of its 64-position block. The spike's block [1216, 1280) is coarse (step 2^-15 against the
// 2^-20 of the samples around it): those pre-trigger samples are not bit-exact.
double spike_history_bound(std::int64_t idx) {
  const std::int64_t first = idx / 64 * 64;
  float peak = 0;
  for (std::int64_t j = first; j < first + 64; ++j) {
    peak = std::max(peak, std::abs(static_cast<float>(spike_at_1234(j))));
  }
  return std::max(static_cast<double>(peak) / 32767.5, std::ldexp(1.0, -142));
}
}  // namespace

TEST_F(RecorderTest, EventCaptureByThreshold) {
  auto s = settings();
  s.trigger_abs_threshold_m_s2 = 0.5;
  {
    Recorder r(s, chans_, nullptr);
    for (int k = 0; k < 30; ++k) r.consume(block(0, k * 100, 100, spike_at_1234));
    r.close();
  }
  const auto ev = events();
  ASSERT_EQ(ev.size(), 1U);
  EXPECT_THAT(ev[0].filename().string(), testing::EndsWith("-1234-threshold.wav"));
  const auto x = sox_read(ev[0]);
  ASSERT_EQ(x.size(), 500U);  // [1034, 1534)
  EXPECT_EQ(x[200], 0.75F);
  EXPECT_EQ(x[0], static_cast<float>(spike_at_1234(1034)));
  EXPECT_EQ(x[499], static_cast<float>(spike_at_1234(1533)));
  // Continuous recording ran alongside and is complete.
  std::size_t total = 0;
  for (const auto& f : recordings()) total += sox_read(f.second).size();
  EXPECT_EQ(total, 3000U);
}

// In the daemon the fusion thread writes the shared history ahead of the recorder's ring: the
// capture's pre-trigger comes from there, the same samples as from the recorder's own copy.
TEST_F(RecorderTest, EventCaptureReadsThePreTriggerFromASharedHistory) {
  auto s = settings();
  s.trigger_abs_threshold_m_s2 = 0.5;
  s.continuous = false;
  outputs::SampleHistory shared({Recorder::history_samples(s, chans_[0]) + 400});
  {
    Recorder r(s, chans_, nullptr, nullptr, &shared);
    for (int k = 0; k < 30; ++k) {
      const auto b = block(0, k * 100, 100, spike_at_1234);
      shared.write(0, b.first_index, b.samples.data(), b.count);
      if (k >= 3) r.consume(block(0, (k - 3) * 100, 100, spike_at_1234));  // 3 blocks behind
    }
    for (int k = 27; k < 30; ++k) r.consume(block(0, k * 100, 100, spike_at_1234));
    r.close();
    EXPECT_EQ(r.stats().history_lost, 0U);
  }
  const auto ev = events();
  ASSERT_EQ(ev.size(), 1U);
  const auto x = sox_read(ev[0]);
  ASSERT_EQ(x.size(), 500U);  // [1034, 1534)
  // The pre-trigger [1034, 1234) from the history, to its 16-bit block floating point bound (the
  // spike's block is 2^-15 steps: 1216-1233 are off by up to 2^-16); the rest as it arrived.
  std::size_t inexact = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const std::int64_t idx = 1034 + static_cast<std::int64_t>(i);
    const auto want = static_cast<float>(spike_at_1234(idx));
    if (idx < 1234) {
      ASSERT_LE(std::abs(static_cast<double>(x[i]) - static_cast<double>(want)),
                spike_history_bound(idx))
          << idx;
      inexact += x[i] != want ? 1 : 0;
    } else {
      ASSERT_EQ(x[i], want) << idx;
    }
  }
  EXPECT_GT(inexact, 0U);  // the bound, not bit-exactness, is what the capture was held to
  EXPECT_EQ(shared.lost_reads(), 0U);
}

// A recorder that fell further behind the shared history than it holds finds its pre-trigger
// gone: the capture is not written short, and the loss is counted.
TEST_F(RecorderTest, APreTriggerOverwrittenInTheSharedHistoryIsCountedNotWritten) {
  auto s = settings();
  s.trigger_abs_threshold_m_s2 = 0.5;
  s.continuous = false;
  outputs::SampleHistory shared({Recorder::history_samples(s, chans_[0])});
  {
    Recorder r(s, chans_, nullptr, nullptr, &shared);
    for (int k = 0; k < 30; ++k) {
      const auto b = block(0, k * 100, 100, spike_at_1234);
      shared.write(0, b.first_index, b.samples.data(), b.count);
    }
    for (int k = 0; k < 30; ++k) r.consume(block(0, k * 100, 100, spike_at_1234));
    r.close();
    EXPECT_EQ(r.stats().history_lost, 1U);
    EXPECT_EQ(r.stats().events_started, 1U);
  }
  EXPECT_TRUE(events().empty());
  EXPECT_EQ(shared.lost_reads(), 1U);
}

TEST_F(RecorderTest, ShortPreTriggerWhenTheRingIsNotFullYet) {
  auto s = settings();
  s.continuous = false;
  Recorder r(s, chans_, nullptr);
  r.consume(block(0, 0, 50));
  outputs::EventBus bus;
  outputs::EventBus::Reader reader(bus);
  trigger(0, bus);
  trigger(7, bus);  // no such channel: ignored and counted
  outputs::Event e;
  while (reader.next(e)) r.on_event(e);
  for (int k = 0; k < 4; ++k) r.consume(block(0, 50 + k * 100, 100));
  r.close();
  const auto ev = events();
  ASSERT_EQ(ev.size(), 1U);
  EXPECT_THAT(ev[0].filename().string(), testing::EndsWith("-50-manual.wav"));
  EXPECT_EQ(sox_read(ev[0]).size(), 350U);  // the 50 samples that existed + 300 after
  EXPECT_EQ(r.stats().triggers_ignored, 1U);
}

// The alarm is judged on the monitoring publisher's thread, which may be behind or ahead of the
// recorder's: the event carries the alarm's sample index and the capture is centred on it.
TEST_F(RecorderTest, AlarmEventIsCapturedAroundItsSampleIndexWhenItArrivesLate) {
  auto s = settings();  // 0.2 s pre, 0.3 s post at 1 kHz; the ring also keeps 1 s of delay
  s.continuous = false;
  {
    Recorder r(s, chans_, nullptr);
    for (int k = 0; k < 10; ++k) r.consume(block(0, k * 100, 100));
    // The alarm rose at sample 700; the recorder is already at 1000.
    r.on_event(alarm_event(0, 700, 0, 2));
    for (int k = 10; k < 14; ++k) r.consume(block(0, k * 100, 100));
    r.close();
  }
  const auto ev = events();
  ASSERT_EQ(ev.size(), 1U);
  EXPECT_THAT(ev[0].filename().string(), testing::EndsWith("-700-alarm.wav"));
  const auto x = sox_read(ev[0]);
  ASSERT_EQ(x.size(), 500U);  // [500, 1000)
  for (std::size_t i = 0; i < x.size(); ++i) {
    ASSERT_EQ(x[i], static_cast<float>(value(500 + static_cast<std::int64_t>(i)))) << i;
  }
}

TEST_F(RecorderTest, FinishedCaptureIsAnnouncedOnTheBusWithItsPathAndIndices) {
  auto s = settings();  // 0.2 s pre, 0.3 s post at 1 kHz
  s.continuous = false;
  outputs::EventBus bus;
  outputs::EventBus::Reader reader(bus);
  {
    Recorder r(s, chans_, nullptr);
    r.announce_captures_on(&bus);
    for (int k = 0; k < 10; ++k) r.consume(block(0, k * 100, 100));
    r.on_event(alarm_event(0, 700, 0, 2));
    for (int k = 10; k < 11; ++k) r.consume(block(0, k * 100, 100));  // capture [500, 1000)
    r.close();
  }
  std::vector<outputs::Event> got;
  outputs::Event e;
  while (reader.next(e)) got.push_back(e);
  ASSERT_EQ(got.size(), 1U);
  EXPECT_EQ(got[0].kind, outputs::EventKind::kCaptureWritten);
  EXPECT_EQ(got[0].channel, 0U);
  EXPECT_EQ(got[0].sample_index, 500);  // the file's first sample
  EXPECT_EQ(got[0].trigger_index, 700);
  EXPECT_EQ(got[0].name_view(), "alarm");
  const auto ev = events();
  ASSERT_EQ(ev.size(), 1U);
  EXPECT_EQ(got[0].path_view(), ev[0].string());
  EXPECT_EQ(soxi_samples(ev[0]), 500);  // complete when announced
  // The recorder's own reader ignores announcements: no trigger counted for them.
  Recorder r2(s, chans_, nullptr);
  r2.on_event(got[0]);
  EXPECT_EQ(r2.stats().triggers_ignored + r2.stats().triggers_accepted, 0U);
}

TEST_F(RecorderTest, AlarmEventAheadOfTheRecorderWaitsForItsSample) {
  auto s = settings();
  s.continuous = false;
  {
    Recorder r(s, chans_, nullptr);
    r.consume(block(0, 0, 100));
    r.on_event(alarm_event(0, 654, 0, 1));  // the recorder is at 100
    r.on_event(alarm_event(0, 700, 1, 2));  // escalation while pending: absorbed
    for (int k = 1; k < 14; ++k) r.consume(block(0, k * 100, 100));
    EXPECT_EQ(r.stats().triggers_accepted, 1U);
    EXPECT_EQ(r.stats().triggers_absorbed, 1U);
    r.close();
  }
  const auto ev = events();
  ASSERT_EQ(ev.size(), 1U);
  EXPECT_THAT(ev[0].filename().string(), testing::EndsWith("-654-alarm.wav"));
  const auto x = sox_read(ev[0]);
  ASSERT_EQ(x.size(), 500U);  // [454, 954)
  for (std::size_t i = 0; i < x.size(); ++i) {
    ASSERT_EQ(x[i], static_cast<float>(value(454 + static_cast<std::int64_t>(i)))) << i;
  }
}

TEST_F(RecorderTest, WhichAlarmLevelsTriggerIsConfigurable) {
  auto s = settings();
  s.continuous = false;
  s.event_on_alarm = "danger";
  {
    Recorder r(s, chans_, nullptr);
    r.consume(block(0, 0, 100));
    r.on_event(alarm_event(0, 100, 0, 1));     // into alert: not wanted
    r.on_event(alarm_event(0, 100, 2, 0));     // a fall never triggers
    r.on_event(alarm_event(0, 100, 0, 1, 1));  // sensor health: off by default
    for (int k = 1; k < 10; ++k) r.consume(block(0, k * 100, 100));
    EXPECT_EQ(r.stats().triggers_ignored, 3U);
    r.on_event(alarm_event(0, 950, 1, 2));  // into danger
    for (int k = 10; k < 14; ++k) r.consume(block(0, k * 100, 100));
    r.close();
  }
  const auto ev = events();
  ASSERT_EQ(ev.size(), 1U);
  EXPECT_THAT(ev[0].filename().string(), testing::EndsWith("-950-alarm.wav"));
}

TEST(EventBus, EveryReaderSeesEveryEventInOrder) {
  outputs::EventBus bus;
  bus.publish(alarm_event(3, 1, 0, 1));  // before the readers exist: not seen
  outputs::EventBus::Reader a(bus), b(bus);
  for (int i = 0; i < 10; ++i) bus.publish(alarm_event(static_cast<std::uint32_t>(i), i, 0, 2));
  for (auto* r : {&a, &b}) {
    outputs::Event e;
    for (int i = 0; i < 10; ++i) {
      ASSERT_TRUE(r->next(e));
      EXPECT_EQ(e.channel, static_cast<std::uint32_t>(i));
      EXPECT_EQ(e.sample_index, i);
      EXPECT_EQ(e.to, 2);
      EXPECT_EQ(e.name_view(), "velocity_rms_mm_s");
    }
    EXPECT_FALSE(r->next(e));
    EXPECT_EQ(r->lost(), 0U);
  }
}

TEST(EventBus, ASlowReaderLosesTheOldestAndCountsThem) {
  outputs::EventBus bus;
  outputs::EventBus::Reader r(bus);
  const std::uint64_t n = outputs::EventBus::kCapacity + 100;
  for (std::uint64_t i = 0; i < n; ++i)
    bus.publish(alarm_event(0, static_cast<std::int64_t>(i), 0, 1));
  outputs::Event e;
  ASSERT_TRUE(r.next(e));
  EXPECT_EQ(e.sample_index, 100);  // the oldest kept
  EXPECT_EQ(r.lost(), 100U);
  std::uint64_t got = 1;
  while (r.next(e)) ++got;
  EXPECT_EQ(got, outputs::EventBus::kCapacity);
}

// Two writers and a reader on three threads (run under TSan by tools/ci-extra.sh): every event
// is either read, intact and in per-writer order, or counted as lost; never torn.
TEST(EventBus, ConcurrentWritersNeverTearEvents) {
  outputs::EventBus bus;
  outputs::EventBus::Reader r(bus);
  constexpr int kPerWriter = 20000;
  std::atomic<int> done{0};
  auto writer = [&](std::uint32_t id) {
    for (int i = 0; i < kPerWriter; ++i) {
      auto e = alarm_event(id, i, 0, 1);
      e.reserved[0] = static_cast<std::uint8_t>(i & 0xff);  // a second copy of the index
      bus.publish(e);
    }
    done.fetch_add(1);
  };
  std::thread w0(writer, 0), w1(writer, 1);
  std::uint64_t read = 0;
  std::int64_t last[2] = {-1, -1};
  outputs::Event e;
  for (;;) {
    const bool finished = done.load() == 2;
    while (r.next(e)) {
      ++read;
      ASSERT_LT(e.channel, 2U);
      ASSERT_EQ(e.reserved[0], static_cast<std::uint8_t>(e.sample_index & 0xff));
      ASSERT_GT(e.sample_index, last[e.channel]);
      last[e.channel] = e.sample_index;
    }
    if (finished) break;
  }
  w0.join();
  w1.join();
  EXPECT_EQ(read + r.lost(), 2U * kPerWriter);
}

TEST(RecorderSettingsSchema, RejectsBadSettingsWithKeyPaths) {
  config::Diagnostics d("test.yaml");
  const config::Context c{d, "publishers[1].settings"};
  const auto node = YAML::Load("dir: /tmp/x\nrotate_byte: 10\nevent_post_s: -1\n");
  EXPECT_FALSE(RecorderSettings::schema().parse(node, c));
  const auto text = d.to_string();
  EXPECT_THAT(text, testing::HasSubstr("publishers[1].settings.rotate_byte: unknown key"));
  EXPECT_THAT(text, testing::HasSubstr("did you mean 'rotate_bytes'"));
  EXPECT_THAT(text, testing::HasSubstr("publishers[1].settings.event_post_s"));
  const auto desc = recorder_publisher_descriptor();
  EXPECT_EQ(desc.type, "recorder");
  config::Diagnostics d2("ok.yaml");
  const config::Context c2{d2, "p"};
  EXPECT_NE(desc.create(config::RawNode{YAML::Load("dir: /tmp/y\n"), "p"}, c2), nullptr);
  EXPECT_TRUE(d2.ok());
}
