// The history's 16-bit block floating point (outputs/history.hpp): every sample read back is
// within max(peak / 32767.5, 2^-142) of its float32 value, peak being the largest finite |x| of its
// 64-position block; zeros come back exactly, denormal blocks to the 2^-142 floor, non-finite
// samples as NaN without spoiling their block; the newest, incomplete block comes back as float32.
#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include "vibfuse/outputs/history.hpp"

namespace vibfuse::outputs {
// Sets the hook read() calls between its copy and its check (history.hpp).
struct SampleHistoryTestAccess {
  static void after_copy(SampleHistory& h, void (*f)(void*), void* ctx) {
    h.after_copy_ = f;
    h.after_copy_ctx_ = ctx;
  }
};
}  // namespace vibfuse::outputs

namespace {

using vibfuse::outputs::SampleHistory;
using vibfuse::outputs::SampleHistoryTestAccess;
constexpr std::size_t kB = SampleHistory::kBlock;

// The bound of history.hpp for a sample of a block whose largest finite |x| is `peak`.
double bfp_bound(float peak) {
  return std::max(static_cast<double>(peak) / 32767.5, std::ldexp(1.0, -142));
}

// |read back - float32 of the written value|.
double bfp_err(float got, double x) {
  return std::abs(static_cast<double>(got) - static_cast<double>(static_cast<float>(x)));
}

// Writes x (one run from index 0 into a fresh history, so ring positions are the indices) in
// chunks of uneven sizes, and reads all of it back, checking the read succeeds.
std::vector<float> bfp_round_trip(const std::vector<double>& x, std::uint64_t seed) {
  SampleHistory h({x.size()});
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<std::size_t> chunk(1, 300);
  for (std::size_t i = 0; i < x.size();) {
    const std::size_t m = std::min(chunk(rng), x.size() - i);
    h.write(0, static_cast<std::int64_t>(i), x.data() + i, m);
    i += m;
  }
  std::vector<float> out(x.size());
  EXPECT_TRUE(h.read(0, 0, x.size(), out.data()));
  return out;
}

// Largest finite |float(x)| of each whole block.
std::vector<float> block_peaks(const std::vector<double>& x) {
  std::vector<float> peak(x.size() / kB, 0.0F);
  for (std::size_t i = 0; i < peak.size() * kB; ++i) {
    const float a = std::abs(static_cast<float>(x[i]));
    if (std::isfinite(a)) peak[i / kB] = std::max(peak[i / kB], a);
  }
  return peak;
}

TEST(SampleHistoryBfp, TheErrorBoundHoldsForBlocksOfAnyScale) {
  // 2 000 blocks, each a random scale from 1e-30 to 1e30 (and some typical m/s^2 ones), noise or
  // a sine with a spike: the error relative to each block's own peak, not the signal's.
  constexpr std::size_t kBlocks = 2000;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> decade(-30.0, 30.0);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<double> x(kBlocks * kB + 40);  // + an incomplete block, in the tail
  for (std::size_t b = 0; b < kBlocks + 1; ++b) {
    const double scale = b % 3 == 0 ? 10.0 : std::pow(10.0, decade(rng));
    for (std::size_t k = 0; k < kB && b * kB + k < x.size(); ++k) {
      const double v = b % 2 == 0 ? noise(rng) : std::sin(0.3 * static_cast<double>(k));
      x[b * kB + k] = scale * (k == 17 ? 3.0 * v : v);
    }
  }
  // A block whose peak rounds up to 2^15 steps (32767.75 x 2^-14): it is clamped to 32767.
  for (std::size_t k = 0; k < kB; ++k) x[5 * kB + k] = 0.5 * std::sin(static_cast<double>(k));
  x[5 * kB] = 32767.75 / 16384.0;
  const auto out = bfp_round_trip(x, 1);
  const auto peak = block_peaks(x);
  double worst = 0;  // largest error / peak seen
  for (std::size_t i = 0; i < peak.size() * kB; ++i) {
    const double err = bfp_err(out[i], x[i]);
    ASSERT_LE(err, bfp_bound(peak[i / kB])) << "sample " << i << " peak " << peak[i / kB];
    worst = std::max(worst, err / static_cast<double>(peak[i / kB]));
  }
  // The samples really are 16-bit (the worst error is near the bound, not float32's 2^-24),
  // and the clamped peak is the worst case the bound allows for.
  EXPECT_GT(worst, std::ldexp(1.0, -16));
  EXPECT_NEAR(static_cast<double>(out[5 * kB]), 32767.0 / 16384.0, 1e-9);
  // The incomplete last block is in the float32 tail: exactly the float32 values.
  for (std::size_t i = peak.size() * kB; i < x.size(); ++i) {
    ASSERT_EQ(out[i], static_cast<float>(x[i])) << i;
  }
}

TEST(SampleHistoryBfp, ZerosComeBackExactly) {
  std::vector<double> x(4 * kB, 0.0);
  for (std::size_t k = 0; k < kB; ++k) x[kB + k] = k % 2 == 0 ? 0.0 : 9.81 * static_cast<double>(k);
  x[2 * kB + 3] = -0.0;
  const auto out = bfp_round_trip(x, 2);
  for (std::size_t i = 0; i < kB; ++i) EXPECT_EQ(std::bit_cast<std::uint32_t>(out[i]), 0U) << i;
  for (std::size_t k = 0; k < kB; k += 2) EXPECT_EQ(out[kB + k], 0.0F) << "in a loud block";
  EXPECT_EQ(out[2 * kB + 3], 0.0F);  // -0 reads as 0 (the sign of a zero is not kept)
}

TEST(SampleHistoryBfp, DenormalAndHugeBlocksAreBoundedToo) {
  const double tiny = static_cast<double>(std::numeric_limits<float>::denorm_min());  // 2^-149
  std::vector<double> x(4 * kB);
  for (std::size_t k = 0; k < kB; ++k) {
    x[k] = tiny * static_cast<double>(k * 1000);                     // denormals, up to ~9e-41
    x[kB + k] = tiny * static_cast<double>(k % 2);                   // below the 2^-142 floor
    x[2 * kB + k] = 3.0e38 * std::sin(static_cast<double>(k));       // near FLT_MAX
    x[3 * kB + k] = std::ldexp(1.0, -141) * static_cast<double>(k);  // the floor's steps
  }
  const auto out = bfp_round_trip(x, 3);
  const auto peak = block_peaks(x);
  for (std::size_t i = 0; i < x.size(); ++i) {
    ASSERT_TRUE(std::isfinite(out[i])) << i;
    ASSERT_LE(bfp_err(out[i], x[i]), bfp_bound(peak[i / kB])) << i;
  }
  for (std::size_t k = 0; k < kB; ++k) {
    EXPECT_EQ(out[kB + k], 0.0F) << "2^-149 is below half a step of 2^-141";
    EXPECT_EQ(out[3 * kB + k], static_cast<float>(x[3 * kB + k])) << "multiples of the step";
  }
}

TEST(SampleHistoryBfp, ANonFiniteSampleReadsAsNaNAndLeavesItsBlockAlone) {
  std::vector<double> x(2 * kB);
  for (std::size_t k = 0; k < x.size(); ++k) x[k] = 0.001 * static_cast<double>(k);
  x[3] = std::numeric_limits<double>::quiet_NaN();
  x[4] = std::numeric_limits<double>::infinity();
  x[5] = -std::numeric_limits<double>::infinity();
  x[kB + 7] = 1e300;  // beyond float32: inf
  const auto out = bfp_round_trip(x, 4);
  EXPECT_TRUE(std::isnan(out[3]));
  EXPECT_TRUE(std::isnan(out[4]));
  EXPECT_TRUE(std::isnan(out[5]));
  EXPECT_TRUE(std::isnan(out[kB + 7]));
  // The others keep the precision of their finite peak (0.063 and 0.127 m/s^2), not of inf.
  const auto peak = block_peaks(x);
  EXPECT_FLOAT_EQ(peak[0], 0.063F);
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (i == 3 || i == 4 || i == 5 || i == kB + 7) continue;
    ASSERT_LE(bfp_err(out[i], x[i]), bfp_bound(peak[i / kB])) << i;
  }
}

// The history as the readers see it across the boundary between the encoded blocks and the
// float32 tail, and across a run that starts inside a block (a gap): blocks are ring positions,
// so the new run's first samples share a block (and its exponent) with the old run's last.
TEST(SampleHistoryBfp, ReadsAcrossTheTailAndAcrossRunsInsideABlock) {
  SampleHistory h({1000});
  // Not exact in BFP: 1/3 steps; sample index i has value 1 + i / 3.
  auto val = [](std::int64_t i) { return 1.0 + static_cast<double>(i) / 3.0; };
  std::vector<double> x(1000);
  for (std::size_t i = 0; i < 700; ++i) x[i] = val(static_cast<std::int64_t>(i));
  h.write(0, 0, x.data(), 700);  // positions [0, 700): 640 encoded, 60 in the tail
  std::vector<float> out(200);
  ASSERT_TRUE(h.read(0, 550, 150, out.data()));
  for (std::size_t k = 0; k < 150; ++k) {
    const auto i = static_cast<std::int64_t>(550 + k);
    if (i >= 640) {
      EXPECT_EQ(out[k], static_cast<float>(val(i))) << i << " is in the tail";
    } else {
      EXPECT_LE(bfp_err(out[k], val(i)), bfp_bound(static_cast<float>(val(639)))) << i;
    }
  }
  // A gap: the new run starts at index 5000, ring position 700, inside block [640, 704).
  for (std::size_t i = 0; i < 100; ++i) x[i] = val(5000 + static_cast<std::int64_t>(i));
  h.write(0, 5000, x.data(), 100);  // positions [700, 800)
  EXPECT_EQ(h.begin(0), 5000);
  EXPECT_FALSE(h.read(0, 690, 20, out.data()));  // the old run is gone
  ASSERT_TRUE(h.read(0, 5000, 100, out.data()));
  for (std::size_t k = 0; k < 100; ++k) {
    const auto i = static_cast<std::int64_t>(5000 + k);
    // Block [640, 704) holds old samples ~230 and new ones ~1668: bounded by the larger peak.
    const float block_peak = static_cast<float>(val(k < 4 ? 5003 : (k < 68 ? 5067 : i)));
    EXPECT_LE(bfp_err(out[k], val(i)), bfp_bound(block_peak)) << i;
  }
}

// The writer overwrites what a read copied, between its copy and its check (the hook stands in
// for a reader preempted mid-copy). Positions [0, 700) written: [0, 640) encoded, [640, 700) in
// the tail; the read of [600, 700) copies 40 encoded samples and 60 from the tail.
struct OverwriteDuringRead {
  SampleHistory* h = nullptr;
  std::size_t samples = 0;  // written by the hook, at its first call only
  int calls = 0;
  static void run(void* self) {
    auto* o = static_cast<OverwriteDuringRead*>(self);
    if (o->calls++ > 0) return;
    std::vector<double> more(o->samples);
    for (std::size_t k = 0; k < more.size(); ++k) more[k] = -5.0 - static_cast<double>(k);
    o->h->write(0, 700, more.data(), more.size());
  }
};

double overwrite_value(std::int64_t i) {
  return 100.0 + static_cast<double>(i) / 7.0;
}

TEST(SampleHistoryBfp, ATailReadOverwrittenByTheNextBlockRetriesFromTheEncodedRing) {
  SampleHistory h({1000});
  std::vector<double> x(700);
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = overwrite_value(static_cast<std::int64_t>(i));
  h.write(0, 0, x.data(), x.size());
  // 100 more samples: block [640, 704) is encoded and the tail now holds [704, 800).
  OverwriteDuringRead o{&h, 100};
  SampleHistoryTestAccess::after_copy(h, &OverwriteDuringRead::run, &o);
  std::vector<float> out(100);
  ASSERT_TRUE(h.read(0, 600, 100, out.data()));
  EXPECT_EQ(o.calls, 2);  // the copy, and the one retry
  EXPECT_EQ(h.lost_reads(), 0U);
  for (std::size_t k = 0; k < out.size(); ++k) {
    const std::int64_t i = 600 + static_cast<std::int64_t>(k);
    // Every sample from the encoded ring now, to its block's bound (not bit-exact: the tail's
    // float32 values are gone); block [640, 704) also holds the new samples 700-703 (-5 to -8).
    const float peak = static_cast<float>(overwrite_value(i < 640 ? 639 : 699));
    EXPECT_LE(bfp_err(out[k], overwrite_value(i)), bfp_bound(peak)) << i;
  }
}

TEST(SampleHistoryBfp, AReadWhoseEncodedSamplesWereOverwrittenFailsAndIsCounted) {
  SampleHistory h({1000});
  std::vector<double> x(700);
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = overwrite_value(static_cast<std::int64_t>(i));
  h.write(0, 0, x.data(), x.size());
  OverwriteDuringRead o{&h, 1100};  // more than the ring: everything copied is gone
  SampleHistoryTestAccess::after_copy(h, &OverwriteDuringRead::run, &o);
  std::vector<float> out(100);
  EXPECT_FALSE(h.read(0, 600, 100, out.data()));
  EXPECT_EQ(o.calls, 1);  // no retry: the encoded ring's part is lost too
  EXPECT_EQ(h.lost_reads(), 1U);
}

}  // namespace
