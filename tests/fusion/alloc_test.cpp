// Zero heap allocations per sample: the global operator new is replaced by a counting one, and
// the fused chain runs over many blocks after warm-up.

#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <new>
#include <vector>

#include <gtest/gtest.h>

#include "vibfuse/fusion/channel.hpp"
#include "vibfuse/fusion/channel_input.hpp"
#include "vibfuse/fusion/quartz_aided.hpp"

// GCC sees the replacement delete free() what the replacement new malloc()ed through inlined
// std::allocator and cannot tell they pair up; they do.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif

namespace {
std::atomic<std::size_t> g_allocations{0};
}

void* operator new(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) {
  return operator new(n);
}
void* operator new(std::size_t n, std::align_val_t a) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  const auto al = static_cast<std::size_t>(a);
  if (void* p = std::aligned_alloc(al, (n + al - 1) / al * al)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n, std::align_val_t a) {
  return operator new(n, a);
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete[](void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::size_t) noexcept {
  std::free(p);
}
void operator delete(void* p, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept {
  std::free(p);
}

namespace vibfuse::fusion {
namespace {

std::size_t allocations_while_running(const ChannelParams& p) {
  Channel c(p);
  const auto r = static_cast<std::size_t>(p.ratio);
  std::vector<double> x2(r * 8), out(r * 8);
  auto run = [&](std::int64_t first_block, int blocks) {
    for (int b = 0; b < blocks; ++b) {
      const std::int64_t k1 = (first_block + b) * 8;
      for (std::size_t i = 0; i < x2.size(); ++i) x2[i] = 0.001 * static_cast<double>(i % 97);
      x2[5] = (b % 7 == 0) ? std::numeric_limits<double>::quiet_NaN() : x2[5];
      for (int j = 0; j < 8; ++j) c.update_low(k1 + j, 0.0, 0.01 * static_cast<double>(k1 + j));
      c.update_low(k1, std::numeric_limits<double>::infinity(), 0.0);  // rejected path too
      c.process(k1 * p.ratio, x2, out);
      (void)c.stats();
    }
  };
  run(0, 10);  // warm-up
  const std::size_t before = g_allocations.load();
  run(10, 300);
  return g_allocations.load() - before;
}

/// The same channel behind its input side, as the daemon runs it: every path of the input side
/// (early, late and too-late low samples, pending overflow, gaps in both streams, overlap, a
/// sample-clock restart, degraded mode) is taken after the warm-up.
std::size_t allocations_through_input(const ChannelParams& p) {
  Channel c(p);
  ChannelInput in(c, p.ratio, 4 * static_cast<std::size_t>(p.ratio), 8, 3 * p.ratio);
  const auto r = static_cast<std::int64_t>(p.ratio);
  std::vector<double> x2(static_cast<std::size_t>(r) * 4), x1(4), out(x2.size());
  std::int64_t hi = 0, lo = 0;  // next stream indices
  auto high = [&](bool restart = false) {
    for (std::size_t i = 0; i < x2.size(); ++i) x2[i] = 0.001 * static_cast<double>(i % 97);
    (void)in.push_high(hi, x2, restart, out, c);
    hi += static_cast<std::int64_t>(x2.size());
  };
  auto low = [&](std::size_t n, bool restart = false) {
    for (std::size_t i = 0; i < n; ++i) x1[i] = 0.01 * static_cast<double>(lo + 1);
    in.push_low(lo, std::span<const double>(x1.data(), n), restart, c);
    lo += static_cast<std::int64_t>(n);
  };
  auto run = [&](int rounds) {
    for (int b = 0; b < rounds; ++b) {
      low(4);  // early: waits for its partners
      high();
      high();
      low(4);   // late: partners in the history
      hi += r;  // a high-rate gap
      lo += 1;  // and a low-rate one
      high();
      lo = hi / r;
      hi -= r;  // overlap: the first r samples again
      high();
      for (int j = 0; j < 3; ++j) low(4);  // pending overflow (capacity 8)
      for (int j = 0; j < 6; ++j) high();  // quartz falls behind: degraded
      if (b % 5 == 4) {                    // a source restart: both clocks back to 0
        hi = 0;
        lo = 0;
        high(true);
        low(4, true);
      }
      (void)c.stats();
      (void)in.counters();
    }
  };
  run(10);  // warm-up
  const std::size_t before = g_allocations.load();
  run(200);
  const std::size_t n = g_allocations.load() - before;
  // The input side really took those paths.
  const InputCounters& k = in.counters();
  EXPECT_GT(k.high_gaps, 0U);
  EXPECT_GT(k.low_gaps, 0U);
  EXPECT_GT(k.overlap_samples, 0U);
  EXPECT_GT(k.epochs, 0U);
  EXPECT_GT(k.degraded_events, 0U);
  if (!c.pairs_by_index()) {
    EXPECT_GT(k.paired_late, 0U);
    EXPECT_GT(k.pending_overflow, 0U);
  }
  return n;
}

TEST(Allocation, NoneAfterConstructionForEveryMethod) {
  // The counter works: a vector allocates.
  const std::size_t before = g_allocations.load();
  {
    std::vector<double> v(10);
    v[0] = 1;
  }
  ASSERT_GT(g_allocations.load(), before);

  for (auto dm : {DriftMethod::faithful, DriftMethod::local_poly, DriftMethod::complementary,
                  DriftMethod::none}) {
    for (auto nm : {DenoiseMethod::faithful_window, DenoiseMethod::steady_state,
                    DenoiseMethod::full_covariance, DenoiseMethod::none}) {
      for (int order : {1, 4, 8}) {
        ChannelParams p;
        p.method = FusionMethod::two_stage;
        p.ratio = 16;
        p.fs2_hz = 3200.0;
        p.drift.method = dm;
        p.drift.order_q = order > 5 ? 5 : order;
        p.drift.anchor_period_s = 0.5;  // re-anchor often
        p.denoise.method = nm;
        p.denoise.order_p = order;
        EXPECT_EQ(allocations_while_running(p), 0u)
            << "drift " << static_cast<int>(dm) << " denoise " << static_cast<int>(nm) << " order "
            << order;
        EXPECT_EQ(allocations_through_input(p), 0u)
            << "through the input side: drift " << static_cast<int>(dm) << " denoise "
            << static_cast<int>(nm) << " order " << order;
      }
    }
  }
}

TEST(Allocation, NoneThroughTheInputSideWithThePointObservation) {
  // The point observation is the one whose partners the input side meets itself (history,
  // pending ring, split blocks); the window observation and joint pair by index.
  for (auto dm : {DriftMethod::faithful, DriftMethod::local_poly}) {
    ChannelParams p;
    p.method = FusionMethod::two_stage;
    p.ratio = 16;
    p.fs2_hz = 3200.0;
    p.drift.method = dm;
    p.drift.observation = DriftObservation::point;
    p.drift.anchor_period_s = 0.5;
    ASSERT_FALSE(Channel(p).pairs_by_index());
    EXPECT_EQ(allocations_through_input(p), 0u) << "drift " << static_cast<int>(dm);
  }
}

TEST(Allocation, NoneAfterConstructionForTheJointMethod) {
  // Causal and lagged, flat quartz (window observation) and modelled roll-off (point).
  for (double corner_hz : {0.0, 50.0}) {
    for (double lag_s : {0.0, 0.02}) {
      for (int q : {1, 4}) {
        ChannelParams p;
        p.ratio = 16;
        p.fs2_hz = 3200.0;
        p.lag_s = lag_s;
        p.drift.order_q = q;
        p.drift.anchor_period_s = 0.5;
        p.drift.quartz_corner_hz = corner_hz;
        p.denoise.signal_bandwidth_hz = 400.0;
        EXPECT_EQ(allocations_while_running(p), 0u)
            << "corner " << corner_hz << " lag " << lag_s << " q " << q;
        EXPECT_EQ(allocations_through_input(p), 0u)
            << "through the input side: corner " << corner_hz << " lag " << lag_s << " q " << q;
      }
    }
  }
}

TEST(Allocation, NoneWhenTheBandLimitedDenoiserRetunes) {
  // noise: auto recomputes the periodic gains (and the smoother's tables) at a window boundary
  // on the fusion thread: in the storage made at construction.
  for (const std::int64_t lag : {std::int64_t{0}, std::int64_t{64}}) {
    ChannelParams p;
    p.ratio = 16;
    p.fs2_hz = 3200.0;
    p.denoise.signal_bandwidth_hz = 400.0;
    const auto d = detail::make_quartz_aided(p, 1e-4, lag, lag > 0 ? 256 : 0);
    const auto k_before = d->piezo_gain(3);
    const std::size_t before = g_allocations.load();
    const bool doubled = d->retune(4.0 * p.denoise.measurement_var, 1e-4);
    const bool back = d->retune(p.denoise.measurement_var, 2e-4);
    const std::size_t used = g_allocations.load() - before;
    EXPECT_TRUE(doubled && back) << lag;
    EXPECT_EQ(used, 0u) << "lag " << lag;
    // The gains moved (a quartz twice as noisy: the piezo's gain grows).
    EXPECT_GT((d->piezo_gain(3) - k_before).norm(), 1e-6 * k_before.norm()) << lag;
  }
}

}  // namespace
}  // namespace vibfuse::fusion
