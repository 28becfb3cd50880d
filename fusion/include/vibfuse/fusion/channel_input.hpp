#pragma once
// The input side of a fusion::Channel: the one place that turns the two streams' blocks into
// the channel's sample indices and pairs them (docs/fusion.md, "Input side"). Pure computation,
// like the rest of fusion/: no threads, no I/O, no allocation after construction.
//
// Both sensors share one clock (the paper's hardware assumption), so low-rate sample k1 was taken
// at the same instant as high-rate sample r*k1. They are paired by index, never by arrival
// time. A gap in either stream (a jump in the indices) is counted without ever shifting later
// pairs; after a high-rate gap the denoiser's window is stale, so it is restarted. Degraded
// mode (the quartz silent for too long) is decided here too.
//
// Who meets the partners: a fuser that pairs by index itself (Channel::pairs_by_index(): the
// joint method, whose observation is the quartz-filtered piezo, and the two-stage window
// observation, whose piezo side is a window mean) gets each stream's samples as they come and
// every high-rate block whole. For the point observation the partner is one piezo sample, and
// this class meets it: a late low-rate sample finds it in a bounded ring of recent high-rate
// samples, an early one waits in a small pending ring, and process() is split at the partner so
// that sample r*k1 is corrected with the estimate that includes k1.
//
// A source restart may restart its sample clock at 0. Blocks flagged as a restart whose index
// goes backwards open a new "epoch": both streams are rebased onto fresh channel indices past
// everything seen, so the filter (whose drift model lives on the channel's time axis) keeps its
// state and the pairing stays exact. Backwards indices without that flag are bad input: the
// overlapping samples are dropped and counted.

#include <algorithm>
#include <cstdint>
#include <limits>
#include <span>
#include <vector>

#include "vibfuse/fusion/channel.hpp"

namespace vibfuse::fusion {

/// Counters of one channel's input side; owned and written by its thread only (plain integers;
/// the daemon's engine copies them into atomics for readers, docs/metrics.md names them).
struct InputCounters {
  std::uint64_t high_samples = 0;      ///< high-rate samples accepted
  std::uint64_t low_samples = 0;       ///< low-rate samples accepted
  std::uint64_t high_gaps = 0;         ///< jumps in the high-rate indices
  std::uint64_t high_gap_samples = 0;  ///< high-rate samples missing in those jumps
  std::uint64_t low_gaps = 0;          ///< jumps in the low-rate indices
  std::uint64_t low_gap_samples = 0;   ///< low-rate samples missing
  std::uint64_t paired = 0;            ///< low-rate updates applied
  std::uint64_t paired_late = 0;       ///< of which the partner came from the history ring
  std::uint64_t unpaired = 0;          ///< low samples whose partner was lost (gap or too late)
  std::uint64_t pending_overflow = 0;  ///< early low samples dropped because the ring was full
  std::uint64_t overlap_samples = 0;   ///< samples dropped: index went backwards, no restart
  std::uint64_t epochs = 0;            ///< sample-clock restarts absorbed
  std::uint64_t degraded_events = 0;   ///< transitions into degraded mode
};

/// Where the processed part of a high-rate block landed. Plain data.
struct InputResult {
  std::int64_t first_k2 = 0;  ///< channel index of the first processed sample
  std::uint32_t skip = 0;     ///< input samples dropped at the front (overlap)
  std::uint32_t count = 0;    ///< samples processed, written to out[0 .. count)
  bool gap_before = false;    ///< a gap or an epoch start precedes this block
  bool degraded = false;      ///< the channel is in degraded mode (no recent quartz pair)
};

/// Aligns one channel's two streams and drives a Fuser: fusion::Channel (ChannelInput), or a
/// test double with the same update_low / process / reset_denoiser members. Not thread-safe:
/// one owner thread (the daemon's fusion thread). No allocation after construction.
template <class Fuser>
class BasicChannelInput {
 public:
  /// For `f` (which it drives afterwards); `ratio` = r; `history_samples`: how far back
  /// (high-rate samples) a late low-rate sample can still be paired; `pending_capacity`: early
  /// low-rate samples kept; `degraded_after_high_samples`: degraded when the newest high-rate
  /// sample is this far past the last paired one. A fuser that pairs by index itself needs no
  /// history and no pending ring, so none is allocated (16 bytes per history sample: 4 MiB for
  /// 64 channels at 51.2 kHz with 50 ms).
  BasicChannelInput(const Fuser& f, int ratio, std::size_t history_samples,
                    std::size_t pending_capacity, std::int64_t degraded_after_high_samples)
      : r_(ratio), degraded_after_(degraded_after_high_samples) {
    const bool own_pairing = !pairs_by_index(f);
    std::size_t n = 1;
    while (own_pairing && n < std::max<std::size_t>(history_samples, 2)) n <<= 1;
    mask_ = n - 1;
    hist_val_.assign(n, 0.0);
    hist_tag_.assign(n, kNone);
    pending_.resize(own_pairing ? std::max<std::size_t>(pending_capacity, 1) : 1);
  }

  /// A block of low-rate samples x1 with stream indices first_index...; `restart`: the source
  /// says its sample clock may have restarted (acquisition::kBlockRestart).
  void push_low(std::int64_t first_index, std::span<const double> x1, bool restart, Fuser& f) {
    if (x1.empty()) return;
    std::int64_t k1 = first_index + base1_;
    std::size_t skip = 0;
    if (have_low_ && k1 < next_low_) {
      if (restart) {
        rebase_low(first_index);
        k1 = first_index + base1_;
      } else {
        skip = static_cast<std::size_t>(
            std::min<std::int64_t>(next_low_ - k1, static_cast<std::int64_t>(x1.size())));
        c_.overlap_samples += skip;
        k1 += static_cast<std::int64_t>(skip);
        if (skip == x1.size()) return;
      }
    }
    if (have_low_ && k1 > next_low_) {
      ++c_.low_gaps;
      c_.low_gap_samples += static_cast<std::uint64_t>(k1 - next_low_);
    }
    have_low_ = true;
    if (pairs_by_index(f)) {
      // The fuser pairs by index itself (the joint method): hand every sample over at once.
      for (std::size_t i = skip; i < x1.size(); ++i, ++k1) {
        f.update_low(k1, x1[i], std::numeric_limits<double>::quiet_NaN());
        ++c_.paired;
        last_paired_k2_ = std::max(last_paired_k2_, k1 * r_);
      }
      c_.low_samples += x1.size() - skip;
      next_low_ = k1;
      return;
    }
    for (std::size_t i = skip; i < x1.size(); ++i, ++k1) {
      const std::int64_t k2 = k1 * r_;
      if (have_high_ && k2 < next_high_) {
        const std::size_t slot = static_cast<std::size_t>(k2) & mask_;
        if (hist_tag_[slot] == k2) {
          f.update_low(k1, x1[i], hist_val_[slot]);
          ++c_.paired;
          ++c_.paired_late;
          last_paired_k2_ = std::max(last_paired_k2_, k2);
        } else {
          ++c_.unpaired;
        }
      } else {
        if (pending_size_ == pending_.size()) {
          pop_pending();
          ++c_.pending_overflow;
        }
        pending_[(pending_head_ + pending_size_) % pending_.size()] = Pending{k1, x1[i]};
        ++pending_size_;
      }
    }
    c_.low_samples += x1.size() - skip;
    next_low_ = k1;
  }

  /// A block of high-rate samples: corrected and denoised into out[0 .. result.count) (out
  /// holds at least x2.size() samples; it may alias x2), with the low-rate updates whose
  /// partners fall inside it applied at their exact positions. Samples dropped at the front
  /// (overlap) are result.skip; `restart` as for push_low.
  InputResult push_high(std::int64_t first_index, std::span<const double> x2, bool restart,
                        std::span<double> out, Fuser& f) {
    InputResult res;
    if (x2.empty()) return res;
    std::int64_t k2 = first_index + base2_;
    std::size_t skip = 0;
    if (have_high_ && k2 < next_high_) {
      if (restart) {
        rebase_high(first_index);
        k2 = first_index + base2_;
        res.gap_before = true;
        f.reset_denoiser();
      } else {
        skip = static_cast<std::size_t>(
            std::min<std::int64_t>(next_high_ - k2, static_cast<std::int64_t>(x2.size())));
        c_.overlap_samples += skip;
        k2 += static_cast<std::int64_t>(skip);
        res.skip = static_cast<std::uint32_t>(skip);
        if (skip == x2.size()) return res;
      }
    }
    if (!have_high_) {
      have_high_ = true;
      start_k2_ = k2;
      next_high_ = k2;
    }
    if (k2 > next_high_) {
      ++c_.high_gaps;
      c_.high_gap_samples += static_cast<std::uint64_t>(k2 - next_high_);
      res.gap_before = true;
      f.reset_denoiser();
    }
    const std::size_t n = x2.size() - skip;
    // The kept samples, and where they land: at the front of out, so the caller needs no move.
    const std::span<const double> in = x2.subspan(skip, n);
    const std::span<double> dst = out.subspan(0, n);
    const std::int64_t end = k2 + static_cast<std::int64_t>(n);
    std::size_t pos = 0;
    if (pairs_by_index(f)) {
      pos = n;  // no split: the fuser applies its low-rate updates where they belong
      f.process(k2, in, dst);
    }
    // Early low samples whose partner was in the gap can never be paired.
    while (pending_size_ > 0 && pending_[pending_head_].k1 * r_ < k2) {
      pop_pending();
      ++c_.unpaired;
    }
    for (std::size_t i = pos; i < n; ++i) {
      const std::int64_t k = k2 + static_cast<std::int64_t>(i);
      const std::size_t slot = static_cast<std::size_t>(k) & mask_;
      hist_tag_[slot] = k;
      hist_val_[slot] = in[i];
    }
    while (pos < n && pending_size_ > 0 && pending_[pending_head_].k1 * r_ < end) {
      const Pending p = pending_[pending_head_];
      pop_pending();
      const auto at = static_cast<std::size_t>(p.k1 * r_ - k2);
      if (at > pos) {
        f.process(k2 + static_cast<std::int64_t>(pos), in.subspan(pos, at - pos),
                  dst.subspan(pos, at - pos));
      }
      pos = at;
      // The partner was taken at the same instant; update first so it is corrected with the
      // estimate that includes it.
      f.update_low(p.k1, p.x1, in[at]);
      ++c_.paired;
      last_paired_k2_ = std::max(last_paired_k2_, p.k1 * r_);
    }
    if (pos < n) {
      f.process(k2 + static_cast<std::int64_t>(pos), in.subspan(pos, n - pos),
                dst.subspan(pos, n - pos));
    }
    next_high_ = end;
    c_.high_samples += n;

    const std::int64_t ref = last_paired_k2_ == kNone ? start_k2_ : last_paired_k2_;
    const bool now_degraded = (end - 1 - ref) > degraded_after_;
    if (now_degraded && !degraded_) ++c_.degraded_events;
    degraded_ = now_degraded;
    res.degraded = degraded_;
    res.first_k2 = k2;
    res.count = static_cast<std::uint32_t>(n);
    return res;
  }

  [[nodiscard]] bool degraded() const { return degraded_; }
  /// True when `f` pairs the two streams by index itself (Channel::pairs_by_index()): this
  /// class then only handles overlap, gaps, epochs and degraded mode, and hands every block
  /// over whole, without keeping a history of its own.
  static bool pairs_by_index(const Fuser& f) {
    if constexpr (requires { f.pairs_by_index(); }) {
      return f.pairs_by_index();
    } else {
      return false;
    }
  }
  [[nodiscard]] const InputCounters& counters() const { return c_; }
  [[nodiscard]] std::size_t pending() const { return pending_size_; }
  [[nodiscard]] int ratio() const { return r_; }

 private:
  static constexpr std::int64_t kNone = std::numeric_limits<std::int64_t>::min();
  struct Pending {
    std::int64_t k1 = 0;
    double x1 = 0.0;
  };

  void pop_pending() {
    pending_head_ = (pending_head_ + 1) % pending_.size();
    --pending_size_;
  }
  /// The first channel index of a new epoch: past everything seen on both streams, on a
  /// multiple of r so that low index k1 still pairs with high index r*k1.
  [[nodiscard]] std::int64_t next_epoch_base2() const {
    std::int64_t past = std::max(next_high_, next_low_ * r_);
    past = (past + r_ - 1) / r_ * r_;
    return past + r_;
  }
  void rebase_high(std::int64_t stream_first) {
    if (!epoch_open_) {
      epoch_base2_ = next_epoch_base2();
      epoch_open_ = true;
      ++c_.epochs;
    } else {
      epoch_open_ = false;  // the low stream opened it
    }
    // The new epoch's stream indices start from the shared clock's zero, so the base is the
    // epoch start itself, whatever index this first block carries.
    base2_ = epoch_base2_;
    next_high_ = stream_first + base2_;
  }
  void rebase_low(std::int64_t stream_first) {
    if (!epoch_open_) {
      epoch_base2_ = next_epoch_base2();
      epoch_open_ = true;
      ++c_.epochs;
    } else {
      epoch_open_ = false;
    }
    base1_ = epoch_base2_ / r_;
    next_low_ = stream_first + base1_;
  }

  int r_;
  std::int64_t degraded_after_;
  std::size_t mask_ = 0;
  std::vector<double> hist_val_;
  std::vector<std::int64_t> hist_tag_;
  std::vector<Pending> pending_;
  std::size_t pending_head_ = 0;
  std::size_t pending_size_ = 0;
  bool have_high_ = false;
  bool have_low_ = false;
  std::int64_t next_high_ = 0;  ///< channel index expected next on the high stream
  std::int64_t next_low_ = 0;   ///< channel index expected next on the low stream
  std::int64_t start_k2_ = 0;
  std::int64_t last_paired_k2_ = kNone;
  std::int64_t base2_ = 0;  ///< channel index = stream index + base (high stream)
  std::int64_t base1_ = 0;  ///< same for the low stream (base2_ / r once rebased)
  std::int64_t epoch_base2_ = 0;
  bool epoch_open_ = false;  ///< one stream rebased, the other not yet
  bool degraded_ = false;
  InputCounters c_;
};

/// The production input side: the one a daemon channel runs in front of its fusion::Channel.
/// Instantiated once in fusion/ (channel_input.cpp, built with fusion's optimisation).
using ChannelInput = BasicChannelInput<Channel>;
extern template class BasicChannelInput<Channel>;

}  // namespace vibfuse::fusion
