#pragma once
// Doorbell: lets the one consumer thread of many SPSC queues sleep until a producer has handed
// something over, instead of waking every few hundred microseconds to look. Carries no data (the
// queues do); it is an atomic counter plus a Linux futex wake, and a producer pays one atomic
// add and one load per ring, a system call only when the consumer actually sleeps.
//
// Why not a poll: on the 2-vCPU VM of bench/RESULTS.md every sleep_for wake-up costs about 20 us
// of CPU, so a 200 us poll is 0.07 core before any work is done (the daemon bench's fusion
// thread, issue 9).

#include <atomic>
#include <chrono>
#include <cstdint>

namespace vibfuse::acquisition {

/// Wake-up for one consumer thread. Thread-safety: ring() from any number of threads; seen() and
/// wait() from the one consumer thread only.
class Doorbell {
 public:
  /// Producer: after handing data over. Never blocks.
  void ring() noexcept;

  /// Consumer: the ring count, read before looking for work.
  [[nodiscard]] std::uint32_t seen() const noexcept { return seq_.load(std::memory_order_seq_cst); }

  /// Consumer: sleeps until a ring after `seen` was read, at most `timeout` (a signal or a
  /// spurious wake-up may end it earlier; callers loop anyway).
  void wait(std::uint32_t seen, std::chrono::nanoseconds timeout) noexcept;

 private:
  // The futex word is the counter itself.
  static_assert(sizeof(std::atomic<std::uint32_t>) == sizeof(std::uint32_t) &&
                std::atomic<std::uint32_t>::is_always_lock_free);

  alignas(64) std::atomic<std::uint32_t> seq_{0};
  std::atomic<std::uint32_t> sleeping_{0};
};

}  // namespace vibfuse::acquisition
