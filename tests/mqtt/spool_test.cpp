// The MQTT uplink's spool, payloads and settings without a broker: append/read/release, reload
// after the writer is gone (a child killed with SIGKILL), a torn tail, limits by bytes and by
// age, sequence numbers kept across segment deletion, capture chunks that reassemble to the
// samples, one writer per directory, and settings errors with key paths.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "vibfuse/mqtt/payloads.hpp"
#include "vibfuse/mqtt/settings.hpp"
#include "vibfuse/mqtt/spool.hpp"

namespace fs = std::filesystem;
using namespace vibfuse::mqtt;

namespace {

struct TempDir {
  fs::path path;
  TempDir() {
    char tmpl[] = "/tmp/vibfuse-spool-XXXXXX";
    path = mkdtemp(tmpl);
  }
  ~TempDir() { fs::remove_all(path); }
};

SpoolLimits never_sync(std::uint64_t bytes = 1 << 20, double age_s = 3600) {
  SpoolLimits l;
  l.max_bytes = bytes;
  l.max_age_s = age_s;
  l.fsync = FsyncPolicy::kNever;
  return l;
}

}  // namespace

TEST(MqttSpool, AppendReadReleaseInOrder) {
  TempDir d;
  Spool s(d.path.string(), never_sync());
  const auto a = s.append("t/a", 1, "one", 10);
  const auto b = s.append("t/b", 1, "two", 11);
  const auto c = s.append("t/a", 2, "three", 12);
  EXPECT_EQ(a + 1, b);
  EXPECT_EQ(b + 1, c);
  EXPECT_EQ(s.stats().queued_messages, 3U);
  SpoolRecord r;
  ASSERT_TRUE(s.read(b, r));
  EXPECT_EQ(r.topic, "t/b");
  EXPECT_EQ(r.payload, "two");
  EXPECT_EQ(r.time_ns, 11);
  s.release(b);  // out of order: the mark stays at a
  EXPECT_EQ(s.released_below(), a);
  EXPECT_FALSE(s.read(b, r));
  s.release(a);
  EXPECT_EQ(s.released_below(), c);
  EXPECT_EQ(*s.next_unreleased(a), c);
  EXPECT_EQ(s.last_seq("t/a"), 2U);
  EXPECT_EQ(s.stats().queued_messages, 1U);
}

TEST(MqttSpool, SecondWriterOnTheSameDirectoryIsRefused) {
  TempDir d;
  Spool first(d.path.string(), never_sync());
  EXPECT_THROW(Spool(d.path.string(), never_sync()), std::runtime_error);
}

TEST(MqttSpool, SurvivesSigkillOfTheWriterAndKeepsUnreleased) {
  TempDir d;
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    Spool s(d.path.string(), never_sync(64 << 20));
    for (int i = 1; i <= 5000; ++i) {
      const auto id = s.append("x/" + std::to_string(i % 3), static_cast<std::uint64_t>(i),
                               "payload-" + std::to_string(i), i);
      if (i <= 1000) s.release(id);
    }
    s.tick(0);  // writes the release mark (no fsync: kill -9 keeps the page cache)
    kill(getpid(), SIGKILL);
    _exit(1);
  }
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status));
  Spool s(d.path.string(), never_sync(64 << 20));
  EXPECT_EQ(s.stats().loaded, 4000U);
  EXPECT_EQ(s.released_below(), 1001U);
  SpoolRecord r;
  ASSERT_TRUE(s.read(1001, r));
  EXPECT_EQ(r.payload, "payload-1001");
  ASSERT_TRUE(s.read(5000, r));
  EXPECT_EQ(r.payload, "payload-5000");
  EXPECT_EQ(s.last_seq("x/2"), 5000U);  // 5000 % 3 == 2
  EXPECT_EQ(s.last_seq("x/0"), 4998U);  // the last one on that topic
  EXPECT_EQ(s.next_id(), 5001U);
}

TEST(MqttSpool, TornTailIsCutAndCounted) {
  TempDir d;
  {
    Spool s(d.path.string(), never_sync());
    s.append("t", 1, "complete", 1);
    s.append("t", 2, "torn-away", 2);
  }
  fs::path seg;
  for (const auto& e : fs::directory_iterator(d.path)) {
    if (e.path().extension() == ".spool") seg = e.path();
  }
  fs::resize_file(seg, fs::file_size(seg) - 3);  // a power cut in the middle of the last write
  Spool s(d.path.string(), never_sync());
  EXPECT_EQ(s.stats().torn_records, 1U);
  EXPECT_EQ(s.stats().loaded, 1U);
  SpoolRecord r;
  ASSERT_TRUE(s.read(1, r));
  EXPECT_EQ(r.payload, "complete");
  EXPECT_EQ(s.next_id(), 2U);
  EXPECT_EQ(s.append("t", 2, "again", 3), 2U);
}

TEST(MqttSpool, FullSpoolDropsTheOldestAndCountsThem) {
  TempDir d;
  Spool s(d.path.string(), never_sync(65536));
  const std::string payload(1000, 'p');
  for (int i = 1; i <= 200; ++i) s.append("t", static_cast<std::uint64_t>(i), payload, i);
  s.enforce_limits(200);
  const auto& st = s.stats();
  EXPECT_LE(st.queued_bytes, 65536U);
  EXPECT_GT(st.dropped_bytes, 0U);
  EXPECT_EQ(st.dropped_bytes + st.queued_messages, 200U);
  // The newest are kept, the oldest gone.
  SpoolRecord r;
  EXPECT_TRUE(s.read(200, r));
  EXPECT_FALSE(s.read(1, r));
  EXPECT_EQ(s.released_below(), 1 + st.dropped_bytes);
}

TEST(MqttSpool, OldMessagesAreDroppedByAge) {
  TempDir d;
  Spool s(d.path.string(), never_sync(1 << 20, 10.0));
  s.append("t", 1, "old", 0);
  s.append("t", 2, "new", 15'000'000'000);
  s.enforce_limits(20'000'000'000);  // 20 s: the first is 20 s old, the second 5 s
  EXPECT_EQ(s.stats().dropped_age, 1U);
  EXPECT_EQ(s.stats().queued_messages, 1U);
}

TEST(MqttSpool, SequenceNumbersSurviveDeletedSegments) {
  TempDir d;
  {
    Spool s(d.path.string(), never_sync(65536));  // 64 KiB segments
    const std::string payload(2000, 'q');
    for (int i = 1; i <= 100; ++i) {
      s.release(s.append(i == 1 ? "rare" : "busy", static_cast<std::uint64_t>(i), payload, i));
      s.tick(0);
    }
    EXPECT_EQ(s.stats().queued_messages, 0U);
  }
  std::size_t segments = 0;
  for (const auto& e : fs::directory_iterator(d.path)) segments += e.path().extension() == ".spool";
  EXPECT_LT(segments, 3U);  // fully acknowledged segments were deleted
  Spool s(d.path.string(), never_sync(65536));
  EXPECT_EQ(s.last_seq("rare"), 1U);  // from the newest segment's checkpoint
  EXPECT_EQ(s.last_seq("busy"), 100U);
  EXPECT_EQ(s.stats().loaded, 0U);
}

TEST(MqttPayloads, CaptureChunksReassembleToTheSamples) {
  std::vector<float> x(10000);
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = static_cast<float>(i) * 0.5F - 7.0F;
  CaptureMessage c;
  c.channel = "mill/de";
  c.rate_hz = 2000;
  c.first_index = 1000;
  c.trigger_index = 3000;
  c.reason = "alarm";
  c.capture_id = "mill_de-3000";
  const auto chunks = capture_chunks(41, c, x, 8192);
  ASSERT_GT(chunks.size(), 4U);
  std::vector<float> back;
  for (std::size_t k = 0; k < chunks.size(); ++k) {
    const auto& p = chunks[k];
    ASSERT_LE(p.size(), 8192U);
    const auto* u = reinterpret_cast<const unsigned char*>(p.data());
    const std::uint32_t n = (std::uint32_t{u[0]} << 24) | (std::uint32_t{u[1]} << 16) |
                            (std::uint32_t{u[2]} << 8) | u[3];
    const auto h = nlohmann::json::parse(p.substr(4, n));
    EXPECT_EQ(h["seq"], 41 + k);
    EXPECT_EQ(h["chunk"], k);
    EXPECT_EQ(h["chunks"], chunks.size());
    EXPECT_EQ(h["chunk_first_index"], 1000 + back.size());
    EXPECT_EQ(h["trigger"]["index"], 3000);
    const std::size_t count = h["count"];
    ASSERT_EQ(p.size(), 4 + n + 4 * count);
    const std::size_t old = back.size();
    back.resize(old + count);
    std::memcpy(back.data() + old, p.data() + 4 + n, 4 * count);
  }
  EXPECT_EQ(back, x);
}

TEST(MqttPayloads, TopicLevelsCannotCarryWildcardsOrSeparators) {
  EXPECT_EQ(topic_level("a/b+c#d e"), "a_b_c_d_e");
  EXPECT_EQ(channel_topic("vibfuse/s/g", "mill-de", "indicators"),
            "vibfuse/s/g/mill-de/indicators");
  EXPECT_EQ(indicator_unit("velocity_rms_mm_s"), "mm/s");
  EXPECT_EQ(indicator_unit("acceleration_rms_m_s2"), "m/s^2");
  EXPECT_EQ(utc_iso(1'700'000'000'123'000'000), "2023-11-14T22:13:20.123Z");
}

TEST(MqttSettingsSchema, RejectsUnknownKeysAndBadTopicsWithKeyPaths) {
  vibfuse::config::Diagnostics d("test.yaml");
  const vibfuse::config::Context c{d, "outputs.publishers[2].settings"};
  EXPECT_FALSE(MqttSettings::schema().parse(YAML::Load("spool_dri: /tmp/x\n"), c));
  EXPECT_THAT(d.to_string(),
              testing::HasSubstr("outputs.publishers[2].settings.spool_dri: unknown key (did you "
                                 "mean 'spool_dir'?)"));
  vibfuse::config::Diagnostics d2("test.yaml");
  const vibfuse::config::Context c2{d2, "s"};
  EXPECT_FALSE(MqttSettings::schema().parse(
      YAML::Load("site: a/b\ngateway: 'g#'\nusername: u\nmax_message_bytes: 1000000\n"
                 "spool_max_bytes: 65536\nfsync: sometimes\n"),
      c2));
  const auto text = d2.to_string();
  EXPECT_THAT(text, testing::HasSubstr("s.fsync: 'sometimes' is not one of"));
  vibfuse::config::Diagnostics d3("test.yaml");
  const vibfuse::config::Context c3{d3, "s"};
  EXPECT_FALSE(MqttSettings::schema().parse(
      YAML::Load("site: a/b\ngateway: 'g#'\nusername: u\nmax_message_bytes: 1000000\n"
                 "spool_max_bytes: 65536\n"),
      c3));
  const auto t3 = d3.to_string();
  EXPECT_THAT(t3, testing::HasSubstr("s.site: must be one topic level"));
  EXPECT_THAT(t3, testing::HasSubstr("s.gateway: must be one topic level"));
  EXPECT_THAT(t3, testing::HasSubstr("username and password_file go together"));
  EXPECT_THAT(t3, testing::HasSubstr("s.spool_max_bytes: must hold at least 4 messages"));
  vibfuse::config::Diagnostics ok("ok.yaml");
  EXPECT_TRUE(MqttSettings::schema().parse(YAML::Load("host: broker\nsite: north\n"),
                                           vibfuse::config::Context{ok, "s"}));
}
