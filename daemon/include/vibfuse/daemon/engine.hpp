#pragma once
// The fusion engine: one thread that hands every channel's stream blocks to its
// fusion::ChannelInput (which pairs them and drives the fusion::Channel) block by block, and hands
// each fused block to every publisher's own SPSC ring. It never blocks, never allocates and never
// logs while running; everything it knows is published through relaxed atomics (ChannelStatus,
// EngineStatus) that the daemon's housekeeping thread turns into metrics, log lines and watchdog
// pings.

#include <boost/lockfree/spsc_queue.hpp>

#include <algorithm>
#include <array>
#include <atomic>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "vibfuse/acquisition/block.hpp"
#include "vibfuse/daemon/process_link.hpp"
#include "vibfuse/daemon/tacho_link.hpp"
#include "vibfuse/fusion/channel.hpp"
#include "vibfuse/fusion/channel_input.hpp"
#include "vibfuse/metrics/series.hpp"
#include "vibfuse/outputs/publisher.hpp"

namespace vibfuse::daemon {

/// Live values of one channel, written by the fusion thread and read by any thread (relaxed
/// atomics: each value is consistent on its own, the set is not a snapshot).
struct ChannelStatus {
  std::atomic<double> drift{0.0};           ///< m/s^2
  std::atomic<double> drift_rate{0.0};      ///< m/s^3
  std::atomic<double> innovation_rms{0.0};  ///< m/s^2
  /// Estimated white-noise density of each sensor, (m/s^2)/sqrt(Hz); NaN until estimated.
  std::atomic<double> noise_piezo{std::numeric_limits<double>::quiet_NaN()};
  std::atomic<double> noise_quartz{std::numeric_limits<double>::quiet_NaN()};
  std::atomic<double> fused_rms{0.0};      ///< over the last complete window, m/s^2
  std::atomic<double> fused_peak{0.0};     ///< max |x| over the last complete window, m/s^2
  std::atomic<std::uint64_t> windows{0};   ///< complete windows so far
  std::atomic<std::uint64_t> high_in{0};   ///< high-rate samples received
  std::atomic<std::uint64_t> low_in{0};    ///< low-rate samples received
  std::atomic<std::uint64_t> fused{0};     ///< samples fused and output
  std::atomic<std::uint64_t> rejected{0};  ///< non-finite inputs rejected by the filter
  std::atomic<std::uint64_t> lag_lost{0};  ///< lagged samples lost at a piezo gap (fusion)
  std::atomic<std::uint64_t> overlap{0};   ///< samples dropped: index went backwards
  std::atomic<std::uint64_t> unpaired{0};  ///< low samples whose partner was lost
  std::atomic<std::uint64_t> high_gaps{0};
  std::atomic<std::uint64_t> high_gap_samples{0};
  std::atomic<std::uint64_t> low_gaps{0};
  std::atomic<std::uint64_t> low_gap_samples{0};
  std::atomic<std::uint64_t> low_updates{0};
  std::atomic<std::uint64_t> epochs{0};
  std::atomic<std::uint64_t> degraded_events{0};
  std::atomic<int> degraded{0};
};

/// Series a channel declares over its ChannelStatus (docs/metrics.md, "Channels"); the exporter
/// binding adds the labels `channel` and the channel's static labels. `s` must outlive the
/// table's binding.
inline constexpr std::size_t kChannelSeries = 21;
void declare_series(metrics::SeriesTable& t, const ChannelStatus& s);

/// The filter state of one channel: what a reload keeps when the channel's settings did not
/// change. Owned by one thread at a time (the fusion thread while running).
struct ChannelState {
  ChannelState(const fusion::ChannelParams& p, std::size_t history_samples,
               std::int64_t degraded_after_high_samples);
  fusion::Channel channel;
  fusion::ChannelInput input;  ///< pairs the two streams and drives `channel`
};

/// Everything the engine needs for one channel. The queues belong to the daemon and must outlive
/// the engine. Not thread-safe; handed to the engine before start().
struct EngineChannel {
  outputs::ChannelInfo info;
  std::unique_ptr<ChannelState> state;
  acquisition::StreamQueue* high = nullptr;
  acquisition::StreamQueue* low = nullptr;
  std::uint64_t window_samples = 1;  ///< samples per RMS/peak window
  std::shared_ptr<ChannelStatus> status = std::make_shared<ChannelStatus>();
  /// The channel's tacho (shared with the other channels of the shaft); null without one.
  std::shared_ptr<TachoLink> tacho;
  std::uint64_t tacho_cursor = 0;  ///< fusion thread: next pulse of `tacho` to hand on
  /// The channel's process-value stream (shared with the other channels naming it); null
  /// without one.
  std::shared_ptr<ProcessLink> process;
  // Fusion-thread working state.
  double win_sum_sq = 0.0;
  double win_peak = 0.0;
  std::uint64_t win_n = 0;
  outputs::FusedBlock scratch;
};

/// One publisher's ring of fused blocks: the fusion thread pushes (dropping and counting when
/// full), the publisher's thread reads through PublisherContext::next. Built with the daemon's
/// shared history (for a PublisherDescriptor::float32_samples type), it keeps block headers only
/// and next() reads each block's samples back from the history, which the fusion thread wrote
/// before the push; a block whose samples the history no longer holds (the publisher fell further
/// behind than the history is long) is dropped and counted like a full ring's.
/// SPSC: one producer (fusion thread), one consumer (the publisher thread); counters readable
/// from any thread.
class FusedRing {
 public:
  explicit FusedRing(std::size_t capacity, const outputs::SampleHistory* samples_from = nullptr)
      : history_(samples_from), capacity_(capacity) {
    if (history_ != nullptr) {
      headers_ = std::make_unique<boost::lockfree::spsc_queue<outputs::FusedBlockHeader>>(capacity);
      out_ = std::make_unique<outputs::FusedBlock>();
    } else {
      blocks_ = std::make_unique<boost::lockfree::spsc_queue<outputs::FusedBlock>>(capacity);
    }
  }
  /// Producer side. Never blocks.
  bool push(const outputs::FusedBlock& b) {
    const bool ok = headers_ ? headers_->push(b) : blocks_->push(b);
    (ok ? pushed_ : dropped_).fetch_add(1, std::memory_order_relaxed);
    return ok;
  }
  /// Consumer side, with PublisherContext::next semantics: the returned block stays valid until
  /// the following call.
  const outputs::FusedBlock* next() {
    if (!headers_) {
      if (held_) {
        blocks_->pop();
        held_ = false;
      }
      if (blocks_->read_available() == 0) return nullptr;
      held_ = true;
      return &blocks_->front();
    }
    while (headers_->read_available() != 0) {
      static_cast<outputs::FusedBlockHeader&>(*out_) = headers_->front();
      headers_->pop();
      const std::uint32_t n = std::min<std::uint32_t>(out_->count, acquisition::kBlockCapacity);
      if (history_->read(out_->channel, out_->first_index, n, f32_.data())) {
        std::copy_n(f32_.data(), n, out_->samples.data());
        return out_.get();
      }
      dropped_.fetch_add(1, std::memory_order_relaxed);
    }
    return nullptr;
  }
  [[nodiscard]] bool empty() const { return fill() == 0; }
  [[nodiscard]] std::size_t fill() const {
    return headers_ ? headers_->read_available() : blocks_->read_available();
  }
  /// fill() over the capacity, 0..1 (the metric vibfuse_publisher_queue_fill_ratio).
  [[nodiscard]] double fill_ratio() const {
    return static_cast<double>(fill()) / static_cast<double>(std::max<std::size_t>(1, capacity_));
  }
  /// True when the ring keeps headers only (samples from the shared history).
  [[nodiscard]] bool headers_only() const { return headers_ != nullptr; }
  [[nodiscard]] std::uint64_t pushed() const { return pushed_.load(std::memory_order_relaxed); }
  [[nodiscard]] std::uint64_t dropped() const { return dropped_.load(std::memory_order_relaxed); }

 private:
  const outputs::SampleHistory* history_;  // null: the ring keeps whole blocks
  std::size_t capacity_;                   // blocks
  std::unique_ptr<boost::lockfree::spsc_queue<outputs::FusedBlock>> blocks_;
  std::unique_ptr<boost::lockfree::spsc_queue<outputs::FusedBlockHeader>> headers_;
  // Consumer-only: the block handed out last (header mode) and the history's float32 copy.
  std::unique_ptr<outputs::FusedBlock> out_;
  std::array<float, acquisition::kBlockCapacity> f32_{};
  bool held_ = false;
  std::atomic<std::uint64_t> pushed_{0};
  std::atomic<std::uint64_t> dropped_{0};
};

/// Engine-wide live values. Written by the fusion thread, read by any thread.
struct EngineStatus {
  std::atomic<std::uint64_t> heartbeat{0};  ///< bumped every loop pass
  std::atomic<std::uint64_t> blocks{0};     ///< high-rate blocks fused
  /// Per-block fusion time histogram: counts of blocks whose processing took <= bound.
  static constexpr std::array<double, 8> kBucketBounds{1e-6, 5e-6, 1e-5, 5e-5,
                                                       1e-4, 5e-4, 1e-3, 1e-2};  ///< seconds
  std::array<std::atomic<std::uint64_t>, kBucketBounds.size() + 1> buckets{};    ///< last = +Inf
  std::atomic<double> time_sum_s{0.0};  ///< sum of per-block fusion times, s
  /// acquisition -> fused delay of the newest block (fused_time - time of its last sample), s.
  std::atomic<double> last_delay_s{0.0};
};

/// Runs the fusion thread. Thread-safety: start()/stop()/take_channels() from one controlling
/// thread; status() and the channels' status objects from any thread.
class Engine {
 public:
  /// `bell`: rung by the stream queues' producers (StreamQueue::set_doorbell); the idle thread
  /// sleeps on it instead of polling, and each pass visits only the channels whose queues rang
  /// (its ready set; the first pass visits all). Null: it polls every 200 us and every pass
  /// visits every channel (tests driving the engine).
  Engine(std::vector<EngineChannel> channels, std::vector<FusedRing*> sinks,
         acquisition::Doorbell* bell = nullptr);
  ~Engine();
  Engine(const Engine&) = delete;
  Engine& operator=(const Engine&) = delete;

  void start();
  /// Drains what the queues hold, then stops and joins the thread.
  void stop();
  /// After stop(): gives the channels (with their filter state) back, for a reload.
  std::vector<EngineChannel> take_channels();

  /// One pass over every channel (what the thread runs in a loop); returns true if it did work.
  /// Public for tests that drive the engine without its thread.
  bool run_once();

  [[nodiscard]] const EngineStatus& status() const { return status_; }
  [[nodiscard]] const std::vector<EngineChannel>& channels() const { return channels_; }
  /// The shared sample history this thread writes every fused block into (after the rings), or
  /// null for none. Set before start(); it must outlive the engine (outputs/history.hpp).
  void set_history(outputs::SampleHistory* h) { history_ = h; }

  /// Test hook (watchdog tests): from the next pass on, the fusion thread stops fusing and stops
  /// bumping its heartbeat, as a fusion loop stuck in a bug would, but still honours stop().
  /// Callable from any thread. Nothing in production calls it (see vibfused's
  /// VIBFUSE_TEST_STALL_FUSION_AFTER_S, docs/daemon.md).
  void stall_for_test() { stall_.store(true, std::memory_order_relaxed); }

 private:
  void thread_main(std::stop_token stop);
  void fuse_high(EngineChannel& ch, const acquisition::SampleBlock& b);

  std::vector<EngineChannel> channels_;
  std::vector<FusedRing*> sinks_;
  outputs::SampleHistory* history_ = nullptr;
  EngineStatus status_;
  std::atomic<bool> stall_{false};  // stall_for_test(): one relaxed load per loop pass
  acquisition::Doorbell* bell_ = nullptr;
  /// Per channel: its queues' ready-set slots; `always`: visited every pass (a tacho or process
  /// link is polled every pass, whatever rang).
  struct Slots {
    std::size_t high = 0, low = 0;
    bool always = false;
  };
  std::vector<Slots> slots_;
  bool full_pass_ = true;  ///< the next pass visits every channel (the first one)
  std::jthread thread_;
};

/// CLOCK_MONOTONIC now, ns.
std::int64_t mono_now_ns();

}  // namespace vibfuse::daemon
