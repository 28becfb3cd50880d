// StreamWriter: batches raw samples into calibrated blocks. Runs on the plugin thread for every
// sample, so it neither allocates, locks nor logs.
#include <algorithm>
#include <cmath>

#include "vibfuse/acquisition/source.hpp"

namespace vibfuse::acquisition {

StreamWriter::StreamWriter(std::uint32_t stream_id, StreamBinding binding, StreamQueue& queue)
    : stream_id_(stream_id),
      binding_(std::move(binding)),
      queue_(queue),
      sample_period_ns_(binding_.nominal_rate_hz > 0 ? 1e9 / binding_.nominal_rate_hz : 0.0) {}

void StreamWriter::publish_pending() {
  if (pending_ == nullptr) return;
  if (pending_->count == 0) return;  // keep an empty block for the next samples
  if (!queue_.publish(pending_)) {
    // The consumer will not see these samples: its next block must say so.
    pending_flags_ |= kBlockGapBefore;
  }
  pending_ = nullptr;
}

void StreamWriter::set_time_scale(double wall_per_signal) {
  const double nominal = binding_.nominal_rate_hz > 0 ? 1e9 / binding_.nominal_rate_hz : 0.0;
  if (wall_per_signal > 0 && std::isfinite(wall_per_signal)) {
    sample_period_ns_ = nominal * wall_per_signal;
  }
}

void StreamWriter::flush() {
  publish_pending();
}

void StreamWriter::mark_restart() {
  publish_pending();
  pending_flags_ |= kBlockRestart;
}

void StreamWriter::write(std::int64_t first_index, std::span<const double> raw,
                         std::int64_t mono_time_ns, std::uint32_t flags) {
  if (raw.empty()) return;
  // A gap applies to the block holding first_index only, so the pending block is flushed first;
  // other flags (clipped, restart) go on every block receiving samples of this write.
  const bool caller_gap = (flags & kBlockGapBefore) != 0;
  const bool jump = started_ && first_index != next_index_;
  if (jump || caller_gap) {
    publish_pending();
    pending_flags_ |= kBlockGapBefore;
    if (jump) bump(gaps_, 1);
  }
  started_ = true;
  const std::uint32_t sticky = flags & ~static_cast<std::uint32_t>(kBlockGapBefore);
  const Calibration cal = binding_.calibration;

  std::size_t i = 0;
  const std::size_t n = raw.size();
  while (i < n) {
    if (pending_ == nullptr) {
      pending_ = queue_.acquire();
      if (pending_ == nullptr) {
        // Pool exhausted (the consumer is holding blocks): drop the rest of this write, counted,
        // and flag the next block so the consumer sees the hole.
        bump(dropped_no_block_, 1);
        bump(dropped_samples_no_block_, n - i);
        pending_flags_ |= kBlockGapBefore;
        break;
      }
      pending_->count = 0;
    }
    SampleBlock& b = *pending_;
    const auto index = first_index + static_cast<std::int64_t>(i);
    if (b.count == 0) {
      b.stream = stream_id_;
      b.first_index = index;
      b.flags = pending_flags_ | sticky;
      pending_flags_ = 0;
      b.mono_time_ns = mono_time_ns + static_cast<std::int64_t>(
                                          std::llround(static_cast<double>(i) * sample_period_ns_));
      b.period_ns = sample_period_ns_;
    } else {
      b.flags |= sticky;
    }
    const std::size_t take = std::min<std::size_t>(n - i, kBlockCapacity - b.count);
    const double gain = cal.gain();  // hoisted by hand: one division per block, not per sample
    for (std::size_t k = 0; k < take; ++k) {
      b.samples[b.count + k] = (raw[i + k] - cal.offset) * gain;  // Calibration::apply
    }
    b.count += static_cast<std::uint32_t>(take);
    i += take;
    if (b.count == kBlockCapacity) publish_pending();
  }
  next_index_ = first_index + static_cast<std::int64_t>(n);
}

}  // namespace vibfuse::acquisition
