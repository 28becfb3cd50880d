#pragma once
// Pure CAN frame decoding: per CAN id a layout says which stream the frame feeds and how its bytes
// encode samples. Sample indices come from a sequence counter or an index field when the layout
// has one, so lost frames become gaps in the stream's indices instead of a shifted stream.
// No allocation, locking or logging per frame.

#include <atomic>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "vibfuse/acquisition/pulse_counter.hpp"
#include "vibfuse/can/frame.hpp"

namespace vibfuse::can {

/// Encoding of one sample in the payload.
enum class SampleType : std::uint8_t { kInt16, kInt24, kInt32, kFloat32 };
/// Byte order of multi-byte fields (samples and the index field).
enum class Endian : std::uint8_t { kLittle, kBig };

/// Bytes one sample of `t` occupies.
[[nodiscard]] constexpr unsigned sample_size(SampleType t) {
  switch (t) {
    case SampleType::kInt16:
      return 2;
    case SampleType::kInt24:
      return 3;
    case SampleType::kInt32:
    case SampleType::kFloat32:
      return 4;
  }
  return 4;
}

/// Most samples one frame can carry (64 bytes of int16).
inline constexpr unsigned kMaxSamplesPerFrame = kMaxFdLength / 2;

/// How the frames of one CAN id encode samples of one stream. Plain data, validated by
/// FrameDecoder::validate(); immutable once a decoder is built from it.
struct Layout {
  std::uint32_t id = 0;
  bool extended = false;     ///< 29-bit identifier
  bool fd = false;           ///< frames are CAN FD (payload up to 64 bytes)
  std::uint32_t stream = 0;  ///< index of the stream (writer) the samples go to
  unsigned samples_per_frame = 1;
  unsigned start_byte = 0;  ///< offset of the first sample in the payload
  SampleType type = SampleType::kInt16;
  Endian endian = Endian::kLittle;
  double scale = 1.0;   ///< raw units (the stream calibration's input) per LSB
  unsigned length = 0;  ///< exact payload length of a valid frame, bytes; 0: minimal
  std::optional<unsigned> sequence_byte;  ///< byte holding a frame counter (mod 256)
  std::optional<unsigned> index_byte;     ///< offset of the first sample's index (unsigned)
  unsigned index_bits = 32;               ///< width of the index field: 16 or 32 bits
  /// Offset of a tacho's pulse counter (unsigned, wrapping at 2^pulse_counter_bits): the frame's
  /// one sample is then the sample index of the counter's last increment, emitted only when the
  /// counter stepped forward, at the pulse number as its stream index (docs/orders.md).
  std::optional<unsigned> pulse_counter_byte;
  unsigned pulse_counter_bits = 16;  ///< width of the pulse counter: 8, 16 or 32 bits
};

/// What happened to one frame.
enum class DecodeStatus : std::uint8_t {
  kOk,
  kUnknownId,    ///< no layout for this id (and id type)
  kWrongLength,  ///< payload length differs from the layout's
  kFdMismatch,   ///< FD frame on a classic layout or classic frame on an FD layout
  kRemote,       ///< remote frame: carries no samples
  kErrorFrame,   ///< controller error frame: not data
  kDuplicate,    ///< same sequence number / index as the previous frame
  kBackward,     ///< sequence number / index went backwards
  kBadValue,     ///< a float32 sample was NaN or infinite
  kNoPulse,      ///< pulse counter unchanged (or the first report, the reference): no new pulse
  kReverse,      ///< pulse counter stepped backwards (reverse rotation, device reset): dropped
};

/// Human-readable name of a status (for logs and metric labels).
[[nodiscard]] const char* to_string(DecodeStatus s);

/// The result of decoding one frame: where its samples go.
struct Decoded {
  DecodeStatus status = DecodeStatus::kUnknownId;
  std::uint32_t stream = 0;
  std::int64_t first_index = 0;   ///< stream sample index of out[0]
  unsigned count = 0;             ///< samples written to the output span
  std::int64_t lost_samples = 0;  ///< samples known to be missing right before this frame
  bool resync = false;            ///< the counter restarted; the index jump is an estimate
};

/// Per-status frame counters of a decoder. Written by the decoding thread only, read by any.
struct DecoderCounters {
  std::atomic<std::uint64_t> ok{0};
  std::atomic<std::uint64_t> unknown_id{0};
  std::atomic<std::uint64_t> wrong_length{0};
  std::atomic<std::uint64_t> fd_mismatch{0};
  std::atomic<std::uint64_t> remote{0};
  std::atomic<std::uint64_t> error_frames{0};
  std::atomic<std::uint64_t> duplicate{0};
  std::atomic<std::uint64_t> backward{0};
  std::atomic<std::uint64_t> bad_value{0};
  std::atomic<std::uint64_t> lost_frames{0};  ///< frames skipped by the sender's counter
  std::atomic<std::uint64_t> lost_samples{0};
  std::atomic<std::uint64_t> resyncs{0};        ///< counter restarts accepted
  std::atomic<std::uint64_t> pulse_repeats{0};  ///< pulse-counter reports with no new pulse
  std::atomic<std::uint64_t> pulse_reverse{0};  ///< pulse counter stepped backwards (rejected)
  std::atomic<std::uint64_t> pulse_wraps{0};    ///< pulse counter wraps at 2^pulse_counter_bits
  /// Frames skipped for any reason (everything but ok and pulse-counter repeats, which are the
  /// normal report of a shaft slower than the report rate).
  [[nodiscard]] std::uint64_t rejected() const;
};

/// Decodes frames by id into samples. Thread-safety: decode()/reset() from one thread only;
/// counters() may be read from any thread.
class FrameDecoder {
 public:
  /// Consecutive mutually consistent backward frames after which the counter is taken to have
  /// restarted (sender reboot) rather than being stale duplicates.
  static constexpr unsigned kResyncFrames = 4;

  /// Empty when `l` is usable, else what is wrong with it (overlapping fields, too long, ...).
  [[nodiscard]] static std::optional<std::string> validate(const Layout& l);
  /// Payload length of a valid frame of `l` (its `length`, or the minimal one when 0).
  [[nodiscard]] static unsigned frame_length(const Layout& l);

  /// Throws std::invalid_argument when a layout is invalid or an id is used twice.
  explicit FrameDecoder(std::vector<Layout> layouts);

  /// Decodes `f`; on kOk the samples (raw * scale) are in out[0, count).
  Decoded decode(const Frame& f, std::span<double, kMaxSamplesPerFrame> out);
  /// Forgets counter history (after a reconnect, or with forget_indices a replay loop) while
  /// keeping stream indices increasing: the next frame of each layout continues its stream with
  /// Decoded::resync set. Index-field layouts keep their history unless forget_indices.
  void reset(bool forget_indices = false);

  [[nodiscard]] const std::vector<Layout>& layouts() const { return layouts_; }
  [[nodiscard]] const DecoderCounters& counters() const { return counters_; }
  [[nodiscard]] bool any_fd() const;

 private:
  struct State {
    bool started = false;
    bool after_reset = false;
    std::uint64_t last_key = 0;   // last accepted sequence number or unwrapped index
    std::int64_t next_index = 0;  // stream index the next in-order frame starts at
    unsigned reject_run = 0;      // consecutive consistent backward frames
    std::uint64_t reject_last = 0;
    std::optional<acquisition::PulseCounter> pulses;  // pulse_counter_byte layouts
  };
  [[nodiscard]] int find(const Frame& f) const;
  Decoded place(std::size_t li, const Frame& f, unsigned count);
  Decoded place_pulse(std::size_t li, const Frame& f);

  std::vector<Layout> layouts_;  // sorted by (extended, id)
  std::vector<unsigned> lengths_;
  std::vector<State> state_;
  DecoderCounters counters_;
};

}  // namespace vibfuse::can
