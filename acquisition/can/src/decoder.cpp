#include "vibfuse/can/decoder.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <tuple>

namespace vibfuse::can {
namespace {

// Single-writer counters: a relaxed load+store is enough and cheaper than a locked RMW.
void bump(std::atomic<std::uint64_t>& c, std::uint64_t n = 1) {
  c.store(c.load(std::memory_order_relaxed) + n, std::memory_order_relaxed);
}

std::uint32_t read_uint(const std::uint8_t* p, unsigned bytes, Endian e) {
  std::uint32_t v = 0;
  if (e == Endian::kLittle) {
    for (unsigned i = bytes; i-- > 0;) v = (v << 8) | p[i];
  } else {
    for (unsigned i = 0; i < bytes; ++i) v = (v << 8) | p[i];
  }
  return v;
}

double read_sample(const std::uint8_t* p, SampleType t, Endian e) {
  switch (t) {
    case SampleType::kInt16:
      return static_cast<double>(static_cast<std::int16_t>(read_uint(p, 2, e)));
    case SampleType::kInt24: {
      // Sign-extend bit 23 by hand: there is no 24-bit integer type.
      const std::uint32_t u = read_uint(p, 3, e);
      const auto s = static_cast<std::int32_t>(u & 0x800000U ? (u | 0xFF000000U) : u);
      return static_cast<double>(s);
    }
    case SampleType::kInt32:
      return static_cast<double>(static_cast<std::int32_t>(read_uint(p, 4, e)));
    case SampleType::kFloat32:
      return static_cast<double>(std::bit_cast<float>(read_uint(p, 4, e)));
  }
  return 0.0;
}

std::uint64_t key_of(const Layout& l) {
  return (static_cast<std::uint64_t>(l.extended) << 32) | l.id;
}

}  // namespace

const char* to_string(DecodeStatus s) {
  switch (s) {
    case DecodeStatus::kOk:
      return "ok";
    case DecodeStatus::kUnknownId:
      return "unknown_id";
    case DecodeStatus::kWrongLength:
      return "wrong_length";
    case DecodeStatus::kFdMismatch:
      return "fd_mismatch";
    case DecodeStatus::kRemote:
      return "remote";
    case DecodeStatus::kErrorFrame:
      return "error_frame";
    case DecodeStatus::kDuplicate:
      return "duplicate";
    case DecodeStatus::kBackward:
      return "backward";
    case DecodeStatus::kBadValue:
      return "bad_value";
    case DecodeStatus::kNoPulse:
      return "no_pulse";
    case DecodeStatus::kReverse:
      return "reverse";
  }
  return "?";
}

std::uint64_t DecoderCounters::rejected() const {
  const auto r = [](const std::atomic<std::uint64_t>& a) {
    return a.load(std::memory_order_relaxed);
  };
  return r(unknown_id) + r(wrong_length) + r(fd_mismatch) + r(remote) + r(error_frames) +
         r(duplicate) + r(backward) + r(bad_value) + r(pulse_reverse);
}

unsigned FrameDecoder::frame_length(const Layout& l) {
  if (l.length != 0) return l.length;
  unsigned end = l.start_byte + l.samples_per_frame * sample_size(l.type);
  if (l.sequence_byte) end = std::max(end, *l.sequence_byte + 1);
  if (l.index_byte) end = std::max(end, *l.index_byte + l.index_bits / 8);
  if (l.pulse_counter_byte) end = std::max(end, *l.pulse_counter_byte + l.pulse_counter_bits / 8);
  return l.fd ? round_up_fd_length(end) : end;
}

std::optional<std::string> FrameDecoder::validate(const Layout& l) {
  if (l.extended ? l.id > 0x1FFFFFFFU : l.id > 0x7FFU) {
    return l.extended ? "extended id must be <= 0x1FFFFFFF" : "standard id must be <= 0x7FF";
  }
  if (l.samples_per_frame == 0) return "samples_per_frame must be >= 1";
  if (l.index_byte && l.sequence_byte) return "use either sequence_byte or index_byte, not both";
  if (l.index_byte && l.index_bits != 16 && l.index_bits != 32)
    return "index_bits must be 16 or 32";
  if (l.pulse_counter_byte) {
    if (l.sequence_byte || l.index_byte)
      return "pulse_counter_byte numbers the pulses itself: no sequence_byte or index_byte";
    if (l.samples_per_frame != 1)
      return "a pulse-counter frame carries one sample (the last pulse's sample index)";
    if (l.pulse_counter_bits != 8 && l.pulse_counter_bits != 16 && l.pulse_counter_bits != 32)
      return "pulse_counter_bits must be 8, 16 or 32";
  }
  if (!std::isfinite(l.scale) || l.scale == 0.0) return "scale must be finite and non-zero";
  const unsigned max_len = l.fd ? kMaxFdLength : kMaxClassicLength;
  const unsigned sample_end = l.start_byte + l.samples_per_frame * sample_size(l.type);
  if (sample_end > max_len) {
    return "samples end at byte " + std::to_string(sample_end) + ", beyond the " +
           std::to_string(max_len) + "-byte " + (l.fd ? "FD" : "classic") + " payload";
  }
  const auto overlaps = [&](unsigned b, unsigned e) { return b < sample_end && l.start_byte < e; };
  if (l.sequence_byte && overlaps(*l.sequence_byte, *l.sequence_byte + 1)) {
    return "sequence_byte overlaps the samples";
  }
  if (l.index_byte && overlaps(*l.index_byte, *l.index_byte + l.index_bits / 8)) {
    return "index field overlaps the samples";
  }
  if (l.pulse_counter_byte &&
      overlaps(*l.pulse_counter_byte, *l.pulse_counter_byte + l.pulse_counter_bits / 8)) {
    return "pulse counter overlaps the sample";
  }
  unsigned needed = sample_end;
  if (l.sequence_byte) needed = std::max(needed, *l.sequence_byte + 1);
  if (l.index_byte) needed = std::max(needed, *l.index_byte + l.index_bits / 8);
  if (l.pulse_counter_byte)
    needed = std::max(needed, *l.pulse_counter_byte + l.pulse_counter_bits / 8);
  if (needed > max_len) return "sequence/index field lies beyond the payload";
  if (l.length != 0) {
    if (l.length < needed)
      return "length " + std::to_string(l.length) + " < " + std::to_string(needed) +
             " bytes the fields need";
    if (l.length > max_len) return "length exceeds the payload maximum";
    if (l.fd && !valid_fd_length(l.length))
      return "length is not a CAN FD payload length (0-8, 12, 16, 20, 24, 32, 48, 64)";
  }
  return std::nullopt;
}

FrameDecoder::FrameDecoder(std::vector<Layout> layouts) : layouts_(std::move(layouts)) {
  for (const auto& l : layouts_) {
    if (auto err = validate(l)) {
      throw std::invalid_argument("CAN id " + std::to_string(l.id) + ": " + *err);
    }
  }
  std::sort(layouts_.begin(), layouts_.end(),
            [](const Layout& a, const Layout& b) { return key_of(a) < key_of(b); });
  for (std::size_t i = 1; i < layouts_.size(); ++i) {
    if (key_of(layouts_[i]) == key_of(layouts_[i - 1])) {
      throw std::invalid_argument("CAN id " + std::to_string(layouts_[i].id) + " has two layouts");
    }
  }
  for (const auto& l : layouts_) lengths_.push_back(frame_length(l));
  state_.resize(layouts_.size());
  for (std::size_t i = 0; i < layouts_.size(); ++i) {
    if (layouts_[i].pulse_counter_byte) {
      state_[i].pulses.emplace(static_cast<int>(layouts_[i].pulse_counter_bits));
    }
  }
}

bool FrameDecoder::any_fd() const {
  return std::any_of(layouts_.begin(), layouts_.end(), [](const Layout& l) { return l.fd; });
}

int FrameDecoder::find(const Frame& f) const {
  const std::uint64_t k = (static_cast<std::uint64_t>(f.extended) << 32) | f.id;
  const auto it =
      std::lower_bound(layouts_.begin(), layouts_.end(), k,
                       [](const Layout& l, std::uint64_t key) { return key_of(l) < key; });
  if (it == layouts_.end() || key_of(*it) != k) return -1;
  return static_cast<int>(it - layouts_.begin());
}

void FrameDecoder::reset(bool forget_indices) {
  for (std::size_t i = 0; i < state_.size(); ++i) {
    auto& s = state_[i];
    // An index field is absolute on the device: across a reconnect it still measures the gap
    // exactly, so it is kept unless the input itself restarts (a replay loop).
    if ((layouts_[i].index_byte || layouts_[i].pulse_counter_byte) && !forget_indices) continue;
    // A replayed pulse counter starts over: its next report is a reference again (the pulse
    // numbers, the stream's indices, keep increasing).
    if (s.pulses) s.pulses->reset();
    s.after_reset = s.started;
    s.reject_run = 0;
  }
}

Decoded FrameDecoder::place(std::size_t li, const Frame& f, unsigned count) {
  const Layout& l = layouts_[li];
  State& s = state_[li];
  Decoded d;
  d.stream = l.stream;
  d.count = count;
  d.status = DecodeStatus::kOk;

  if (l.pulse_counter_byte) return place_pulse(li, f);

  if (!l.sequence_byte && !l.index_byte) {
    d.first_index = s.next_index;
    d.resync = s.after_reset;
    s.after_reset = false;
    s.started = true;
    s.next_index += count;
    return d;
  }

  // Sequence counters advance by one per frame, index fields by `count` per frame.
  const bool by_seq = l.sequence_byte.has_value();
  const unsigned bits = by_seq ? 8U : l.index_bits;
  const std::uint64_t mask = (std::uint64_t{1} << bits) - 1;
  const std::uint64_t step = by_seq ? 1U : count;
  const std::uint64_t raw =
      by_seq ? f.data[*l.sequence_byte] : read_uint(&f.data[*l.index_byte], bits / 8, l.endian);

  if (!s.started || s.after_reset) {
    if (!s.started && !by_seq) s.next_index = static_cast<std::int64_t>(raw);
    d.resync = s.after_reset;
    s.started = true;
    s.after_reset = false;
    s.last_key = raw;
    s.reject_run = 0;
    d.first_index = s.next_index;
    s.next_index += count;
    return d;
  }
  s.after_reset = false;

  const std::uint64_t delta = (raw - s.last_key) & mask;
  const std::uint64_t half = std::uint64_t{1} << (bits - 1);
  if (delta == 0) {
    d.status = DecodeStatus::kDuplicate;
    return d;
  }
  std::int64_t lost = 0;  // samples
  if (delta >= step && delta < half) {
    lost = static_cast<std::int64_t>(by_seq ? (delta - 1) * count : delta - count);
    s.reject_run = 0;
  } else {
    // Backwards (or an overlap): stale or replayed. A run of frames that follow each other is
    // a sender restart; accept it then, or the stream would stall forever.
    const bool follows = s.reject_run > 0 && ((raw - s.reject_last) & mask) == step;
    s.reject_run = follows ? s.reject_run + 1 : 1;
    s.reject_last = raw;
    if (s.reject_run < kResyncFrames) {
      d.status = DecodeStatus::kBackward;
      return d;
    }
    s.reject_run = 0;
    lost = static_cast<std::int64_t>((kResyncFrames - 1) * count);
    d.resync = true;
  }
  s.last_key = raw;
  d.lost_samples = lost;
  d.first_index = s.next_index + lost;
  s.next_index = d.first_index + count;
  return d;
}

// Pulse-counter reports (acquisition::PulseCounter): a forward step emits the frame's sample at
// the pulse number, steps of more than one leave a gap of the unreported pulses (which the tacho
// decoder puts back by interpolation), repeats and backward steps emit nothing.
Decoded FrameDecoder::place_pulse(std::size_t li, const Frame& f) {
  const Layout& l = layouts_[li];
  State& s = state_[li];
  acquisition::PulseCounter& pc = *s.pulses;
  Decoded d;
  d.stream = l.stream;
  const std::uint64_t raw =
      read_uint(&f.data[*l.pulse_counter_byte], l.pulse_counter_bits / 8, l.endian);
  const std::uint64_t pulses0 = pc.pulses(), reverse0 = pc.reverse(), wraps0 = pc.wraps();
  const double position = pc.report(raw, 0.0);  // the position itself is the frame's sample
  if (pc.wraps() != wraps0) bump(counters_.pulse_wraps);
  if (std::isnan(position)) {
    d.status = pc.reverse() != reverse0 ? DecodeStatus::kReverse : DecodeStatus::kNoPulse;
    return d;
  }
  d.status = DecodeStatus::kOk;
  d.count = 1;
  d.first_index = static_cast<std::int64_t>(pc.pulses());
  d.lost_samples = static_cast<std::int64_t>(pc.pulses() - pulses0 - 1);
  d.resync = s.after_reset;
  s.after_reset = false;
  s.started = true;
  s.next_index = d.first_index + 1;
  return d;
}

Decoded FrameDecoder::decode(const Frame& f, std::span<double, kMaxSamplesPerFrame> out) {
  Decoded d;
  const auto reject = [&](DecodeStatus st, std::atomic<std::uint64_t>& c) {
    bump(c);
    d.status = st;
    d.count = 0;
    return d;
  };
  if (f.error) return reject(DecodeStatus::kErrorFrame, counters_.error_frames);
  const int li = find(f);
  if (li < 0) return reject(DecodeStatus::kUnknownId, counters_.unknown_id);
  const Layout& l = layouts_[static_cast<std::size_t>(li)];
  d.stream = l.stream;
  if (f.remote) return reject(DecodeStatus::kRemote, counters_.remote);
  if (f.fd != l.fd) return reject(DecodeStatus::kFdMismatch, counters_.fd_mismatch);
  if (f.length != lengths_[static_cast<std::size_t>(li)]) {
    return reject(DecodeStatus::kWrongLength, counters_.wrong_length);
  }

  const unsigned size = sample_size(l.type);
  const std::uint8_t* p = f.data.data() + l.start_byte;
  for (unsigned i = 0; i < l.samples_per_frame; ++i, p += size) {
    const double v = read_sample(p, l.type, l.endian);
    if (!std::isfinite(v)) return reject(DecodeStatus::kBadValue, counters_.bad_value);
    out[i] = v * l.scale;
  }

  d = place(static_cast<std::size_t>(li), f, l.samples_per_frame);
  switch (d.status) {
    case DecodeStatus::kDuplicate:
      return reject(d.status, counters_.duplicate);
    case DecodeStatus::kBackward:
      return reject(d.status, counters_.backward);
    case DecodeStatus::kNoPulse:
      return reject(d.status, counters_.pulse_repeats);
    case DecodeStatus::kReverse:
      return reject(d.status, counters_.pulse_reverse);
    default:
      break;
  }
  bump(counters_.ok);
  if (d.resync) bump(counters_.resyncs);
  if (d.lost_samples > 0) {
    bump(counters_.lost_samples, static_cast<std::uint64_t>(d.lost_samples));
    if (l.sequence_byte) {
      bump(counters_.lost_frames, static_cast<std::uint64_t>(d.lost_samples) / l.samples_per_frame);
    }
  }
  return d;
}

}  // namespace vibfuse::can
