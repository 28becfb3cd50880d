// StreamQueue semantics: order, full ring drops the newest block (counted), pool exhaustion.
#include <gtest/gtest.h>

#include <set>

#include "vibfuse/acquisition/block.hpp"

namespace vibfuse::acquisition {
namespace {

SampleBlock* fill(StreamQueue& q, std::int64_t first, std::uint32_t count) {
  SampleBlock* b = q.acquire();
  if (b == nullptr) return nullptr;
  b->first_index = first;
  b->count = count;
  return b;
}

TEST(StreamQueue, DeliversInOrder) {
  StreamQueue q(8);
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(q.publish(fill(q, i * 10, 10)));
  EXPECT_EQ(q.fill(), 5U);
  for (int i = 0; i < 5; ++i) {
    SampleBlock* b = q.pop();
    ASSERT_NE(b, nullptr);
    EXPECT_EQ(b->first_index, i * 10);
    q.recycle(b);
  }
  EXPECT_EQ(q.pop(), nullptr);
  EXPECT_EQ(q.counters().published.load(), 5U);
  EXPECT_EQ(q.counters().dropped_full.load(), 0U);
}

TEST(StreamQueue, FullRingDropsNewestAndCounts) {
  StreamQueue q(4);
  EXPECT_EQ(q.capacity(), 4U);
  for (int i = 0; i < 4; ++i) ASSERT_TRUE(q.publish(fill(q, i, 7)));
  // Ring full: the fifth and sixth blocks are dropped, the producer is not blocked.
  SampleBlock* fifth = fill(q, 4, 7);
  ASSERT_NE(fifth, nullptr);
  EXPECT_FALSE(q.publish(fifth));
  SampleBlock* again = q.acquire();
  EXPECT_EQ(again, fifth) << "a dropped block is reused by the next acquire";
  again->first_index = 5;
  again->count = 3;
  EXPECT_FALSE(q.publish(again));
  EXPECT_EQ(q.counters().dropped_full.load(), 2U);
  EXPECT_EQ(q.counters().dropped_samples.load(), 10U);
  // The four older blocks arrive intact and in order.
  for (int i = 0; i < 4; ++i) {
    SampleBlock* b = q.pop();
    ASSERT_NE(b, nullptr);
    EXPECT_EQ(b->first_index, i);
    q.recycle(b);
  }
  EXPECT_EQ(q.pop(), nullptr);
}

TEST(StreamQueue, PoolExhaustionReturnsNullWithoutBlocking) {
  StreamQueue q(2);
  EXPECT_EQ(q.pool_size(), 4U);
  // The consumer holds every block it popped; the producer eventually finds no free block.
  std::vector<SampleBlock*> held;
  std::set<SampleBlock*> distinct;
  int acquired = 0;
  while (SampleBlock* b = q.acquire()) {
    ++acquired;
    distinct.insert(b);
    b->count = 1;
    if (q.publish(b)) {
      SampleBlock* p = q.pop();
      ASSERT_NE(p, nullptr);
      held.push_back(p);
    }
    ASSERT_LE(acquired, 10) << "pool must run out";
  }
  EXPECT_EQ(distinct.size(), 4U);
  EXPECT_EQ(held.size(), 4U);
  // Recycling one makes exactly one block available again.
  q.recycle(held.back());
  held.pop_back();
  SampleBlock* b = q.acquire();
  EXPECT_NE(b, nullptr);
  EXPECT_EQ(q.acquire(), nullptr);
}

TEST(StreamQueue, RejectsZeroCapacity) {
  EXPECT_THROW(StreamQueue q(0), std::invalid_argument);
}

}  // namespace
}  // namespace vibfuse::acquisition
