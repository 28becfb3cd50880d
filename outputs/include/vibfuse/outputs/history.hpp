#pragma once
// The shared sample history: the last few seconds of every channel's fused signal, written once
// (by the fusion thread in the daemon) and read by the publishers that look back in time (the
// recorder's pre-trigger, the monitoring windows, the stream's waveforms, the header-only rings)
// instead of each keeping its own copy of the same samples (issue 14).
//
// Storage: 16-bit block floating point (BFP), ~2.02 bytes a sample instead of float32's 4 (3 s of
// 64 channels at 51.2 kHz: 19.9 MiB instead of 39.3). The ring is cut into blocks of kBlock = 64
// ring positions (aligned to the monotonic ring position, so runs and gaps do not matter). A
// complete block is stored (bfp.hpp) as one int8 exponent e and 64 int16 q = round(x * 2^(14-e)):
// with peak = the largest |x| of the block's finite samples, e = max(-127, floor(log2 peak)), so
// that peak * 2^(14-e) < 2^15; q is clamped to +-32767 and read back as q * 2^(e-14), exactly in
// float32. Read back, every finite sample x (x the float32 of the written double) is within
//     |x' - x| <= max(peak / 32767.5, 2^-142)
// of its value: half a step (2^(e-15) <= peak * 2^-15) where no clamp applies, under one step
// where a sample within half a step of 2^(e+1) is clamped (peak >= 32767.5 steps then); 2^-142
// is the floor for blocks whose peak is below 2^-126 (float32 denormals: step 2^-141). So the
// error is at most 2^-15 (1 + 2^-16) of the block's peak, -90 dB: docs/recorder.md compares it
// with a sensor's noise floor. Zero reads back as exactly +0. A non-finite sample (NaN, +-inf)
// reads back as NaN (code -32768) and does not enter its block's peak. The newest, incomplete
// block is kept in float32 (a tail of kBlock slots per channel), so the last up to 63 samples
// read back as their float32 values; a block is encoded when its last sample is written.
//
// Lock-free, one writer, any number of readers, no allocation after construction. Readers address
// samples by their high-rate sample index (FusedBlock::first_index + i) and never stop the writer:
// a read whose samples the writer overwrote while it copied (the reader fell more than the ring's
// length behind) fails and is counted in lost_reads(). The writer announces the ring positions it
// is about to overwrite before writing them (a release fence), the reader checks after its copy
// (an acquire fence): the seqlock of H.-J. Boehm, "Can seqlocks get along with programming
// language memory models?" (MSPC 2012), with the monotonic ring position as the sequence. The
// writer announces one BFP block at a time (`written` never runs more than to the end of the block
// being written), encodes a completed block from the tail and then publishes `encoded` (release):
// a reader takes positions below `encoded` from the encoded ring and the rest from the tail, and
// checks after its copy that none was overwritten (encoded ring: position >= written - capacity;
// tail: position >= written - kBlock). A tail read that failed because the block was encoded and
// the tail reused meanwhile retries once, from the encoded ring, before it counts as lost. All
// sample, exponent and tail accesses are relaxed atomics (std::atomic_ref): plain loads and stores.
// (Over 200 lines: the writer, the reader and the encoding are one seqlock and read together.)

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include "vibfuse/outputs/bfp.hpp"

namespace vibfuse::outputs {

/// Last `capacity` fused samples (m/s^2, 16-bit block floating point, error bound above) of each
/// channel, indexed by sample index.
/// Thread-safety: write() from one thread (the writer) only; the readers (end(), begin(), read(),
/// counters) from any thread, concurrently with the writer.
class SampleHistory {
 public:
  /// Ring positions per BFP block (one exponent each): 1.25 ms at 51.2 kHz.
  static constexpr std::size_t kBlock = bfp::kBlock;

  /// One capacity (samples) per channel, indexed by ChannelInfo::id; 0 keeps nothing for it.
  explicit SampleHistory(const std::vector<std::size_t>& capacity_samples)
      : ch_(capacity_samples.size()) {
    for (std::size_t c = 0; c < ch_.size(); ++c) {
      Ch& h = ch_[c];
      h.cap = capacity_samples[c];
      if (h.cap == 0) continue;
      h.ring = (h.cap + kBlock - 1) / kBlock * kBlock;
      // Not zeroed: no slot is read before it is written, and untouched pages cost no memory
      // (a publisher that makes its own history and then gets the daemon's never touches it).
      h.q = std::make_unique_for_overwrite<std::int16_t[]>(h.ring);
      h.exp = std::make_unique_for_overwrite<std::int8_t[]>(h.ring / kBlock);
      h.tail = std::make_unique_for_overwrite<float[]>(kBlock);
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
    std::int64_t w = c.written.load(std::memory_order_relaxed);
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
    // One BFP block at a time (a block longer than the ring laps it; only its newest cap samples
    // stay readable). Every position written is written, so a completed block has no stale slot.
    std::size_t i = 0;
    while (i < n) {
      const std::int64_t block_end = (w / kB + 1) * kB;
      const auto m = static_cast<std::size_t>(
          std::min<std::int64_t>(block_end - w, static_cast<std::int64_t>(n - i)));
      // Announce the overwrite before doing it: ring positions before w + m - kBlock (tail) and
      // w + m - cap (encoded ring) are about to go. Release: a reader that sees this also sees
      // the `encoded` of the block before.
      c.written.store(w + static_cast<std::int64_t>(m), std::memory_order_release);
      std::atomic_thread_fence(std::memory_order_release);
      auto at = static_cast<std::size_t>(w % kB);
      for (std::size_t k = 0; k < m; ++k, ++at) {
        std::atomic_ref<float>(c.tail[at])
            .store(static_cast<float>(x[i + k]), std::memory_order_relaxed);
      }
      i += m;
      w += static_cast<std::int64_t>(m);
      if (w == block_end) {
        encode(c, block_end - kB);
        c.encoded.store(block_end, std::memory_order_release);
      }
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

  /// Copies samples [from, from + n) of `channel` into out[0..n) (decoded: see the error bound
  /// at the top). False, and counted in lost_reads(), when any of them is not (or no longer) in
  /// the ring: not written yet, before the current run, or overwritten before the copy finished.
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
    const std::int64_t w = from + off;  // ring positions [w, w + n)
    for (int attempt = 0; attempt < 2; ++attempt) {
      // Positions before `split` come from the encoded ring, the rest from the tail.
      const std::int64_t split = std::clamp(c.encoded.load(std::memory_order_acquire), w,
                                            w + static_cast<std::int64_t>(n));
      const auto in_ring = static_cast<std::size_t>(split - w);
      decode(c, w, in_ring, out);
      for (std::size_t i = in_ring; i < n; ++i) {
        const auto at = static_cast<std::size_t>((w + static_cast<std::int64_t>(i)) % kB);
        out[i] = std::atomic_ref<float>(c.tail[at]).load(std::memory_order_relaxed);
      }
      if (after_copy_ != nullptr) after_copy_(after_copy_ctx_);
      std::atomic_thread_fence(std::memory_order_acquire);
      // Had the writer begun a new run, or announced an overwrite of a position read, it shows.
      const std::int64_t wr = c.written.load(std::memory_order_acquire);
      if (c.gen.load(std::memory_order_relaxed) != g1 || w < wr - cap) return lost();
      if (in_ring == n || split >= wr - kB) return true;
      // The tail moved on to the next block: the positions read from it are encoded now.
    }
    return lost();
  }

  /// Reads that failed (the reader asked for samples the ring no longer or not yet held).
  [[nodiscard]] std::uint64_t lost_reads() const { return lost_.load(std::memory_order_relaxed); }

 private:
  friend struct SampleHistoryTestAccess;  // tests/outputs: a write between copy and check
  static constexpr std::int64_t kNone = std::numeric_limits<std::int64_t>::min();
  static constexpr auto kB = static_cast<std::int64_t>(kBlock);
  struct Ch {
    std::size_t cap = 0;                 // readable samples, as constructed
    std::size_t ring = 0;                // encoded ring positions: cap rounded up to whole blocks
    std::unique_ptr<std::int16_t[]> q;   // ring: q of position p at p % ring
    std::unique_ptr<std::int8_t[]> exp;  // ring / kBlock: exponent of the block at p % ring
    std::unique_ptr<float[]> tail;       // kBlock: float32 of position p at p % kBlock
    // Ring positions count every sample ever written (monotonic, so an overwrite is always
    // announced by `written`, across runs too); sample index i of the current run sits at ring
    // position i + offset.
    std::atomic<std::int64_t> written{0};    // ring positions written or being written
    std::atomic<std::int64_t> encoded{0};    // positions below this are in the encoded ring
    std::atomic<std::int64_t> end{0};        // sample index after the newest written sample
    std::atomic<std::int64_t> begin{kNone};  // first sample index of the current run; kNone: none
    std::atomic<std::int64_t> offset{0};     // ring position - sample index, current run
    std::atomic<std::uint64_t> gen{0};       // run seqlock: odd while a new run is set up
  };

  // Writer: the tail's completed block (ring positions [first, first + kBlock)) into the ring.
  static void encode(Ch& c, std::int64_t first) {
    // Through atomic_ref like every access to the tail: readers' atomic_refs to it may exist.
    float x[kBlock];
    for (std::size_t k = 0; k < kBlock; ++k) {
      x[k] = std::atomic_ref<float>(c.tail[k]).load(std::memory_order_relaxed);
    }
    std::int16_t q[kBlock];
    const std::int8_t e = bfp::encode(x, q);
    const auto at = static_cast<std::size_t>(first % static_cast<std::int64_t>(c.ring));
    std::atomic_ref<std::int8_t>(c.exp[at / kBlock]).store(e, std::memory_order_relaxed);
    for (std::size_t k = 0; k < kBlock; ++k) {
      std::atomic_ref<std::int16_t>(c.q[at + k]).store(q[k], std::memory_order_relaxed);
    }
  }

  // Reader: encoded ring positions [first, first + n) into out[0..n), block by block.
  static void decode(const Ch& c, std::int64_t first, std::size_t n, float* out) {
    const auto ring = static_cast<std::int64_t>(c.ring);
    std::size_t i = 0;
    while (i < n) {
      const auto at = static_cast<std::size_t>((first + static_cast<std::int64_t>(i)) % ring);
      const std::size_t m = std::min(n - i, kBlock - at % kBlock);
      const int e =
          std::atomic_ref<std::int8_t>(c.exp[at / kBlock]).load(std::memory_order_relaxed);
      const float step = bfp::step(e);
      for (std::size_t k = 0; k < m; ++k) {
        out[i + k] = bfp::decode(
            std::atomic_ref<std::int16_t>(c.q[at + k]).load(std::memory_order_relaxed), step);
      }
      i += m;
    }
  }

  bool lost() const {
    lost_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  std::vector<Ch> ch_;
  mutable std::atomic<std::uint64_t> lost_{0};
  // Tests only: called in read() between the copy and its check, so a test can make the writer
  // overwrite what a read copied at exactly that point, deterministically, on one thread.
  void (*after_copy_)(void*) = nullptr;
  void* after_copy_ctx_ = nullptr;
};

}  // namespace vibfuse::outputs
