// Tacho pulse decoding (docs/orders.md, "Tacho pulses").
#include "vibfuse/orders/tacho.hpp"

#include <cmath>
#include <stdexcept>

namespace vibfuse::orders {

const config::Schema<TachoSettings>& TachoSettings::schema() {
  static const config::Schema<TachoSettings> s = [] {
    config::Schema<TachoSettings> t("tacho");
    t.field(
         "pulses_per_rev", &TachoSettings::pulses_per_rev,
         {.doc = "Pulses per shaft revolution (1 for a keyphasor notch).", .min = 1, .max = 1024})
        .field("timeout_s", &TachoSettings::timeout_s,
               {.doc = "No pulse for this long: the tacho is lost (or the machine stopped), s.",
                .max = 3600.0,
                .positive = true})
        .field("double_pulse_ratio", &TachoSettings::double_pulse_ratio,
               {.doc = "Intervals shorter than this fraction of the expected one are spurious "
                       "pulses (dropped).",
                .max = 0.95,
                .positive = true})
        .field("missing_pulse_ratio", &TachoSettings::missing_pulse_ratio,
               {.doc = "Intervals longer than this multiple of the expected one hold missing "
                       "pulses (put back by interpolation).",
                .min = 1.05,
                .max = 10.0})
        .field("max_missing", &TachoSettings::max_missing,
               {.doc = "More missing pulses in one interval restart the decoder.",
                .min = 1,
                .max = 1024})
        .field("jitter_tolerance", &TachoSettings::jitter_tolerance,
               {.doc = "Intervals deviating by more than this fraction count as jitter (kept).",
                .max = 1.0,
                .positive = true})
        .field("position_bits", &TachoSettings::position_bits,
               {.doc = "Positions come from a counter wrapping at 2^position_bits (e.g. 32); "
                       "they are unwrapped. 0: they never wrap.",
                .min = 0,
                .max = 53});
    return t;
  }();
  return s;
}

TachoDecoder::TachoDecoder(const TachoSettings& settings, double fs_hz)
    : cfg_(settings), fs_(fs_hz) {
  if (!(fs_ > 0) || !std::isfinite(fs_))
    throw std::invalid_argument("tacho: sample rate must be > 0");
  if (cfg_.pulses_per_rev < 1) throw std::invalid_argument("tacho: pulses_per_rev must be >= 1");
  if (cfg_.max_missing < 1) throw std::invalid_argument("tacho: max_missing must be >= 1");
  if (!(cfg_.timeout_s > 0)) throw std::invalid_argument("tacho: timeout_s must be > 0");
  timeout_samples_ = cfg_.timeout_s * fs_;
  if (cfg_.position_bits < 0 || cfg_.position_bits > 53)
    throw std::invalid_argument("tacho: position_bits must be in [0, 53]");
  if (cfg_.position_bits > 0) wrap_ = std::ldexp(1.0, cfg_.position_bits);
  history_.assign(static_cast<std::size_t>(cfg_.pulses_per_rev) + 1, 0.0);
}

void TachoDecoder::reset() {
  has_last_ = false;
  hist_pos_ = hist_count_ = 0;
  last_interval_ = 0.0;
  speed_ = kNaN;
  if (state_ != TachoState::lost) state_ = TachoState::acquiring;
}

double TachoDecoder::expected_interval() const {
  // Mean interval over the last revolution when it is known (uneven teeth average out), else the
  // last interval.
  const std::size_t ppr = static_cast<std::size_t>(cfg_.pulses_per_rev);
  if (hist_count_ == history_.size()) {
    const double oldest = history_[hist_pos_];  // the ring's next write slot holds the oldest
    return (last_ - oldest) / static_cast<double>(ppr);
  }
  return last_interval_;
}

void TachoDecoder::accept(double position, std::span<Pulse> out, std::size_t& n) {
  if (has_last_) last_interval_ = position - last_;
  last_ = position;
  has_last_ = true;
  history_[hist_pos_] = position;
  hist_pos_ = (hist_pos_ + 1) % history_.size();
  if (hist_count_ < history_.size()) ++hist_count_;
  out[n++] = Pulse{next_seq_++, position};
  ++counters_.accepted;
  activity_ = position;
  if (hist_count_ == history_.size()) {
    speed_ = fs_ / (position - history_[hist_pos_]);  // one revolution
  } else if (last_interval_ > 0) {
    speed_ = fs_ / (last_interval_ * cfg_.pulses_per_rev);
  }
  if (hist_count_ >= 2) state_ = TachoState::ok;
}

std::size_t TachoDecoder::push(double position, std::span<Pulse> out, std::uint64_t pulse_step) {
  ++counters_.raw;
  std::size_t n = 0;
  if (out.size() < max_emit()) throw std::invalid_argument("tacho: output span too small");
  if (!std::isfinite(position)) {
    ++counters_.non_finite;
    return 0;
  }
  if (wrap_ > 0) {
    // Into [0, 2^bits) (a signed 32-bit field reads negative past 2^31), then onto the running
    // count: a step back by more than half the range is the counter wrapping.
    double p = std::fmod(position, wrap_);
    if (p < 0) p += wrap_;
    position = wrap_base_ + p;
    if (std::isfinite(last_unwrapped_) && position < last_unwrapped_ - 0.5 * wrap_) {
      wrap_base_ += wrap_;
      position += wrap_;
      ++counters_.wraps;
    }
    last_unwrapped_ = position;
  }
  if (has_last_ && !(position > last_)) {
    ++counters_.backwards;
    return 0;
  }
  if (!has_last_) {
    if (state_ == TachoState::lost) state_ = TachoState::acquiring;
    accept(position, out, n);
    return n;
  }
  const double d = position - last_;
  if (pulse_step > 1 && pulse_step - 1 <= static_cast<std::uint64_t>(cfg_.max_missing)) {
    // The source numbered the pulses it did not time: put exactly those back.
    const double start = last_;
    const auto k = static_cast<double>(pulse_step);
    for (std::uint64_t j = 1; j < pulse_step; ++j) {
      accept(start + d * static_cast<double>(j) / k, out, n);
      ++counters_.interpolated;
    }
    accept(position, out, n);
    return n;
  }
  const double e = expected_interval();
  if (e <= 0) {  // second pulse ever: nothing to compare with yet
    accept(position, out, n);
    return n;
  }
  const double q = d / e;
  if (q < cfg_.double_pulse_ratio) {
    ++counters_.double_pulses;
    return 0;
  }
  if (q > cfg_.missing_pulse_ratio) {
    const auto k = static_cast<long long>(std::llround(q));
    if (k - 1 > cfg_.max_missing) {
      ++counters_.restarts;
      // A gap this long says nothing about the angle in between: start afresh, and skip the
      // sequence so a consumer sees the break (a revolution's worth more than the gap).
      next_seq_ += static_cast<std::uint64_t>(k) + static_cast<std::uint64_t>(cfg_.pulses_per_rev);
      next_seq_ -= next_seq_ % static_cast<std::uint64_t>(cfg_.pulses_per_rev);
      reset();
      accept(position, out, n);
      return n;
    }
    const double start = last_;
    for (long long j = 1; j < k; ++j) {
      accept(start + d * static_cast<double>(j) / static_cast<double>(k), out, n);
      ++counters_.interpolated;
    }
    accept(position, out, n);
    return n;
  }
  if (std::abs(q - 1.0) > cfg_.jitter_tolerance) ++counters_.jitter;
  accept(position, out, n);
  return n;
}

TachoState TachoDecoder::check(double now) {
  if (!std::isfinite(now)) return state_;
  clock_ = now;
  if (!std::isfinite(activity_)) activity_ = now;  // silence is counted from the first look
  if (now - activity_ > timeout_samples_) {
    if (state_ != TachoState::lost) {
      ++counters_.lost;
      state_ = TachoState::lost;
    }
    has_last_ = false;
    hist_pos_ = hist_count_ = 0;
    last_interval_ = 0.0;
    speed_ = kNaN;
    return state_;
  }
  if (state_ == TachoState::ok && has_last_ && now > last_) {
    // A slowing shaft: no pulse yet, so a revolution takes at least this long.
    const double bound = fs_ / ((now - last_) * cfg_.pulses_per_rev);
    if (bound < speed_) speed_ = bound;
  }
  return state_;
}

}  // namespace vibfuse::orders
