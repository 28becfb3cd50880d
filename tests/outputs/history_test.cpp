// The shared sample history: index-addressed reads, runs broken by gaps, readers that fall behind
// fail and are counted, and readers racing the writer (old windows from the encoded ring, the
// newest samples across the float32 tail) never get torn samples. The encoding's error bound is
// tested in history_bfp_test.cpp.
#include "vibfuse/outputs/history.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

namespace {

using vibfuse::outputs::SampleHistory;

// Sample i of the test signal: multiples of 0.5 below 2^13 in magnitude, exact in float32 and in
// the 16-bit block floating point (a block's step is at most 2^-1 then), so reads compare exactly;
// the prime period keeps a stale slot from ever holding the right value by chance.
double value(std::int64_t i) {
  return static_cast<double>(i % 16'381) * 0.5 - 3000.0;
}

void write_block(SampleHistory& h, std::uint32_t ch, std::int64_t first, std::size_t n) {
  std::vector<double> x(n);
  for (std::size_t i = 0; i < n; ++i) x[i] = value(first + static_cast<std::int64_t>(i));
  h.write(ch, first, x.data(), n);
}

TEST(SampleHistory, ReadsTheNewestCapacitySamplesByIndex) {
  SampleHistory h({1000, 10});
  EXPECT_EQ(h.capacity(0), 1000U);
  for (std::int64_t first = 500; first < 500 + 7 * 300; first += 300) write_block(h, 0, first, 300);
  EXPECT_EQ(h.end(0), 500 + 7 * 300);
  EXPECT_EQ(h.begin(0), h.end(0) - 1000);
  std::vector<float> out(1000);
  ASSERT_TRUE(h.read(0, h.begin(0), 1000, out.data()));
  for (std::size_t i = 0; i < out.size(); ++i) {
    EXPECT_EQ(out[i], static_cast<float>(value(h.begin(0) + static_cast<std::int64_t>(i))));
  }
  EXPECT_EQ(h.lost_reads(), 0U);
  // One sample too old, one not written yet, an unknown channel: each a counted failure.
  EXPECT_FALSE(h.read(0, h.begin(0) - 1, 10, out.data()));
  EXPECT_FALSE(h.read(0, h.end(0) - 5, 10, out.data()));
  EXPECT_FALSE(h.read(7, 0, 1, out.data()));
  EXPECT_EQ(h.lost_reads(), 3U);
  // The other channel saw nothing.
  EXPECT_EQ(h.begin(1), h.end(1));
  EXPECT_FALSE(h.read(1, 0, 1, out.data()));
}

TEST(SampleHistory, AGapOrARestartStartsANewRun) {
  SampleHistory h({1000});
  write_block(h, 0, 0, 400);
  write_block(h, 0, 600, 100);  // 200 samples missing
  EXPECT_EQ(h.begin(0), 600);
  EXPECT_EQ(h.end(0), 700);
  std::vector<float> out(100);
  EXPECT_FALSE(h.read(0, 350, 100, out.data()));  // spans the gap
  ASSERT_TRUE(h.read(0, 600, 100, out.data()));
  EXPECT_EQ(out[99], static_cast<float>(value(699)));
  write_block(h, 0, 50, 20);  // an earlier index (a restarted stream)
  EXPECT_EQ(h.begin(0), 50);
  EXPECT_EQ(h.end(0), 70);
  EXPECT_FALSE(h.read(0, 600, 10, out.data()));
  ASSERT_TRUE(h.read(0, 50, 20, out.data()));
  EXPECT_EQ(out[0], static_cast<float>(value(50)));
}

TEST(SampleHistory, ABlockLongerThanTheRingKeepsItsNewestSamples) {
  SampleHistory h({64});
  write_block(h, 0, 1000, 100);
  EXPECT_EQ(h.begin(0), 1036);
  std::vector<float> out(64);
  ASSERT_TRUE(h.read(0, 1036, 64, out.data()));
  EXPECT_EQ(out[0], static_cast<float>(value(1036)));
  EXPECT_EQ(out[63], static_cast<float>(value(1099)));
}

// Readers copying windows almost as long as the ring, and the newest samples (across the tail and
// the encoded ring), while the writer laps the ring: every read that succeeds holds exactly the
// samples of its indices, and the failures are counted. Blocks of 100 are not whole BFP blocks,
// so the boundary between the encoded ring and the tail moves within reads.
TEST(SampleHistory, ReadersRacingTheWriterNeverGetTornSamples) {
  constexpr std::size_t kCap = 4096;
  SampleHistory h({kCap});
  std::atomic<bool> done{false};
  std::thread writer([&] {
    std::int64_t first = 0;
    for (int b = 0; b < 40'000; ++b) {
      write_block(h, 0, first, 100);
      first += 100;
      if (b == 20'000) first += 1000;  // one gap on the way
    }
    done = true;
  });
  struct Tally {
    std::uint64_t ok = 0, failed = 0, bad = 0;
  };
  auto reader = [&](std::size_t window, Tally& t) {
    std::vector<float> out(window);
    while (!done.load() || t.ok == 0) {
      const std::int64_t from = h.end(0) - static_cast<std::int64_t>(window);
      if (from < h.begin(0)) {
        std::this_thread::yield();
        continue;
      }
      if (!h.read(0, from, window, out.data())) {
        ++t.failed;
        continue;
      }
      ++t.ok;
      for (std::size_t i = 0; i < window; ++i) {
        t.bad += out[i] != static_cast<float>(value(from + static_cast<std::int64_t>(i))) ? 1 : 0;
      }
    }
  };
  Tally old_windows, newest;
  std::thread newest_reader([&] { reader(150, newest); });
  reader(4000, old_windows);
  newest_reader.join();
  writer.join();
  EXPECT_GT(old_windows.ok, 0U);
  EXPECT_GT(newest.ok, 0U);
  EXPECT_EQ(old_windows.bad, 0U);
  EXPECT_EQ(newest.bad, 0U);
  EXPECT_EQ(h.lost_reads(), old_windows.failed + newest.failed);
}

}  // namespace
