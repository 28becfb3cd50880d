#pragma once
// Events between publishers (an alarm rose on a channel -> the recorder captures that channel).
// Publishers run on their own threads and must never wait for each other, so the path is a
// fixed-size broadcast ring: a writer takes a ticket with one fetch_add and fills its slot under a
// per-slot sequence stamp (a seqlock made of atomics); every reader keeps its own cursor and
// validates the stamp, so any number of writers and readers share it without locks, allocation or
// registration. A reader that falls more than kCapacity events behind loses the oldest ones and
// counts them; a writer is never held up.

#include <array>
#include <atomic>
#include <bit>
#include <cstdint>
#include <cstring>
#include <string_view>
#include <type_traits>

namespace vibfuse::outputs {

/// What an event reports.
enum class EventKind : std::uint16_t {
  kAlarm = 1,   ///< an alarm of `channel` changed state (`from` -> `to`, alarms::Level values)
  kManual = 2,  ///< an operator or tool asked for an event capture of `channel`
  /// An operator acknowledged the latched alarms of `channel` (kAllChannels: of every channel);
  /// the monitoring publisher releases those whose condition is gone (docs/alarms.md).
  kAcknowledge = 3,
  /// The recorder finished an event capture file of `channel` (a complete mono float32 WAV):
  /// `path`, `sample_index` = its first sample, `trigger_index` / `trigger_time_ns`, `name` = the
  /// trigger reason (alarm, manual, threshold). The MQTT uplink sends it (docs/mqtt.md).
  kCaptureWritten = 4,
  // 10..19: operating states, baselines and triggered captures (docs/alarms.md, recorder.md).
  /// The monitoring publisher asks for a capture of `channel` at `sample_index`; `name` is the
  /// trigger ("interval", "state_change", "indicator_change").
  kCaptureRequest = 10,
  /// One fact for the next capture's sidecar of `channel`, sent just before a kCaptureRequest or
  /// kAlarm: `name` is "state=<name>" (value = state index), "speed_hz" or an indicator name,
  /// `value` its value.
  kCaptureInfo = 11,
  /// An operator asked to forget the learned baselines of `channel` (kAllChannels: of every
  /// channel); the monitoring publisher relearns them.
  kRelearn = 12,
  // 20..29: order tracking (docs/orders.md).
  /// A run-up (`to` = 1) or coast-down (`to` = 2) capture of `channel` finished and its Bode
  /// table was written (`name`: the file stem); `from` = resonances found (saturated at 255).
  kTransient = 20,
};

/// Event::channel of a command meant for every channel (kAcknowledge).
inline constexpr std::uint32_t kAllChannels = 0xFFFFFFFFU;

/// One event. Plain, trivially copyable data (it is copied through atomics word by word).
struct Event {
  /// Signal position on the channel's sample clock (the high-rate sample index at which the
  /// event holds, e.g. the end of the indicator window that raised an alarm); -1 = "now".
  std::int64_t sample_index = -1;
  std::uint32_t channel = 0;  ///< ChannelInfo::id (kAllChannels: every channel, kAcknowledge only)
  EventKind kind = EventKind::kManual;
  std::uint8_t from = 0;             ///< kAlarm: previous level (0 normal, 1 alert, 2 danger)
  std::uint8_t to = 0;               ///< kAlarm: new level
  std::uint8_t health = 0;           ///< kAlarm: 1 when it is a sensor-health alarm
  std::uint8_t reserved[7] = {};     ///< zero; keeps the layout explicit
  std::array<char, 40> name{};       ///< kAlarm: alarm name (NUL-terminated, truncated)
  std::int64_t trigger_index = -1;   ///< kCaptureWritten: sample index of the trigger
  std::int64_t trigger_time_ns = 0;  ///< kCaptureWritten: trigger time, CLOCK_REALTIME ns
  /// kCaptureWritten: the file's path (NUL-terminated; empty when it did not fit: the uplink then
  /// counts the capture as not sent rather than open a truncated path).
  std::array<char, 176> path{};
  /// kCaptureInfo: the value named by `name`; kAlarm: the frequency of a spectral alarm's highest
  /// line, Hz (NaN for other alarms).
  double value = 0.0;

  void set_name(std::string_view n) noexcept {
    name.fill('\0');
    std::memcpy(name.data(), n.data(), n.size() < name.size() ? n.size() : name.size() - 1);
  }
  [[nodiscard]] std::string_view name_view() const noexcept { return {name.data()}; }
  /// Sets `path`; false (and `path` empty) when `p` does not fit.
  bool set_path(std::string_view p) noexcept {
    path.fill('\0');
    if (p.size() >= path.size()) return false;
    std::memcpy(path.data(), p.data(), p.size());
    return true;
  }
  [[nodiscard]] std::string_view path_view() const noexcept { return {path.data()}; }
};
static_assert(std::is_trivially_copyable_v<Event> && sizeof(Event) % 8 == 0);

/// The broadcast ring. Thread-safety: publish() from any number of threads, each Reader from one
/// thread; all lock-free. A writer pre-empted inside publish() while kCapacity other events are
/// published loses its event (counted by the readers), never tears another.
class EventBus {
 public:
  static constexpr std::uint64_t kCapacity = 1024;

  /// Appends an event. Lock-free: one fetch_add, a compare-exchange and a few stores; never
  /// blocks. A writer claims its slot only if no later ticket holds it and no other writer is in
  /// it, so two writers never write one slot: a writer pre-empted while kCapacity others were
  /// published (or one that finds the slot's earlier writer still busy) drops its event, and
  /// readers count it lost, instead of tearing it.
  void publish(const Event& e) noexcept {
    const std::uint64_t t = head_.fetch_add(1, std::memory_order_relaxed);
    Slot& s = slots_[t % kCapacity];
    const auto w = std::bit_cast<std::array<std::uint64_t, kWords>>(e);
    std::uint64_t cur = s.stamp.load(std::memory_order_relaxed);
    do {
      if (cur > 2 * t || (cur & 1U) != 0) return;  // lapped, or its earlier writer still busy
    } while (!s.stamp.compare_exchange_weak(cur, 2 * t + 1, std::memory_order_relaxed));
    std::atomic_thread_fence(std::memory_order_release);  // odd (being written) before the words
    for (std::size_t i = 0; i < kWords; ++i) s.words[i].store(w[i], std::memory_order_relaxed);
    s.stamp.store(2 * t + 2, std::memory_order_release);  // even: ticket t complete
  }
  /// Events published so far.
  [[nodiscard]] std::uint64_t published() const noexcept {
    return head_.load(std::memory_order_relaxed);
  }

  /// The process-wide bus, the default of PublisherContext::events.
  static EventBus& process() {
    static EventBus bus;
    return bus;
  }

  /// One subscriber's cursor. It starts at the bus's current end: it sees only events published
  /// after it was made. Not thread-safe: one owner thread.
  class Reader {
   public:
    explicit Reader(const EventBus& bus) noexcept : bus_(&bus), next_(bus.published()) {}

    /// Takes the next event into `out`; false when none is complete yet.
    bool next(Event& out) noexcept {
      for (;;) {
        const std::uint64_t head = bus_->head_.load(std::memory_order_acquire);
        if (next_ >= head) return false;
        if (head - next_ > kCapacity) {  // overwritten before we came: skip to the oldest kept
          lost_ += head - kCapacity - next_;
          next_ = head - kCapacity;
        }
        const Slot& s = bus_->slots_[next_ % kCapacity];
        const std::uint64_t want = 2 * next_ + 2;
        const std::uint64_t before = s.stamp.load(std::memory_order_acquire);
        if (before < want) {
          // Its writer has not finished: try at the next poll. Unless half the ring has been
          // published since: then that writer dropped its event (see publish) or is pre-empted
          // so long that the slot is about to be reused; either way it is lost, not waited for.
          if (head - next_ <= kCapacity / 2) return false;
          ++lost_;
          ++next_;
          continue;
        }
        std::array<std::uint64_t, kWords> w{};
        for (std::size_t i = 0; i < kWords; ++i) w[i] = s.words[i].load(std::memory_order_relaxed);
        std::atomic_thread_fence(std::memory_order_acquire);
        const std::uint64_t after = s.stamp.load(std::memory_order_relaxed);
        if (before != want || after != want) {  // lapped while (or before) reading: lost
          ++lost_;
          ++next_;
          continue;
        }
        out = std::bit_cast<Event>(w);
        ++next_;
        return true;
      }
    }
    /// Events this reader lost: it fell more than kCapacity behind, or their writer was lapped.
    [[nodiscard]] std::uint64_t lost() const noexcept { return lost_; }

   private:
    const EventBus* bus_;
    std::uint64_t next_;
    std::uint64_t lost_ = 0;
  };

 private:
  static constexpr std::size_t kWords = sizeof(Event) / 8;
  struct Slot {
    std::atomic<std::uint64_t> stamp{0};
    std::array<std::atomic<std::uint64_t>, kWords> words{};
  };
  std::atomic<std::uint64_t> head_{0};
  std::array<Slot, kCapacity> slots_{};
};

}  // namespace vibfuse::outputs
