// Producer and consumer threads through StreamWriter + StreamQueue, millions of samples, a
// consumer that stalls and hoards blocks now and then: every index must be either received
// exactly once, in order, or counted as dropped; every hole must be flagged. Also run under
// ThreadSanitizer (tools/ci-tsan.sh).
#include <gtest/gtest.h>

#include <atomic>
#include <random>
#include <thread>

#include "vibfuse/acquisition/source.hpp"

namespace vibfuse::acquisition {
namespace {

struct Tally {
  std::uint64_t received = 0;
  std::uint64_t blocks = 0;
  std::uint64_t gaps_flagged = 0;
  std::uint64_t holes = 0;
  bool ordered = true;
  bool values_match = true;
  bool holes_flagged = true;
};

// must_drop: the ring is small enough that the producer's overruns are certain to drop blocks, so
// the drop path itself is asserted to have run (else the test would pass without exercising it).
void run_stress(std::size_t ring_blocks, std::uint64_t total_samples, unsigned seed,
                bool must_drop) {
  StreamQueue q(ring_blocks);
  // Calibration x -> 2x - 1 so that values are checked through calibration too.
  StreamWriter w(0, StreamBinding{"p", 25600.0, Calibration{0.5, 0.5, 1.0, 1.0}}, q);
  std::atomic<bool> done{false};
  Tally t;

  std::thread consumer([&] {
    std::mt19937 rng(seed + 1);
    std::vector<SampleBlock*> hoard;
    std::int64_t expect_next = 0;
    auto consume = [&](SampleBlock* b) {
      ++t.blocks;
      if (b->first_index < expect_next) t.ordered = false;  // duplicate or reordered
      if (b->first_index > expect_next) {
        ++t.holes;
        if (!(b->flags & kBlockGapBefore)) t.holes_flagged = false;
      }
      if (b->flags & kBlockGapBefore) ++t.gaps_flagged;
      for (std::uint32_t i = 0; i < b->count; ++i) {
        const double expect = 2.0 * static_cast<double>(b->first_index + i) - 1.0;
        if (b->samples[i] != expect) t.values_match = false;
      }
      t.received += b->count;
      expect_next = b->first_index + b->count;
    };
    while (true) {
      const bool finished = done.load(std::memory_order_acquire);
      SampleBlock* b = q.pop();
      if (b == nullptr) {
        if (finished) break;
        std::this_thread::yield();
        continue;
      }
      consume(b);
      const auto dice = rng() % 1000;
      if (dice < 3) {
        std::this_thread::sleep_for(std::chrono::microseconds(300));  // stall: ring fills
      }
      if (dice < 20 && hoard.size() < 3) {
        hoard.push_back(b);  // hold blocks: the pool runs dry
      } else {
        q.recycle(b);
        if (dice > 900) {
          for (auto* h : hoard) q.recycle(h);
          hoard.clear();
        }
      }
    }
    for (auto* h : hoard) q.recycle(h);
  });

  std::mt19937 rng(seed);
  std::vector<double> raw(2048);
  std::uint64_t produced = 0;
  std::int64_t k = 0;
  while (produced < total_samples) {
    const auto n = std::min<std::uint64_t>(1 + rng() % raw.size(), total_samples - produced);
    for (std::uint64_t i = 0; i < n; ++i) raw[i] = static_cast<double>(k + static_cast<long>(i));
    // Mostly wait for room (so most samples get through), but sometimes overrun the consumer so
    // both drop paths are exercised.
    while (q.fill() + 1 >= q.capacity() && rng() % 16 != 0) std::this_thread::yield();
    w.write(k, std::span<const double>(raw.data(), n), 0);
    if (rng() % 8 == 0) w.flush();
    k += static_cast<std::int64_t>(n);
    produced += n;
  }
  w.flush();
  done.store(true, std::memory_order_release);
  consumer.join();

  const std::uint64_t dropped = q.counters().dropped_samples.load() + w.dropped_samples_no_block();
  EXPECT_EQ(t.received + dropped, total_samples) << "every index received or counted as dropped";
  EXPECT_TRUE(t.ordered) << "no duplicates, no reordering";
  EXPECT_TRUE(t.values_match) << "each sample holds its own index";
  EXPECT_TRUE(t.holes_flagged) << "every hole is flagged kBlockGapBefore";
  EXPECT_EQ(t.holes, t.gaps_flagged) << "no gap flag without a hole";
  EXPECT_EQ(q.counters().published.load(), t.blocks);
  if (must_drop) {
    EXPECT_GT(q.counters().dropped_full.load() + w.dropped_no_block(), 0U)
        << "a 2-block ring overrun drops whole blocks (ring full or no free block)";
    EXPECT_GT(dropped, 0U) << "and counts their samples";
    EXPECT_GT(t.holes, 0U) << "and each drop leaves a hole the consumer sees";
  }
  std::printf(
      "stress ring=%zu: %llu samples, %llu received, %llu dropped (ring full %llu blocks, "
      "no block %llu times), %llu holes\n",
      ring_blocks, static_cast<unsigned long long>(total_samples),
      static_cast<unsigned long long>(t.received), static_cast<unsigned long long>(dropped),
      static_cast<unsigned long long>(q.counters().dropped_full.load()),
      static_cast<unsigned long long>(w.dropped_no_block()),
      static_cast<unsigned long long>(t.holes));
}

std::uint64_t scaled(std::uint64_t n) {
  // ThreadSanitizer runs ~10x slower; tools/ci-tsan.sh sets this to keep CI fast.
  const char* env = std::getenv("VIBFUSE_STRESS_SCALE");
  const double s = env != nullptr ? std::atof(env) : 1.0;
  return static_cast<std::uint64_t>(static_cast<double>(n) * (s > 0 ? s : 1.0));
}

TEST(StreamStress, SmallRingLosesOnlyCountedBlocks) {
  run_stress(2, scaled(4'000'000), 7, /*must_drop=*/true);
}
TEST(StreamStress, DefaultRing) {
  run_stress(kDefaultQueueBlocks, scaled(8'000'000), 11, /*must_drop=*/false);
}

}  // namespace
}  // namespace vibfuse::acquisition
