#pragma once
// The publisher-plugin interface. The fusion thread hands every fused block to each publisher
// through that publisher's own SPSC ring (a slow publisher loses its own blocks, counted, and never
// slows fusion or the other publishers). The host runs each publisher on its own thread, catches
// exceptions at the boundary and restarts it with backoff, exactly as for sources.

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <stop_token>
#include <string>
#include <vector>

#include "vibfuse/acquisition/block.hpp"
#include "vibfuse/config/schema.hpp"
#include "vibfuse/outputs/events.hpp"
#include "vibfuse/outputs/history.hpp"

namespace prometheus {
class Registry;
}
namespace vibfuse::web {
class Mount;
}

namespace vibfuse::outputs {

/// Static description of one fused channel, fixed for a configuration generation.
struct ChannelInfo {
  std::uint32_t id = 0;                       ///< index in the daemon's channel table
  std::string name;                           ///< channel name from the config
  double fs_hz = 0.0;                         ///< fused (high-rate) sample rate, Hz
  std::map<std::string, std::string> labels;  ///< static labels (machine, point, axis, ...)
};

/// Block flags added by the fusion thread (on top of acquisition::BlockFlag bits).
enum FusedFlag : std::uint32_t {
  kFusedDegraded = 1U << 8,   ///< low-rate stream missing: corrected with the last drift model
  kFusedGapBefore = 1U << 9,  ///< high-rate samples were missing before this block
};

/// Everything of a FusedBlock but its samples: what a publisher ring keeps per block for a type
/// that reads the samples back from the shared history (PublisherDescriptor::float32_samples),
/// 0.6 KiB instead of 4.7. Plain data.
struct FusedBlockHeader {
  std::uint32_t channel = 0;       ///< ChannelInfo::id
  std::uint32_t count = 0;         ///< valid samples
  std::uint32_t flags = 0;         ///< FusedFlag | acquisition::BlockFlag bits
  std::int64_t first_index = 0;    ///< high-rate sample index of samples[0]
  std::int64_t mono_time_ns = 0;   ///< acquisition time of samples[0], CLOCK_MONOTONIC ns
  std::int64_t fused_time_ns = 0;  ///< when fusion finished the block, CLOCK_MONOTONIC ns
  double drift = 0.0;              ///< drift estimate at the last sample, m/s^2
  double drift_rate = 0.0;         ///< m/s^3
  double innovation_rms = 0.0;     ///< stage-1 innovation RMS, m/s^2

  // ---- Tacho (docs/orders.md); all zero / NaN on a channel without one ----
  /// Most tacho pulses one block carries; more wait for the channel's next block.
  static constexpr std::uint32_t kMaxPulses = 32;
  /// 0 no tacho, 1 ok, 2 acquiring, 3 lost (orders::TachoState): lost is a sensor-health fault.
  std::uint8_t tacho_state = 0;
  std::uint32_t pulses_per_rev = 0;  ///< of the tacho; 0 without one
  std::uint32_t pulse_count = 0;     ///< valid entries of pulse_seq / pulse_position
  /// Shaft speed from the tacho at the block's end, Hz; NaN without a tacho or unless it is ok
  /// (consumers then fall back to their own estimate, e.g. speed_search).
  double shaft_speed_hz = std::numeric_limits<double>::quiet_NaN();
  /// Validated pulses decoded since this channel's previous block: sequence number (angle =
  /// seq / pulses_per_rev revolutions) and position, a fractional high-rate sample index on this
  /// channel's clock (not necessarily inside this block: the tacho stream runs on its own ring).
  std::array<std::uint64_t, kMaxPulses> pulse_seq{};
  std::array<double, kMaxPulses> pulse_position{};

  /// Latest value of the channel's process stream (channels[].process_stream, e.g. a load
  /// register) when the block was fused, in that stream's unit; NaN without one or when stale.
  double process_value = std::numeric_limits<double>::quiet_NaN();
};

/// One block of fused samples of one channel, with the drift state at its end. Plain data.
struct FusedBlock : FusedBlockHeader {
  std::array<double, acquisition::kBlockCapacity> samples{};  ///< fused acceleration, m/s^2
};

/// What a publisher's run() gets: the channels, a way to take fused blocks, a stop token.
/// `next` returns the next block or nullptr when none is waiting (it never blocks); the block
/// stays valid until the following `next` call.
struct PublisherContext {
  std::vector<ChannelInfo> channels;
  std::function<const FusedBlock*()> next;
  std::stop_token stop;
  std::atomic<std::uint64_t>* errors = nullptr;  ///< bump on a recoverable error
  /// The daemon's metrics registry (thread-safe in prometheus-cpp): publishers add their families.
  prometheus::Registry* registry = nullptr;
  /// Events between publishers (alarm transitions -> recorder captures), events.hpp. Defaults to
  /// the process-wide bus so every publisher of the daemon shares it; tests pass their own.
  EventBus* events = &EventBus::process();
  /// This publisher's routes on the daemon's HTTP server (PublisherDescriptor::http_prefixes),
  /// whose requests arrive here with their sockets (vibfuse/web/mount.hpp); null when it has none.
  /// The publisher takes them on its own thread and marks the mount open while it runs.
  web::Mount* http = nullptr;
  /// The daemon's shared history of every channel's fused samples (history.hpp), written by the
  /// fusion thread ahead of this publisher's ring, at least PublisherDescriptor::history_samples
  /// long; null when the host keeps none (tests, tools): the publisher then keeps its own.
  const SampleHistory* history = nullptr;
};

/// A publisher instance. run() loops until ctx.stop is requested, polling ctx.next (with a short
/// sleep when idle). It may throw; the host then rebuilds it after a backoff. Its first call of
/// ctx.next tells the daemon that its setup is done: acquisition starts after that (bounded
/// wait), so do heavy setup before the first poll.
/// Thread-safety: run() and the destructor are called from the host's thread only.
class Publisher {
 public:
  virtual ~Publisher() = default;
  virtual void run(PublisherContext& ctx) = 0;
};

/// Declares a publisher type with its settings schema and a validating factory (nullptr on error).
struct PublisherDescriptor {
  std::string type;
  std::string summary;
  std::function<std::string()> settings_markdown;
  std::function<std::unique_ptr<Publisher>(const config::RawNode& settings,
                                           const config::Context& ctx)>
      create;
  /// Paths this type answers on the daemon's HTTP server (each with everything under it); the
  /// daemon mounts them for the first instance of the type. Empty = none.
  std::vector<std::string> http_prefixes;
  /// False for a type that uses no fused samples (it reads the registry and the event bus): the
  /// fusion thread then hands it no blocks, and its ctx.next always returns nullptr.
  bool takes_blocks = true;
  /// Samples of a channel's past this type reads from PublisherContext::history with these
  /// (valid) settings, e.g. the recorder's pre-trigger; null or 0: it reads none. The daemon
  /// sizes the shared history to the largest need plus what the publisher's ring may lag.
  std::function<std::size_t(const config::RawNode& settings, const ChannelInfo& channel)>
      history_samples;
  /// True for a type that needs its blocks' samples only to the shared history's precision (it
  /// stores or sends them as float32, like the recorder's WAV files and the stream's frames, or
  /// computes from float32 copies anyway): when the daemon keeps a shared history, this type's
  /// ring then holds block headers only and ctx.next fills each block's samples from the history
  /// (its 16-bit block floating point values, within 2^-15 (1 + 2^-16) of each 64-sample block's
  /// peak, history.hpp; as doubles): 4 KiB less per ring slot, 17 MiB at 64 channels (issue 14).
  /// (Named for the float32 history it was made for.)
  bool float32_samples = false;
};

}  // namespace vibfuse::outputs
