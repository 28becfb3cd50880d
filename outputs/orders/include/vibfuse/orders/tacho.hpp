#pragma once
// Tacho (keyphasor) pulse decoding: raw pulse positions from a pulse stream in, validated pulses
// with their revolution-counting sequence numbers and the shaft speed out. Pure computation: no
// threads, no I/O, no allocation after construction. Method: docs/orders.md.

#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include "vibfuse/acquisition/pulse_counter.hpp"
#include "vibfuse/config/schema.hpp"

namespace vibfuse::orders {

/// How a pulse stream is decoded (the `tacho` block of a `kind: pulses` stream). Plain data.
struct TachoSettings {
  int pulses_per_rev = 1;  ///< pulses per shaft revolution (1 for a keyphasor notch)
  /// No pulse for this long: the tacho is lost (or the machine stopped), s.
  double timeout_s = 2.0;
  /// An interval shorter than this fraction of the expected one is a spurious (double) pulse.
  double double_pulse_ratio = 0.5;
  /// An interval longer than this multiple of the expected one has missing pulses, which are
  /// put back by interpolation (so the shaft angle stays right).
  double missing_pulse_ratio = 1.5;
  int max_missing = 16;  ///< more missing pulses in one interval: restart instead
  /// An interval that differs from the expected one by more than this fraction counts as jitter
  /// (it is kept).
  double jitter_tolerance = 0.1;
  /// Positions from a DAQ counter that wraps at 2^position_bits (e.g. 32 for a 32-bit sample
  /// index, sent signed or unsigned) are unwrapped; 0: positions never wrap.
  int position_bits = 0;
  static const config::Schema<TachoSettings>& schema();
  bool operator==(const TachoSettings&) const = default;
};

/// What the tacho is doing. Values are exported as the state index (docs/orders.md).
enum class TachoState : std::uint8_t {
  none = 0,       ///< no tacho configured
  ok = 1,         ///< pulses arrive and the speed is known
  acquiring = 2,  ///< first pulses after a start or a loss: no speed yet, not an alarm
  lost = 3,       ///< no pulse for timeout_s (tacho failed, or the machine stopped)
};

/// One validated pulse: its sequence number (angle = seq / pulses_per_rev revolutions from the
/// tacho's start) and its position, a fractional sample index on the channel's sample clock.
struct Pulse {
  std::uint64_t seq = 0;
  double position = 0.0;
};

/// Counters of a decoder. Plain data.
struct TachoCounters {
  std::uint64_t raw = 0;            ///< pulse positions received
  std::uint64_t accepted = 0;       ///< pulses passed on (interpolated ones included)
  std::uint64_t interpolated = 0;   ///< missing pulses put back
  std::uint64_t double_pulses = 0;  ///< spurious pulses dropped (interval too short)
  std::uint64_t backwards = 0;      ///< positions not after the previous pulse, dropped
  std::uint64_t non_finite = 0;     ///< NaN/inf positions, dropped
  std::uint64_t jitter = 0;         ///< kept pulses whose interval deviated by > jitter_tolerance
  std::uint64_t lost = 0;           ///< transitions into TachoState::lost
  std::uint64_t restarts = 0;       ///< too many missing pulses in one interval: restarted
  std::uint64_t wraps = 0;          ///< position counter wraps unwrapped (position_bits)
};

/// Decodes one pulse stream. Not thread-safe: one owner thread (the fusion thread in the daemon).
/// The constructor throws std::invalid_argument on bad settings or rate.
class TachoDecoder {
 public:
  /// Most pulses one push() can emit (max_missing interpolated + the pulse itself).
  [[nodiscard]] std::size_t max_emit() const {
    return static_cast<std::size_t>(cfg_.max_missing) + 1;
  }

  TachoDecoder(const TachoSettings& settings, double fs_hz);

  /// Feeds one raw pulse position (fractional sample index). Writes the validated pulses it
  /// yields (0, 1, or interpolated ones then itself) to `out` (size >= max_emit()) and returns
  /// how many. `pulse_step`: how many pulses on from the previous position the source numbers
  /// this one (its stream index step: a DAQ pulse counter that skipped pulses says so), 0 when
  /// unknown; a known step > 1 puts the skipped pulses back without guessing from the interval,
  /// which also works before the decoder has an interval of its own.
  std::size_t push(double position, std::span<Pulse> out, std::uint64_t pulse_step = 0);
  /// Advances the decoder's clock to sample index `now` (the end of the newest signal): a tacho
  /// silent for timeout_s turns lost, and the speed of a slowing shaft is bounded by the time
  /// since its last pulse (so a coast-down to standstill reads down towards 0, never NaN).
  TachoState check(double now);

  [[nodiscard]] TachoState state() const { return state_; }
  /// Shaft speed, Hz: over the last revolution (all pulses_per_rev intervals, so uneven teeth
  /// cancel); NaN unless state() == ok.
  [[nodiscard]] double speed_hz() const { return state_ == TachoState::ok ? speed_ : kNaN; }
  [[nodiscard]] const TachoCounters& counters() const { return counters_; }
  [[nodiscard]] int pulses_per_rev() const { return cfg_.pulses_per_rev; }
  /// Forgets the pulse history (the next pulse starts afresh); counters are kept.
  void reset();

 private:
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  void accept(double position, std::span<Pulse> out, std::size_t& n);
  [[nodiscard]] double expected_interval() const;

  TachoSettings cfg_;
  double fs_;
  double timeout_samples_;
  std::vector<double> history_;  // last pulses_per_rev + 1 accepted positions (ring)
  std::size_t hist_pos_ = 0, hist_count_ = 0;
  double last_ = 0.0;
  bool has_last_ = false;
  double last_interval_ = 0.0;
  double speed_ = kNaN;     // from pulses
  double clock_ = kNaN;     // newest `now` seen
  double activity_ = kNaN;  // position of the last pulse, or the first clock seen
  std::uint64_t next_seq_ = 0;
  double wrap_ = 0.0;       // 2^position_bits, 0 = off
  double wrap_base_ = 0.0;  // added to every position: wraps seen so far times wrap_
  double last_unwrapped_ = kNaN;
  TachoState state_ = TachoState::acquiring;
  TachoCounters counters_;
};

/// The DAQ pulse-counter format (acquisition/include/vibfuse/acquisition/pulse_counter.hpp): the
/// sources use it, so it lives with them.
using acquisition::PulseCounter;

}  // namespace vibfuse::orders
