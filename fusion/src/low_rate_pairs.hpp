#pragma once
// The low-rate side of the drift observation, shared by the two-stage channel's window mode and
// the joint method: quartz samples and high-rate observations (a window mean or a point value)
// kept by low-rate index k1 in tagged rings, and their pairing by index. The gap checks live
// here once: an instant is observed only when every sample it needs carries its own tag.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "vibfuse/fusion/quartz_aided.hpp"

namespace vibfuse::fusion::detail {

/// Pairs quartz samples with high-rate observations of the same k1; a window observation also
/// needs the quartz neighbours k1 - 1 and k1 + 1 (the 3-tap quartz filter [a, 1 - 2a, a] that
/// matches the window's response). Not thread-safe: one owner. Allocates at construction only.
class LowRatePairs {
 public:
  LowRatePairs() = default;  ///< empty: constructed for real once the observation is known
  /// ring: entries per ring (a power of two; how far the two streams may run apart, low-rate
  /// samples). window: a window observation (else a point one); quartz_tap: its a.
  LowRatePairs(std::size_t ring, bool window, double quartz_tap)
      : mask_(ring - 1),
        window_(window),
        tap_(quartz_tap),
        x1_val_(ring, 0.0),
        obs_val_(ring, 0.0),
        x1_tag_(ring, kNone),
        obs_tag_(ring, kNone) {}

  /// Stores quartz sample k1. False (the caller counts it rejected) when it is not finite or
  /// not newer than the newest one stored.
  bool add_quartz(std::int64_t k1, double x1) {
    if (!std::isfinite(x1) || (have_x1_ && k1 <= newest_x1_)) return false;
    const std::size_t slot = at(k1);
    x1_val_[slot] = x1;
    x1_tag_[slot] = k1;
    newest_x1_ = k1;
    have_x1_ = true;
    return true;
  }

  /// Stores the high-rate observation of instant k1 (the newest one).
  void add_observation(std::int64_t k1, double value) {
    const std::size_t slot = at(k1);
    obs_val_[slot] = value;
    obs_tag_[slot] = k1;
    newest_obs_ = k1;
    have_obs_ = true;
  }

  /// Calls f(k1, dx) for each instant that became observable since the last call, oldest
  /// first, dx = observation - quartz (3-tap filtered for a window). An instant with any of its
  /// samples missing (a gap in either stream) is skipped, never waited for again.
  template <class F>
  void pair(F&& f) {
    if (!have_x1_ || !have_obs_) return;
    const std::int64_t mq = window_ ? 1 : 0;  // quartz neighbours an observation needs
    const std::int64_t last = std::min(newest_x1_ - mq, newest_obs_);
    const std::int64_t oldest =
        std::max(newest_x1_, newest_obs_) - static_cast<std::int64_t>(mask_ + 1) + 2;
    next_ = std::max(next_, oldest);
    for (; next_ <= last; ++next_) {
      const std::int64_t k = next_;
      if (obs_tag_[at(k)] != k || x1_tag_[at(k)] != k) continue;
      double q = x1_val_[at(k)];
      if (window_) {
        if (x1_tag_[at(k - 1)] != k - 1 || x1_tag_[at(k + 1)] != k + 1) continue;
        q = tap_ * x1_val_[at(k - 1)] + (1.0 - 2.0 * tap_) * q + tap_ * x1_val_[at(k + 1)];
      }
      f(k, obs_val_[at(k)] - q);
    }
  }

  /// Forgets everything stored (a new sample clock).
  void clear() {
    std::fill(x1_tag_.begin(), x1_tag_.end(), kNone);
    std::fill(obs_tag_.begin(), obs_tag_.end(), kNone);
    have_x1_ = have_obs_ = false;
    next_ = 0;
  }

  /// The quartz ring, for readers that take quartz samples by index (the band-limited
  /// denoiser). Valid while this object lives.
  [[nodiscard]] QuartzView quartz() const { return {x1_val_.data(), x1_tag_.data(), mask_}; }

 private:
  static constexpr std::int64_t kNone = std::numeric_limits<std::int64_t>::min();
  [[nodiscard]] std::size_t at(std::int64_t k1) const {
    return static_cast<std::size_t>(k1) & mask_;
  }

  std::size_t mask_ = 0;
  bool window_ = false;
  double tap_ = 0.0;
  std::vector<double> x1_val_, obs_val_;
  std::vector<std::int64_t> x1_tag_, obs_tag_;
  std::int64_t newest_x1_ = 0, newest_obs_ = 0;
  std::int64_t next_ = 0;  ///< next k1 to try to pair
  bool have_x1_ = false, have_obs_ = false;
};

}  // namespace vibfuse::fusion::detail
