#pragma once
// Doorbell: lets the one consumer thread of many SPSC queues sleep until a producer has handed
// something over, instead of waking every few hundred microseconds to look, and tells it which
// queues rang. Carries no data (the queues do); it is an atomic counter plus a Linux futex wake,
// and a ready set of one bit per queue slot. A producer pays one atomic or, one atomic add and
// one load per ring, a system call only when the consumer actually sleeps.
//
// Why not a poll: on the 2-vCPU VM of bench/RESULTS.md every sleep_for wake-up costs about 20 us
// of CPU, so a 200 us poll is 0.07 core before any work is done (the daemon bench's fusion
// thread, issue 9). Why the ready set: a 64-channel daemon has 128 queues, and looking into an
// empty one reads a cache line its producer owns (a miss); a wake-up for one source's 16
// blocks then cost 128 such looks (bench/RESULTS.md, "CPU, third pass").

#include <array>
#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>

namespace vibfuse::acquisition {

/// Wake-up for one consumer thread, with the set of queue slots that rang. Thread-safety: ring()
/// from any number of threads; seen(), wait() and take_ready() from the one consumer thread only.
class Doorbell {
 public:
  /// Slots of the ready set. A queue's slot is its stream index modulo this: two queues sharing
  /// a slot only make the consumer look into both, so the set is a hint that is never missing a
  /// ring, not an exact list.
  static constexpr std::size_t kSlots = 256;
  /// A snapshot of the ready set (consumer-side plain bits).
  struct ReadySet {
    std::array<std::uint64_t, kSlots / 64> words{};
    [[nodiscard]] bool test(std::size_t slot) const noexcept {
      return ((words[(slot % kSlots) / 64] >> (slot % 64)) & 1U) != 0;
    }
  };

  /// Producer: after handing data over. Never blocks.
  void ring() noexcept;
  /// Producer: after handing data over to the queue of `slot`: marks the slot ready, then rings.
  void ring(std::size_t slot) noexcept {
    // Release: the consumer that takes this bit sees the data handed over before it.
    ready_[(slot % kSlots) / 64].fetch_or(std::uint64_t{1} << (slot % 64),
                                          std::memory_order_release);
    ring();
  }

  /// Consumer: the slots rung since the previous take, and clears them. A slot rung after its
  /// bit was taken stays set for the next take, so a queue the consumer drains after taking
  /// never holds a block whose bit is lost.
  [[nodiscard]] ReadySet take_ready() noexcept {
    ReadySet r;
    for (std::size_t w = 0; w < r.words.size(); ++w) {
      // Plain load first: an idle word costs no write to a line the producers share.
      if (ready_[w].load(std::memory_order_relaxed) != 0) {
        r.words[w] = ready_[w].exchange(0, std::memory_order_acq_rel);
      }
    }
    return r;
  }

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
  alignas(64) std::array<std::atomic<std::uint64_t>, kSlots / 64> ready_{};
};

}  // namespace vibfuse::acquisition
