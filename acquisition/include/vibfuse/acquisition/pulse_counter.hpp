#pragma once
// The pulse-counter format of tacho (keyphasor) inputs: a DAQ reports (pulse counter, sample index
// of the counter's last increment) and the source plugins (the CAN layouts' pulse_counter_byte,
// the Modbus streams' pulse_counter) turn the reports into a pulse stream of positions for the
// tacho decoder (docs/orders.md). Header-only and pure, so the CAN core (which links into the
// static VM test binary) and vibfuse::orders use it without a library dependency.

#include <cstdint>
#include <limits>
#include <stdexcept>

namespace vibfuse::acquisition {

/// Turns a DAQ's pulse counter into pulse positions: the device reports (counter, sample index
/// of the counter's last increment) and the counter wraps at 2^bits. A forward step of d > 1
/// means d - 1 pulses whose times were not reported; only the reported one is emitted and the
/// TachoDecoder then puts the others back by interpolation. Not thread-safe: one owner thread.
class PulseCounter {
 public:
  /// bits in [2, 64]; throws std::invalid_argument otherwise.
  explicit PulseCounter(int bits) {
    if (bits < 2 || bits > 64)
      throw std::invalid_argument("pulse counter: bits must be in [2, 64]");
    mask_ = bits == 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << bits) - 1;
  }

  /// One report. Returns the position to feed the decoder, or NaN when there is none: a repeat
  /// (no new pulse), the first report (the reference), or a backwards step (counted in
  /// reverse(): the counter decremented, e.g. reverse rotation or a device reset; the new value
  /// is the reference of the next step).
  double report(std::uint64_t counter, double sample_index) {
    constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
    counter &= mask_;
    if (!has_last_) {
      has_last_ = true;
      last_ = counter;
      return kNaN;
    }
    const std::uint64_t delta = (counter - last_) & mask_;
    if (delta == 0) {
      ++repeats_;
      return kNaN;
    }
    if (delta > mask_ / 2) {  // more than half the range forward = a step backwards
      ++reverse_;
      last_ = counter;
      return kNaN;
    }
    if (counter < last_) ++wraps_;
    skipped_ += delta - 1;
    pulses_ += delta;
    last_ = counter;
    return sample_index;
  }

  /// Forgets the reference (after a reconnect: the device may have restarted); the next report
  /// is a reference again. Counters and pulses() are kept, so stream indices keep increasing.
  void reset() { has_last_ = false; }

  /// Pulses counted forward since the first reference (skipped ones included): the pulse number
  /// of the position report() returned last, which a source uses as the stream index.
  [[nodiscard]] std::uint64_t pulses() const { return pulses_; }
  [[nodiscard]] std::uint64_t wraps() const { return wraps_; }
  [[nodiscard]] std::uint64_t reverse() const { return reverse_; }
  [[nodiscard]] std::uint64_t skipped() const { return skipped_; }  ///< unreported pulses
  [[nodiscard]] std::uint64_t repeats() const { return repeats_; }  ///< reports with no new pulse

 private:
  std::uint64_t mask_ = 0;
  std::uint64_t last_ = 0;
  bool has_last_ = false;
  std::uint64_t pulses_ = 0;
  std::uint64_t wraps_ = 0, reverse_ = 0, skipped_ = 0, repeats_ = 0;
};

}  // namespace vibfuse::acquisition
