#pragma once
// The fusion thread's end of a process-value stream (channels[].process_stream): a low-rate
// stream that no channel fuses, such as a Modbus load or motor-current register. The link pops
// the stream's SPSC ring and keeps the latest finite sample; every channel naming the stream
// carries it in its fused blocks (FusedBlock::process_value) to the monitoring publisher, whose
// operating states read it (docs/alarms.md). One link per stream, shared by its channels.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>

#include "vibfuse/acquisition/block.hpp"

namespace vibfuse::daemon {

/// The latest value of one process stream. Thread-safety: the fusion thread only.
class ProcessLink {
 public:
  /// `rate_hz` is the stream's nominal rate: a value older than 10 periods (at least 2 s) is
  /// unknown, so a source that stops does not freeze the machine's state.
  ProcessLink(std::string stream, double rate_hz, acquisition::StreamQueue* queue)
      : stream_(std::move(stream)),
        queue_(queue),
        max_age_ns_(
            static_cast<std::int64_t>(std::max(2.0, rate_hz > 0 ? 10.0 / rate_hz : 2.0) * 1e9)) {}

  /// Takes every waiting block off the ring; `now_ns` (CLOCK_MONOTONIC) dates its last sample.
  void poll(std::int64_t now_ns) {
    if (queue_ == nullptr) return;
    while (acquisition::SampleBlock* b = queue_->pop()) {
      const std::uint32_t n = std::min(b->count, acquisition::kBlockCapacity);
      for (std::uint32_t i = n; i-- > 0;) {
        if (std::isfinite(b->samples[i])) {
          value_ = b->samples[i];
          at_ns_ = now_ns;
          ++samples_;
          break;
        }
      }
      queue_->recycle(b);
    }
  }
  /// The latest value, or NaN before the first one and once it is older than the limit.
  [[nodiscard]] double value(std::int64_t now_ns) const {
    return samples_ > 0 && now_ns - at_ns_ <= max_age_ns_
               ? value_
               : std::numeric_limits<double>::quiet_NaN();
  }
  [[nodiscard]] const std::string& stream() const { return stream_; }

 private:
  std::string stream_;
  acquisition::StreamQueue* queue_;
  std::int64_t max_age_ns_;
  double value_ = std::numeric_limits<double>::quiet_NaN();
  std::int64_t at_ns_ = 0;
  std::uint64_t samples_ = 0;  // blocks that brought a finite value
};

}  // namespace vibfuse::daemon
