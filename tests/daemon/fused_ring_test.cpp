// A publisher ring that keeps block headers only (issue 14): the samples come back from the
// shared history the fusion thread wrote first, as its 16-bit block floating point values (within
// the bound of outputs/history.hpp); a block whose samples the history lost is dropped and counted
// like a full ring's, never handed out with made-up samples.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "vibfuse/daemon/engine.hpp"

namespace vibfuse::daemon {
namespace {

// A block of channel `ch` from sample `first`, with samples that float32 cannot hold exactly.
outputs::FusedBlock block(std::uint32_t ch, std::int64_t first, std::uint32_t n) {
  outputs::FusedBlock b;
  b.channel = ch;
  b.first_index = first;
  b.count = n;
  b.flags = outputs::kFusedDegraded;
  b.drift = 0.25;
  b.mono_time_ns = 1000 + first;
  b.pulse_count = 1;
  b.pulse_seq[0] = 7;
  for (std::uint32_t i = 0; i < n; ++i) {
    b.samples[i] = 9.81 + std::sin(0.01 * static_cast<double>(first + i)) / 3.0;
  }
  return b;
}

// What the fusion thread does for every block: the history first, then the ring.
void fuse(outputs::SampleHistory& h, FusedRing& ring, const outputs::FusedBlock& b) {
  h.write(b.channel, b.first_index, b.samples.data(), b.count);
  ring.push(b);
}

// The history's bound for these samples: |x| <= 9.81 + 1/3 in every BFP block (history.hpp).
constexpr double kRingBound = (9.81 + 1.0 / 3.0) / 32767.5;

TEST(FusedRing, AHeaderRingHandsOutTheHeaderAndTheHistorysSamples) {
  outputs::SampleHistory h(std::vector<std::size_t>{4096, 4096});
  FusedRing ring(8, &h);
  ASSERT_TRUE(ring.headers_only());
  std::vector<outputs::FusedBlock> sent;
  for (int k = 0; k < 3; ++k) {
    for (std::uint32_t ch = 0; ch < 2; ++ch) {
      sent.push_back(block(ch, k * 512, k == 2 ? 100 : 512));
      fuse(h, ring, sent.back());
    }
  }
  for (const auto& want : sent) {
    const outputs::FusedBlock* got = ring.next();
    ASSERT_NE(got, nullptr);
    EXPECT_EQ(got->channel, want.channel);
    EXPECT_EQ(got->first_index, want.first_index);
    EXPECT_EQ(got->count, want.count);
    EXPECT_EQ(got->flags, want.flags);
    EXPECT_EQ(got->drift, want.drift);
    EXPECT_EQ(got->mono_time_ns, want.mono_time_ns);
    EXPECT_EQ(got->pulse_seq[0], 7U);
    for (std::uint32_t i = 0; i < want.count; ++i) {
      const auto f32 = static_cast<double>(static_cast<float>(want.samples[i]));
      ASSERT_LE(std::abs(got->samples[i] - f32), kRingBound)
          << "channel " << want.channel << " index " << want.first_index + i;
      // The same sample read straight from the history: the ring adds nothing.
      float direct = 0;
      ASSERT_TRUE(h.read(want.channel, want.first_index + i, 1, &direct));
      ASSERT_EQ(got->samples[i], static_cast<double>(direct));
    }
  }
  EXPECT_EQ(ring.next(), nullptr);
  EXPECT_EQ(ring.pushed(), 6U);
  EXPECT_EQ(ring.dropped(), 0U);
  EXPECT_EQ(h.lost_reads(), 0U);
}

TEST(FusedRing, ABlockTheHistoryNoLongerHoldsIsDroppedAndCounted) {
  outputs::SampleHistory h(std::vector<std::size_t>{1024});
  FusedRing ring(8, &h);
  // Three blocks of 512 into a 1024-sample history: the first is overwritten before it is read.
  for (int k = 0; k < 3; ++k) fuse(h, ring, block(0, k * 512, 512));
  const outputs::FusedBlock* got = ring.next();
  ASSERT_NE(got, nullptr);
  EXPECT_EQ(got->first_index, 512);  // the second: the first was skipped
  EXPECT_EQ(ring.dropped(), 1U);
  EXPECT_EQ(h.lost_reads(), 1U);
  got = ring.next();
  ASSERT_NE(got, nullptr);
  EXPECT_EQ(got->first_index, 1024);
  EXPECT_EQ(ring.next(), nullptr);
}

TEST(FusedRing, WithoutAHistoryTheRingKeepsWholeBlocks) {
  FusedRing ring(4);
  EXPECT_FALSE(ring.headers_only());
  const auto b = block(0, 0, 512);
  ring.push(b);
  const outputs::FusedBlock* got = ring.next();
  ASSERT_NE(got, nullptr);
  for (std::uint32_t i = 0; i < b.count; ++i) ASSERT_EQ(got->samples[i], b.samples[i]);  // double
}

// vibfuse_publisher_queue_fill_ratio is this ratio: 0 empty, 1 when the next push is dropped.
void expect_fill_ratio_from_zero_to_one(outputs::SampleHistory& h, FusedRing& ring) {
  EXPECT_EQ(ring.fill_ratio(), 0.0);
  std::int64_t first = 0;
  for (int i = 0; i < 2; ++i, first += 64) fuse(h, ring, block(0, first, 64));
  EXPECT_DOUBLE_EQ(ring.fill_ratio(), 0.5);
  for (int i = 0; i < 2; ++i, first += 64) fuse(h, ring, block(0, first, 64));
  EXPECT_DOUBLE_EQ(ring.fill_ratio(), 1.0);
  EXPECT_EQ(ring.dropped(), 0U);
  fuse(h, ring, block(0, first, 64));
  EXPECT_EQ(ring.dropped(), 1U);  // full at a ratio of 1
  EXPECT_DOUBLE_EQ(ring.fill_ratio(), 1.0);
}

TEST(FusedRing, FillRatioGoesFromZeroToOneAsTheRingFills) {
  outputs::SampleHistory h({4096});
  FusedRing whole(4);
  expect_fill_ratio_from_zero_to_one(h, whole);
  FusedRing headers(4, &h);
  expect_fill_ratio_from_zero_to_one(h, headers);
}

}  // namespace
}  // namespace vibfuse::daemon
