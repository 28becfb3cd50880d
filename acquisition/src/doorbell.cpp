// Doorbell (doorbell.hpp) on a Linux futex: the kernel sleeps only while the word still holds
// the count the consumer saw, so a ring between seen() and wait() is never lost.
#include "vibfuse/acquisition/doorbell.hpp"

#include <linux/futex.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <ctime>

namespace vibfuse::acquisition {

namespace {
std::uint32_t* word(std::atomic<std::uint32_t>& a) {
  return reinterpret_cast<std::uint32_t*>(&a);
}
}  // namespace

void Doorbell::ring() noexcept {
  seq_.fetch_add(1, std::memory_order_seq_cst);
  // seq_cst on both sides (Dekker): either the consumer sees the new count before it sleeps, or
  // this sees it sleeping. Only the first ringer of a burst pays the system call.
  if (sleeping_.load(std::memory_order_seq_cst) != 0 &&
      sleeping_.exchange(0, std::memory_order_seq_cst) != 0) {
    syscall(SYS_futex, word(seq_), FUTEX_WAKE_PRIVATE, 1, nullptr, nullptr, 0);
  }
}

void Doorbell::wait(std::uint32_t seen, std::chrono::nanoseconds timeout) noexcept {
  // Rung already (the usual case right after a pass that found work): no sleep, and no sleeping
  // flag that would make a producer ringing now pay a futex wake for nobody.
  if (seq_.load(std::memory_order_seq_cst) != seen) return;
  sleeping_.store(1, std::memory_order_seq_cst);
  if (seq_.load(std::memory_order_seq_cst) == seen) {
    const auto s = std::chrono::duration_cast<std::chrono::seconds>(timeout);
    timespec ts{};
    ts.tv_sec = static_cast<time_t>(s.count());
    ts.tv_nsec = static_cast<long>((timeout - s).count());
    syscall(SYS_futex, word(seq_), FUTEX_WAIT_PRIVATE, seen, &ts, nullptr, 0);
  }
  sleeping_.store(0, std::memory_order_relaxed);
}

}  // namespace vibfuse::acquisition
