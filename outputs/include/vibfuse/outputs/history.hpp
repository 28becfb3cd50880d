#pragma once
// The shared sample history: the last few seconds of every channel's fused signal, float32,
// written once (by the fusion thread in the daemon) and read by the publishers that look back in
// time (the recorder's pre-trigger, the stream's waveforms) instead of each keeping its own copy
// of the same samples (issue 14: 3 s of 64 channels at 51.2 kHz is 38 MiB per copy).
//
// Lock-free, one writer, any number of readers, no allocation after construction. Readers address
// samples by their high-rate sample index (FusedBlock::first_index + i) and never stop the writer:
// a read whose samples the writer overwrote while it copied (the reader fell more than the ring's
// length behind) fails and is counted in lost_reads(). The writer announces the ring positions it
// is about to overwrite before writing them (a release fence), the reader checks after its copy
// (an acquire fence): the seqlock of H.-J. Boehm, "Can seqlocks get along with programming
// language memory models?" (MSPC 2012), with the monotonic ring position as the sequence. The
// samples themselves are relaxed atomics (std::atomic_ref), which compile to plain loads and
// stores.

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

namespace vibfuse::outputs {

/// Last `capacity` fused samples (m/s^2, float32) of each channel, indexed by sample index.
/// Thread-safety: write() and reset() from one thread (the writer) only; the readers (end(),
/// begin(), read(), counters) from any thread, concurrently with the writer.
class SampleHistory {
 public:
  /// One capacity (samples) per channel, indexed by ChannelInfo::id; 0 keeps nothing for it.
  explicit SampleHistory(const std::vector<std::size_t>& capacity_samples)
      : ch_(capacity_samples.size()) {
    for (std::size_t c = 0; c < ch_.size(); ++c) {
      ch_[c].cap = capacity_samples[c];
      // Not zeroed: no slot is read before it is written, and untouched pages cost no memory
      // (a publisher that makes its own history and then gets the daemon's never touches it).
      ch_[c].data = std::make_unique_for_overwrite<float[]>(std::max<std::size_t>(1, ch_[c].cap));
    }
  }

  [[nodiscard]] std::size_t channels() const { return ch_.size(); }
  [[nodiscard]] std::size_t capacity(std::uint32_t channel) const {
    return channel < ch_.size() ? ch_[channel].cap : 0;
  }

  /// Writer: appends x[0..n) as samples first_index.. of `channel`. A block that does not follow
  /// the previous one (a gap, or a restart at an earlier index) starts a new contiguous run: what
  /// came before it is no longer readable. Unknown channels and empty blocks are ignored.
  void write(std::uint32_t channel, std::int64_t first_index, const double* x, std::size_t n) {
    if (channel >= ch_.size() || n == 0 || ch_[channel].cap == 0) return;
    Ch& c = ch_[channel];
    const std::int64_t w = c.written.load(std::memory_order_relaxed);
    if (first_index != c.end.load(std::memory_order_relaxed) ||
        c.begin.load(std::memory_order_relaxed) == kNone) {
      // A new run, under the run seqlock: it continues the ring where the last one stopped.
      const std::uint64_t g = c.gen.load(std::memory_order_relaxed);
      c.gen.store(g + 1, std::memory_order_relaxed);
      std::atomic_thread_fence(std::memory_order_release);
      c.offset.store(w - first_index, std::memory_order_relaxed);
      c.begin.store(first_index, std::memory_order_relaxed);
      c.end.store(first_index, std::memory_order_relaxed);
      c.gen.store(g + 2, std::memory_order_release);
    }
    // Announce the overwrite before doing it: ring positions before w + n - cap are about to go.
    c.written.store(w + static_cast<std::int64_t>(n), std::memory_order_relaxed);
    std::atomic_thread_fence(std::memory_order_release);
    // A block longer than the ring keeps only its newest cap samples.
    const std::size_t skip = n > c.cap ? n - c.cap : 0;
    std::size_t at = slot(c, w + static_cast<std::int64_t>(skip));
    for (std::size_t i = skip; i < n; ++i) {
      std::atomic_ref<float>(c.data[at]).store(static_cast<float>(x[i]), std::memory_order_relaxed);
      at = at + 1 == c.cap ? 0 : at + 1;
    }
    c.end.store(first_index + static_cast<std::int64_t>(n), std::memory_order_release);
  }

  /// Index after the newest readable sample of `channel` (0 before the first write).
  [[nodiscard]] std::int64_t end(std::uint32_t channel) const {
    return channel < ch_.size() ? ch_[channel].end.load(std::memory_order_acquire) : 0;
  }
  /// Oldest readable index of `channel`: the start of the current run, or end - capacity.
  /// (A snapshot: with the writer running, the oldest samples may go at any moment.)
  [[nodiscard]] std::int64_t begin(std::uint32_t channel) const {
    if (channel >= ch_.size()) return 0;
    const Ch& c = ch_[channel];
    const std::int64_t e = c.end.load(std::memory_order_acquire);
    const std::int64_t b = c.begin.load(std::memory_order_relaxed);
    if (b == kNone) return e;
    return std::clamp(e - static_cast<std::int64_t>(c.cap), b, e);
  }

  /// Copies samples [from, from + n) of `channel` into out[0..n). False, and counted in
  /// lost_reads(), when any of them is not (or no longer) in the ring: not written yet, before
  /// the current run, or overwritten before the copy finished.
  bool read(std::uint32_t channel, std::int64_t from, std::size_t n, float* out) const {
    if (n == 0) return true;
    if (channel >= ch_.size()) return lost();
    const Ch& c = ch_[channel];
    const std::uint64_t g1 = c.gen.load(std::memory_order_acquire);
    if ((g1 & 1U) != 0) return lost();  // a new run is being set up this instant
    const std::int64_t e = c.end.load(std::memory_order_acquire);
    const std::int64_t b = c.begin.load(std::memory_order_relaxed);
    const std::int64_t off = c.offset.load(std::memory_order_relaxed);
    const auto to = from + static_cast<std::int64_t>(n);
    const auto cap = static_cast<std::int64_t>(c.cap);
    if (b == kNone || from < b || to > e || from < e - cap) return lost();
    const std::int64_t w = from + off;
    std::size_t at = slot(c, w);
    for (std::size_t i = 0; i < n; ++i) {
      out[i] = std::atomic_ref<float>(c.data[at]).load(std::memory_order_relaxed);
      at = at + 1 == c.cap ? 0 : at + 1;
    }
    std::atomic_thread_fence(std::memory_order_acquire);
    // Had the writer begun a new run, or announced an overwrite of a position read, it shows.
    if (c.gen.load(std::memory_order_relaxed) != g1 ||
        w < c.written.load(std::memory_order_relaxed) - cap) {
      return lost();
    }
    return true;
  }

  /// Reads that failed (the reader asked for samples the ring no longer or not yet held).
  [[nodiscard]] std::uint64_t lost_reads() const { return lost_.load(std::memory_order_relaxed); }

 private:
  static constexpr std::int64_t kNone = std::numeric_limits<std::int64_t>::min();
  struct Ch {
    std::size_t cap = 0;
    std::unique_ptr<float[]> data;
    // Ring positions count every sample ever written (monotonic, so an overwrite is always
    // announced by `written`, across runs too); sample index i of the current run sits at ring
    // position i + offset, slot (i + offset) % cap.
    std::atomic<std::int64_t> written{0};    // ring positions written or being written
    std::atomic<std::int64_t> end{0};        // sample index after the newest written sample
    std::atomic<std::int64_t> begin{kNone};  // first sample index of the current run; kNone: none
    std::atomic<std::int64_t> offset{0};     // ring position - sample index, current run
    std::atomic<std::uint64_t> gen{0};       // run seqlock: odd while a new run is set up
  };
  static std::size_t slot(const Ch& c, std::int64_t position) {
    return static_cast<std::size_t>(position % static_cast<std::int64_t>(c.cap));
  }
  bool lost() const {
    lost_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  std::vector<Ch> ch_;
  mutable std::atomic<std::uint64_t> lost_{0};
};

}  // namespace vibfuse::outputs
