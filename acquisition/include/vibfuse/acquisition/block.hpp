#pragma once
// Sample blocks and the per-stream lock-free transport between one source thread and the fusion
// thread. Blocks come from a pool preallocated at configuration; nothing allocates while running.

#include <boost/lockfree/spsc_queue.hpp>

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <vector>

#include "vibfuse/acquisition/doorbell.hpp"

// Declared in vibfuse/metrics/series.hpp; forward-declared so that this header stays usable by
// can_core, which includes it without linking vibfuse::acquisition.
namespace vibfuse::metrics {
class SeriesTable;
}

namespace vibfuse::acquisition {

/// Samples per block at most. 512 samples is 20 ms at 25.6 kHz: small enough for latency, big
/// enough that per-block overhead vanishes.
inline constexpr std::uint32_t kBlockCapacity = 512;

/// Flags on a block, set by the producer.
enum BlockFlag : std::uint32_t {
  kBlockGapBefore = 1U << 0,  ///< the source knows samples are missing before this block
  kBlockRestart = 1U << 1,    ///< first block after a (re)start of the source
  kBlockClipped = 1U << 2,    ///< at least one sample hit the sensor's range limit
};

/// A run of consecutive samples of one stream. Plain data; owned by a StreamQueue's pool.
struct SampleBlock {
  std::uint32_t stream = 0;       ///< stream id (index in the daemon's stream table)
  std::uint32_t count = 0;        ///< valid samples in `samples`
  std::uint32_t flags = 0;        ///< BlockFlag bits
  std::int64_t first_index = 0;   ///< index of samples[0] on the stream's sample clock
  std::int64_t mono_time_ns = 0;  ///< CLOCK_MONOTONIC when the first sample was acquired, ns
  /// Time between samples on the acquisition clock, ns; 0 = the stream's nominal period. Differs
  /// from it when a source runs faster than real time (a replay at speed 20).
  double period_ns = 0.0;
  std::array<double, kBlockCapacity> samples{};  ///< calibrated values, SI (m/s^2)
};

/// Counters of one StreamQueue; each is written by one thread and read by any (relaxed atomics).
struct QueueCounters {
  std::atomic<std::uint64_t> published{0};        ///< blocks handed to the consumer
  std::atomic<std::uint64_t> dropped_full{0};     ///< blocks dropped because the ring was full
  std::atomic<std::uint64_t> dropped_samples{0};  ///< samples in those blocks
};

/// Per-stream ring depth the daemon uses unless configured otherwise: 64 blocks of 512 samples are
/// 1.28 s at 25.6 kHz, enough to ride out a fusion-thread hiccup.
inline constexpr std::size_t kDefaultQueueBlocks = 64;

/// Single-producer single-consumer transport of SampleBlocks for one stream: a data ring
/// (producer -> consumer) and a free ring (consumer -> producer) over a fixed pool.
/// The data ring holds `capacity_blocks`; the pool holds two more (one being filled by the
/// producer, one being read by the consumer), so a slow consumer fills the ring and the newest
/// block is dropped (counted) rather than the producer ever waiting. The pool runs out only when
/// the consumer holds blocks without recycling them; acquire() then returns nullptr.
/// Thread-safety: exactly one producer thread calls acquire()/publish(), exactly one consumer
/// thread calls pop()/recycle(); counters and fill() may be read from any thread.
class StreamQueue {
 public:
  explicit StreamQueue(std::size_t capacity_blocks = kDefaultQueueBlocks);
  StreamQueue(const StreamQueue&) = delete;
  StreamQueue& operator=(const StreamQueue&) = delete;

  /// Producer: a free block, or nullptr when every block is in flight (the caller drops data).
  SampleBlock* acquire();
  /// Producer: hands a filled block over. Never blocks: when the ring is full the block is
  /// dropped (counted) and kept for the next acquire(). Returns false when dropped.
  bool publish(SampleBlock* block);
  /// The consumer's doorbell, rung with `slot` (the stream's index: Doorbell::ReadySet) after
  /// every published block (null: none; the consumer polls). Settable from any thread (a reload
  /// renumbers kept queues while their producers run); the bell must outlive the queue's
  /// producer.
  void set_doorbell(Doorbell* bell, std::size_t slot) {
    slot_.store(slot, std::memory_order_relaxed);
    bell_.store(bell, std::memory_order_release);
  }
  /// The ready-set slot given with the doorbell.
  [[nodiscard]] std::size_t doorbell_slot() const { return slot_.load(std::memory_order_relaxed); }

  /// Consumer: next block in order, or nullptr when none is waiting.
  SampleBlock* pop();
  /// Consumer: returns a block to the pool once its samples are consumed.
  void recycle(SampleBlock* block);

  /// Blocks waiting for the consumer (approximate when read off the producer/consumer threads).
  [[nodiscard]] std::size_t fill() const;
  /// Blocks the data ring holds.
  [[nodiscard]] std::size_t capacity() const { return ring_capacity_; }
  /// Blocks in the pool (capacity() + 2).
  [[nodiscard]] std::size_t pool_size() const { return pool_.size(); }
  [[nodiscard]] const QueueCounters& counters() const { return counters_; }

 private:
  std::size_t ring_capacity_;
  std::vector<SampleBlock> pool_;
  boost::lockfree::spsc_queue<SampleBlock*> data_;
  boost::lockfree::spsc_queue<SampleBlock*> free_;
  SampleBlock* spare_ = nullptr;  // producer-only: a block whose publish failed
  std::atomic<Doorbell*> bell_{nullptr};
  std::atomic<std::size_t> slot_{0};
  QueueCounters counters_;
};

/// Series a stream queue declares (docs/metrics.md, "Streams"): its fill ratio and what it
/// dropped; the exporter binding adds the label `stream`. `q` must outlive the table's binding.
inline constexpr std::size_t kStreamQueueSeries = 3;
void declare_series(metrics::SeriesTable& t, const StreamQueue& q);

}  // namespace vibfuse::acquisition
