#pragma once
// The soak command's probe publisher (bench/commands/soak.cpp): per sample period of signal
// time it accumulates the drift estimate's error against the scenario's known drift, and it
// counts the alarm rises and finished captures the other publishers put on the event bus.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <string>
#include <thread>
#include <vector>

#include "vibfuse/outputs/events.hpp"
#include "vibfuse/outputs/publisher.hpp"

namespace vibfuse::bench::soak {

/// Drift error of one sample period (all channels): b.drift - true drift at each block's last
/// sample, m/s^2. Plain data.
struct PeriodStats {
  double sum_sq = 0.0;        ///< m^2/s^4
  double max_abs = 0.0;       ///< m/s^2
  std::uint64_t n = 0;        ///< blocks
  std::uint64_t samples = 0;  ///< fused samples in those blocks
  std::uint64_t flagged = 0;  ///< blocks flagged degraded or with a gap before them
};

/// One alarm rise seen on the bus (the first few are kept for the report). Plain data.
struct AlarmNote {
  std::uint32_t channel = 0;
  std::int64_t sample_index = -1;  ///< -1: "now" (stream_stalled)
  std::uint8_t to = 0;             ///< 1 alert, 2 danger
  bool health = false;
  std::array<char, 40> name{};
};

/// What the probe shares with the command's main thread. The main thread sizes it before the
/// daemon starts; afterwards the probe thread writes `periods[p]` only while p >= periods_done
/// (released), the main thread reads it only once p < periods_done (acquired); the counters are
/// relaxed atomics. One instance per process (the probe is created by the registry's factory).
struct ProbeShared {
  double fs_hz = 0.0;                        ///< high-rate (fused) rate, Hz
  std::int64_t period_samples = 1;           ///< samples per sample period
  double drift_c1 = 0.0;                     ///< true drift c1 (1 - exp(-t/T)) + c2, m/s^2
  double drift_c2 = 0.0;                     ///< m/s^2
  double drift_t_s = 1.0;                    ///< T, s
  std::vector<PeriodStats> periods;          ///< one per sample period
  std::atomic<std::size_t> periods_done{0};  ///< periods every channel has passed
  std::atomic<std::uint64_t> vibration_rises{0};
  std::atomic<std::uint64_t> health_rises{0};
  std::atomic<std::uint64_t> captures_written{0};
  std::atomic<std::uint64_t> events_lost{0};
  std::array<AlarmNote, 16> notes{};
  std::atomic<std::size_t> note_count{0};

  [[nodiscard]] double true_drift(std::int64_t k) const {
    const double t = static_cast<double>(k) / fs_hz;
    return drift_c1 * (1.0 - std::exp(-t / drift_t_s)) + drift_c2;
  }
  static ProbeShared& instance() {
    static ProbeShared s;
    return s;
  }
};

/// The probe publisher. Thread-safety: run() on its host's thread only; it writes ProbeShared as
/// described there. No allocation after its first poll.
class Probe final : public outputs::Publisher {
 public:
  void run(outputs::PublisherContext& ctx) override {
    ProbeShared& s = ProbeShared::instance();
    outputs::EventBus::Reader events(*ctx.events);
    std::vector<std::size_t> passed(ctx.channels.size(), 0);  // periods passed, per channel
    while (!ctx.stop.stop_requested()) {
      drain(events, s);
      const outputs::FusedBlock* b = ctx.next();
      if (b == nullptr) {
        // 5 ms like the shipped publishers: the figures are per simulated hour, not per block.
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
        continue;
      }
      if (b->count == 0 || b->channel >= passed.size()) continue;
      const std::int64_t last = b->first_index + b->count - 1;
      const auto p = static_cast<std::size_t>(last / s.period_samples);
      if (p < s.periods.size()) {
        PeriodStats& st = s.periods[p];
        const double err = b->drift - s.true_drift(last);
        st.sum_sq += err * err;
        st.max_abs = std::max(st.max_abs, std::abs(err));
        ++st.n;
        st.samples += b->count;
        if ((b->flags & (outputs::kFusedDegraded | outputs::kFusedGapBefore)) != 0) ++st.flagged;
      }
      passed[b->channel] = static_cast<std::size_t>((last + 1) / s.period_samples);
      const std::size_t done = *std::min_element(passed.begin(), passed.end());
      if (done > s.periods_done.load(std::memory_order_relaxed)) {
        s.periods_done.store(done, std::memory_order_release);
      }
    }
    drain(events, s);
  }

 private:
  static void drain(outputs::EventBus::Reader& r, ProbeShared& s) {
    outputs::Event e;
    while (r.next(e)) {
      if (e.kind == outputs::EventKind::kCaptureWritten) {
        s.captures_written.fetch_add(1, std::memory_order_relaxed);
      } else if (e.kind == outputs::EventKind::kAlarm && e.to > e.from) {
        (e.health != 0 ? s.health_rises : s.vibration_rises)
            .fetch_add(1, std::memory_order_relaxed);
        const std::size_t i = s.note_count.load(std::memory_order_relaxed);
        if (i < s.notes.size()) {
          s.notes[i] = {e.channel, e.sample_index, e.to, e.health != 0, e.name};
          s.note_count.store(i + 1, std::memory_order_release);
        }
      }
    }
    s.events_lost.store(r.lost(), std::memory_order_relaxed);
  }
};

}  // namespace vibfuse::bench::soak
