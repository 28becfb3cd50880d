// Doorbell: a consumer sleeping on it wakes for every block a producer publishes (no lost
// wake-up, whatever the interleaving), a ring before the wait is not missed, and the ready set
// holds every slot that rang until the consumer takes it. Each wait's
// timeout is far longer than the whole test may take, so a lost wake-up fails the test instead
// of slowing it down. In the TSan-run binary (acquisition_stress).
#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "vibfuse/acquisition/block.hpp"

namespace vibfuse::acquisition {
namespace {

using namespace std::chrono_literals;
constexpr auto kNever = 30s;  // a wait that reaches this is a lost wake-up

TEST(Doorbell, ARingBeforeTheWaitIsNotLost) {
  Doorbell bell;
  const std::uint32_t seen = bell.seen();
  bell.ring();
  const auto t0 = std::chrono::steady_clock::now();
  bell.wait(seen, kNever);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 10s);
  EXPECT_NE(bell.seen(), seen);
}

TEST(Doorbell, ATimeoutEndsAWaitWithoutARing) {
  Doorbell bell;
  const auto t0 = std::chrono::steady_clock::now();
  bell.wait(bell.seen(), 20ms);
  EXPECT_GE(std::chrono::steady_clock::now() - t0, 15ms);
}

TEST(Doorbell, TheConsumerWakesForEveryPublishedBlock) {
  StreamQueue q(8);
  Doorbell bell;
  q.set_doorbell(&bell, 0);
  constexpr int kBlocks = 300;
  std::thread producer([&] {
    for (int i = 0; i < kBlocks; ++i) {
      SampleBlock* b = q.acquire();
      while (b == nullptr) {  // the consumer holds the pool for a moment
        std::this_thread::yield();
        b = q.acquire();
      }
      b->first_index = i;
      b->count = 1;
      while (q.fill() >= q.capacity()) std::this_thread::yield();  // never drop: count them all
      ASSERT_TRUE(q.publish(b));
      // Every few blocks let the consumer fall asleep, so both orders of ring and sleep occur.
      if (i % 3 == 0) std::this_thread::sleep_for(100us);
    }
  });
  const auto t0 = std::chrono::steady_clock::now();
  int received = 0;
  while (received < kBlocks && std::chrono::steady_clock::now() - t0 < 20s) {
    const std::uint32_t seen = bell.seen();
    bool any = false;
    while (SampleBlock* b = q.pop()) {
      EXPECT_EQ(b->first_index, received);
      ++received;
      q.recycle(b);
      any = true;
    }
    if (!any) bell.wait(seen, kNever);
  }
  producer.join();
  EXPECT_EQ(received, kBlocks);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 20s);
}

TEST(Doorbell, TheReadySetHoldsEverySlotRungUntilTaken) {
  Doorbell bell;
  bell.ring(3);
  bell.ring(200);
  bell.ring(3 + Doorbell::kSlots);  // wraps onto slot 3: a hint, never lost
  const auto a = bell.take_ready();
  EXPECT_TRUE(a.test(3));
  EXPECT_TRUE(a.test(200));
  EXPECT_FALSE(a.test(4));
  EXPECT_FALSE(a.test(199));
  const auto b = bell.take_ready();
  EXPECT_FALSE(b.test(3)) << "taking clears the set";
  EXPECT_FALSE(b.test(200));
  bell.ring(64);
  EXPECT_TRUE(bell.take_ready().test(64));
}

}  // namespace
}  // namespace vibfuse::acquisition
