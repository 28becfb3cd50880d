#pragma once
// The fusion thread's end of a tacho (pulse) stream: it pops the stream's SPSC ring, decodes the
// pulses (orders::TachoDecoder) and hands each channel that names the tacho the pulses it has not
// seen yet, in the channel's fused blocks (FusedBlock::pulse_*; docs/orders.md). One link per
// pulse stream, shared by its channels; nothing here locks or allocates while running.

#include <atomic>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "vibfuse/acquisition/block.hpp"
#include "vibfuse/orders/tacho.hpp"
#include "vibfuse/outputs/publisher.hpp"

namespace vibfuse::daemon {

/// Live values of one tacho, written by the fusion thread and read by any thread (relaxed
/// atomics; each value consistent on its own).
struct TachoStatus {
  std::atomic<double> speed_hz{std::numeric_limits<double>::quiet_NaN()};
  std::atomic<int> state{static_cast<int>(orders::TachoState::acquiring)};
  std::atomic<std::uint64_t> raw{0}, accepted{0}, interpolated{0}, double_pulses{0}, backwards{0},
      non_finite{0}, jitter{0}, lost{0}, restarts{0}, wraps{0};
  /// Pulses a channel missed because it fell more than kRing pulses behind the tacho.
  std::atomic<std::uint64_t> overrun{0};
};

/// Decoder and recent pulses of one pulse stream. Thread-safety: the fusion thread only (the
/// status may be read from any thread).
class TachoLink {
 public:
  static constexpr std::size_t kRing = 4096;  ///< decoded pulses kept for the channels

  TachoLink(std::string stream, const orders::TachoSettings& settings, double fs_hz,
            acquisition::StreamQueue* queue);

  /// Takes every waiting pulse block off the stream's ring and decodes it.
  void poll();
  /// Fills `out`'s tacho fields: the pulses after `cursor` (which it advances), the state and
  /// speed as of sample index `now` (the end of the block).
  void attach(std::uint64_t& cursor, double now, outputs::FusedBlock& out);
  /// Where a channel that starts now begins reading.
  [[nodiscard]] std::uint64_t end() const { return total_; }

  [[nodiscard]] const std::string& stream() const { return stream_; }
  [[nodiscard]] const std::shared_ptr<TachoStatus>& status() const { return status_; }

 private:
  void publish_status();

  std::string stream_;
  orders::TachoDecoder decoder_;
  acquisition::StreamQueue* queue_;
  std::vector<orders::Pulse> ring_;
  std::vector<orders::Pulse> scratch_;
  std::int64_t last_index_ = 0;  // stream index of the previous pulse position
  bool has_index_ = false;
  std::uint64_t total_ = 0;  // pulses appended so far
  std::shared_ptr<TachoStatus> status_ = std::make_shared<TachoStatus>();
};

}  // namespace vibfuse::daemon
