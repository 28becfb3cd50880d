// StreamQueue: fixed pool, data ring and free ring (boost::lockfree::spsc_queue, wait-free).
#include <algorithm>
#include <stdexcept>

#include "vibfuse/acquisition/block.hpp"
#include "vibfuse/metrics/series.hpp"

namespace vibfuse::acquisition {

namespace {
constexpr std::size_t kExtraBlocks = 2;  // one being filled by the producer, one being read
}

StreamQueue::StreamQueue(std::size_t capacity_blocks)
    : ring_capacity_(capacity_blocks),
      pool_(capacity_blocks + kExtraBlocks),
      data_(capacity_blocks),
      free_(capacity_blocks + kExtraBlocks) {
  if (capacity_blocks == 0) throw std::invalid_argument("StreamQueue: capacity must be >= 1");
  for (auto& b : pool_) free_.push(&b);
}

SampleBlock* StreamQueue::acquire() {
  if (spare_ != nullptr) {
    SampleBlock* b = spare_;
    spare_ = nullptr;
    return b;
  }
  SampleBlock* b = nullptr;
  return free_.pop(b) ? b : nullptr;
}

bool StreamQueue::publish(SampleBlock* block) {
  if (data_.push(block)) {
    counters_.published.store(counters_.published.load(std::memory_order_relaxed) + 1,
                              std::memory_order_relaxed);
    if (Doorbell* bell = bell_.load(std::memory_order_acquire))
      bell->ring(slot_.load(std::memory_order_relaxed));
    return true;
  }
  // Ring full: drop the newest (this one) and keep it for reuse, so the producer never waits and
  // the blocks already queued (older, in order) reach the consumer intact.
  counters_.dropped_full.store(counters_.dropped_full.load(std::memory_order_relaxed) + 1,
                               std::memory_order_relaxed);
  counters_.dropped_samples.store(
      counters_.dropped_samples.load(std::memory_order_relaxed) + block->count,
      std::memory_order_relaxed);
  spare_ = block;
  return false;
}

SampleBlock* StreamQueue::pop() {
  SampleBlock* b = nullptr;
  return data_.pop(b) ? b : nullptr;
}

void StreamQueue::recycle(SampleBlock* block) {
  if (block == nullptr) return;
  // The free ring holds the whole pool, so this push cannot fail.
  free_.push(block);
}

std::size_t StreamQueue::fill() const {
  return data_.read_available();
}

void declare_series(metrics::SeriesTable& t, const StreamQueue& q) {
  t.gauge("vibfuse_stream_queue_fill_ratio",
          "Fill of the stream's ring to the fusion thread (0..1).", {}, [&q] {
            return static_cast<double>(q.fill()) /
                   static_cast<double>(std::max<std::size_t>(1, q.capacity()));
          });
  t.counter("vibfuse_stream_queue_overflows_total",
            "Blocks dropped because the stream's ring was full.", {}, q.counters().dropped_full);
  t.counter("vibfuse_stream_dropped_samples_total",
            "Samples dropped before the fusion thread (ring full or no free block).", {},
            q.counters().dropped_samples);
}

}  // namespace vibfuse::acquisition
