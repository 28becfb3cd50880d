// daemon::ProcessLink (channels[].process_stream): the latest finite sample of a process stream,
// unknown before the first one and once it is older than 10 periods (at least 2 s).
#include <gtest/gtest.h>

#include <cmath>
#include <initializer_list>
#include <limits>

#include "vibfuse/daemon/process_link.hpp"

using vibfuse::daemon::ProcessLink;
namespace acq = vibfuse::acquisition;

namespace {
constexpr std::int64_t kSecond = 1'000'000'000;

void send(acq::StreamQueue& q, std::initializer_list<double> values) {
  acq::SampleBlock* b = q.acquire();
  ASSERT_NE(b, nullptr);
  b->count = 0;
  for (const double v : values) b->samples[b->count++] = v;
  ASSERT_TRUE(q.publish(b));
}
}  // namespace

TEST(ProcessLink, KeepsTheLatestFiniteValueAndGoesStale) {
  acq::StreamQueue q(8);
  ProcessLink link("load", 10.0, &q);  // 10 Hz: stale after max(2 s, 10 periods) = 2 s
  EXPECT_TRUE(std::isnan(link.value(0)));
  link.poll(0);
  EXPECT_TRUE(std::isnan(link.value(0)));  // nothing received yet

  send(q, {40.0, 55.0});
  send(q, {61.0, std::numeric_limits<double>::quiet_NaN()});  // a NaN read is no value
  link.poll(5 * kSecond);
  EXPECT_EQ(link.value(5 * kSecond), 61.0);
  EXPECT_EQ(q.fill(), 0U);                               // every block taken off the ring
  EXPECT_EQ(link.value(7 * kSecond), 61.0);              // exactly 2 s old: still known
  EXPECT_TRUE(std::isnan(link.value(7 * kSecond + 1)));  // older: unknown

  send(q, {80.0});
  link.poll(8 * kSecond);
  EXPECT_EQ(link.value(8 * kSecond + kSecond), 80.0);
}

TEST(ProcessLink, ASlowStreamIsStaleAfterTenPeriods) {
  acq::StreamQueue q(4);
  ProcessLink link("current", 0.5, &q);  // one sample every 2 s: stale after 20 s
  send(q, {12.5});
  link.poll(0);
  EXPECT_EQ(link.value(20 * kSecond), 12.5);
  EXPECT_TRUE(std::isnan(link.value(20 * kSecond + 1)));
}
