#include "vibfuse/daemon/engine.hpp"

#include <pthread.h>
#include <time.h>

#include <chrono>
#include <cmath>

namespace vibfuse::daemon {

std::int64_t mono_now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

namespace {
constexpr std::size_t kPendingLows = 1024;
constexpr auto kRelaxed = std::memory_order_relaxed;

// Single writer: a relaxed load+store is enough and cheaper than a locked read-modify-write.
inline void bump(std::atomic<std::uint64_t>& a, std::uint64_t n) {
  a.store(a.load(kRelaxed) + n, kRelaxed);
}
}  // namespace

ChannelState::ChannelState(const fusion::ChannelParams& p, std::size_t history_samples,
                           std::int64_t degraded_after_high_samples)
    : channel(p),
      input(channel, p.ratio, history_samples, kPendingLows, degraded_after_high_samples) {}

Engine::Engine(std::vector<EngineChannel> channels, std::vector<FusedRing*> sinks,
               acquisition::Doorbell* bell)
    : channels_(std::move(channels)), sinks_(std::move(sinks)), bell_(bell) {
  for (const auto& ch : channels_) {
    slots_.push_back({ch.high != nullptr ? ch.high->doorbell_slot() : 0,
                      ch.low != nullptr ? ch.low->doorbell_slot() : 0,
                      ch.tacho != nullptr || ch.process != nullptr});
  }
}

Engine::~Engine() {
  stop();
}

void Engine::start() {
  if (thread_.joinable()) return;
  thread_ = std::jthread([this](std::stop_token st) { thread_main(st); });
}

void Engine::stop() {
  if (!thread_.joinable()) return;
  thread_.request_stop();
  if (bell_ != nullptr) bell_->ring();  // out of its wait now, not at the timeout
  thread_.join();
  // Fuse what is still queued so nothing acquired before the stop is lost.
  for (int i = 0; i < 64 && run_once(); ++i) {
  }
}

std::vector<EngineChannel> Engine::take_channels() {
  stop();
  return std::move(channels_);
}

void Engine::thread_main(std::stop_token stop) {
  using namespace std::chrono_literals;
  // Named for top -H, /proc/<pid>/task/*/comm and the daemon bench's per-thread CPU.
  pthread_setname_np(pthread_self(), "vf-fusion");
  while (!stop.stop_requested()) {
    if (stall_.load(kRelaxed)) {
      // Stuck (test hook): no work, no heartbeat; the 10 ms nap keeps stop() prompt.
      std::this_thread::sleep_for(10ms);
      continue;
    }
    // Read before the pass: a block published during it rings after this, so the wait below
    // returns at once instead of missing it.
    const std::uint32_t seen = bell_ != nullptr ? bell_->seen() : 0;
    const bool worked = run_once();
    status_.heartbeat.fetch_add(1, kRelaxed);
    if (bell_ != nullptr) {
      // Idle until a queue's producer rings: one wake-up per burst of blocks instead of one
      // per 200 us (each costs ~20 us of CPU on a VM, bench/RESULTS.md). The timeout keeps the
      // heartbeat going and bounds a stop without a ring. After a pass that worked too: a
      // block published during it rang after `seen`, so this returns at once, and without one
      // there is nothing to look for (a second pass over every queue found nothing, at a cache
      // miss per queue).
      bell_->wait(seen, 5ms);
    } else if (!worked) {
      // No bell (tests): poll. 200 us keeps the added latency far below a block's duration.
      std::this_thread::sleep_for(200us);
    }
  }
}

bool Engine::run_once() {
  bool worked = false;
  // Which channels to look at: those whose queues rang since the last pass (a queue rings after
  // every block it is handed, and a bit taken here before its queue is drained below cannot
  // hide a block: one published after the take sets it again). Every channel without a bell.
  const bool all = bell_ == nullptr || full_pass_;
  const acquisition::Doorbell::ReadySet ready =
      bell_ != nullptr ? bell_->take_ready() : acquisition::Doorbell::ReadySet{};
  full_pass_ = false;
  for (std::size_t c = 0; c < channels_.size(); ++c) {
    const Slots& sl = slots_[c];
    if (!all && !sl.always && !ready.test(sl.high) && !ready.test(sl.low)) continue;
    EngineChannel& ch = channels_[c];
    if (ch.tacho) ch.tacho->poll();  // pulses first: the block fused below can carry them
    if (ch.process) ch.process->poll(mono_now_ns());
    // Low-rate first, and again before every high block: an update that arrived before its
    // partner's block then lands at its exact position inside that block. Once per pass was not
    // enough: a source running ahead (a replay at maximum speed, a backlog after a pause) keeps
    // publishing high blocks while this loop fuses them, and their partners, published just
    // after each, waited for the next pass: the channel fell falsely degraded.
    const auto drain_low = [&] {
      while (acquisition::SampleBlock* b = ch.low->pop()) {
        const std::uint32_t n = std::min(b->count, acquisition::kBlockCapacity);
        ch.state->input.push_low(b->first_index, std::span<const double>(b->samples.data(), n),
                                 (b->flags & acquisition::kBlockRestart) != 0U, ch.state->channel);
        ch.low->recycle(b);
        worked = true;
      }
    };
    drain_low();
    while (acquisition::SampleBlock* b = ch.high->pop()) {
      fuse_high(ch, *b);
      ch.high->recycle(b);
      worked = true;
      drain_low();
    }
  }
  return worked;
}

void Engine::fuse_high(EngineChannel& ch, const acquisition::SampleBlock& b) {
  const std::int64_t t0 = mono_now_ns();
  const std::uint32_t n = std::min(b.count, acquisition::kBlockCapacity);
  auto& out = ch.scratch;
  // The input side writes the kept samples at the front of the scratch block: no move here.
  const fusion::InputResult r =
      ch.state->input.push_high(b.first_index, std::span<const double>(b.samples.data(), n),
                                (b.flags & acquisition::kBlockRestart) != 0U,
                                std::span<double>(out.samples.data(), n), ch.state->channel);
  ChannelStatus& st = *ch.status;
  const fusion::InputCounters& ac = ch.state->input.counters();
  if (r.count > 0) {
    // Non-finite samples left out. Four partial sums and maxima, branch-free: independent
    // chains run at the FPU's throughput instead of an add's latency per sample.
    double sum4[4] = {0.0, 0.0, 0.0, 0.0};
    double peak4[4] = {0.0, 0.0, 0.0, 0.0};
    const double* v = out.samples.data();
    const std::uint32_t n4 = r.count / 4 * 4;
    const auto add = [&](std::size_t q, double x) {
      const double a = std::abs(x);
      const bool finite = a <= std::numeric_limits<double>::max();  // false for NaN and inf
      sum4[q] += finite ? x * x : 0.0;
      peak4[q] = finite && a > peak4[q] ? a : peak4[q];
    };
    for (std::uint32_t i = 0; i < n4; i += 4) {
      for (std::size_t q = 0; q < 4; ++q) add(q, v[i + q]);
    }
    for (std::uint32_t i = n4; i < r.count; ++i) add(0, v[i]);
    const double sum_sq = (sum4[0] + sum4[1]) + (sum4[2] + sum4[3]);
    const double peak = std::max(std::max(peak4[0], peak4[1]), std::max(peak4[2], peak4[3]));
    // Windows close on block boundaries: exact enough for a 1 s window of 512-sample blocks.
    ch.win_sum_sq += sum_sq;
    ch.win_peak = std::max(ch.win_peak, peak);
    ch.win_n += r.count;
    if (ch.win_n >= ch.window_samples) {
      st.fused_rms.store(std::sqrt(ch.win_sum_sq / static_cast<double>(ch.win_n)), kRelaxed);
      st.fused_peak.store(ch.win_peak, kRelaxed);
      bump(st.windows, 1);
      ch.win_sum_sq = 0.0;
      ch.win_peak = 0.0;
      ch.win_n = 0;
    }
    const fusion::ChannelStats cs = ch.state->channel.stats();
    out.channel = ch.info.id;
    out.count = r.count;
    std::uint32_t flags = 0;
    if (r.gap_before) flags |= outputs::kFusedGapBefore;
    if (r.degraded) flags |= outputs::kFusedDegraded;
    out.flags = flags | (b.flags & (acquisition::kBlockGapBefore | acquisition::kBlockRestart |
                                    acquisition::kBlockClipped));
    // A lagged channel emits the samples measured `lag` periods before this block's: they keep
    // their own index and acquisition time, the lag is publish delay (docs/fusion.md).
    const std::int64_t lag = ch.state->channel.lag_samples();
    out.first_index = r.first_k2 - lag;
    // The block's samples[i] was acquired i periods after samples[0]; overlap dropped at the
    // front (r.skip) moves the fused block's first sample that many periods later.
    // Periods on the acquisition clock: the block's own (a replay faster than real time has
    // shorter ones), else nominal.
    const double period_ns =
        b.period_ns > 0 ? b.period_ns : (ch.info.fs_hz > 0 ? 1e9 / ch.info.fs_hz : 0.0);
    out.mono_time_ns = b.mono_time_ns + std::llround(period_ns * static_cast<double>(r.skip - lag));
    out.drift = cs.drift;
    out.drift_rate = cs.drift_rate;
    out.innovation_rms = cs.innovation_rms;
    out.fused_time_ns = mono_now_ns();
    if (ch.tacho) {
      ch.tacho->attach(ch.tacho_cursor, static_cast<double>(out.first_index + r.count), out);
    } else {
      out.tacho_state = 0;
      out.pulse_count = 0;
      out.pulses_per_rev = 0;
      out.shaft_speed_hz = std::numeric_limits<double>::quiet_NaN();
    }
    out.process_value = ch.process ? ch.process->value(out.fused_time_ns)
                                   : std::numeric_limits<double>::quiet_NaN();
    // The history first: a publisher that pops this block may read its samples there at once.
    if (history_ != nullptr) {
      history_->write(out.channel, out.first_index, out.samples.data(), out.count);
    }
    for (FusedRing* s : sinks_) s->push(out);

    st.drift.store(cs.drift, kRelaxed);
    st.drift_rate.store(cs.drift_rate, kRelaxed);
    st.innovation_rms.store(cs.innovation_rms, kRelaxed);
    st.noise_piezo.store(cs.noise_density_piezo, kRelaxed);
    st.noise_quartz.store(cs.noise_density_quartz, kRelaxed);
    st.rejected.store(cs.rejected_samples, kRelaxed);
    st.lag_lost.store(cs.lag_lost_samples, kRelaxed);
    st.low_updates.store(cs.low_updates, kRelaxed);
    bump(st.fused, r.count);
    // Delay from the acquisition of the last fused sample (when the block became available).
    const double last_sample_ns =
        static_cast<double>(out.mono_time_ns) + period_ns * static_cast<double>(r.count - 1);
    status_.last_delay_s.store((static_cast<double>(out.fused_time_ns) - last_sample_ns) * 1e-9,
                               kRelaxed);
  }
  st.high_in.store(ac.high_samples, kRelaxed);
  st.low_in.store(ac.low_samples, kRelaxed);
  st.overlap.store(ac.overlap_samples, kRelaxed);
  st.unpaired.store(ac.unpaired + ac.pending_overflow, kRelaxed);
  st.high_gaps.store(ac.high_gaps, kRelaxed);
  st.high_gap_samples.store(ac.high_gap_samples, kRelaxed);
  st.low_gaps.store(ac.low_gaps, kRelaxed);
  st.low_gap_samples.store(ac.low_gap_samples, kRelaxed);
  st.epochs.store(ac.epochs, kRelaxed);
  st.degraded_events.store(ac.degraded_events, kRelaxed);
  st.degraded.store(ch.state->input.degraded() ? 1 : 0, kRelaxed);

  const double dt = static_cast<double>(mono_now_ns() - t0) * 1e-9;
  std::size_t k = 0;
  while (k < EngineStatus::kBucketBounds.size() && dt > EngineStatus::kBucketBounds[k]) ++k;
  bump(status_.buckets[k], 1);
  status_.time_sum_s.store(status_.time_sum_s.load(kRelaxed) + dt, kRelaxed);
  bump(status_.blocks, 1);
}

void declare_series(metrics::SeriesTable& t, const ChannelStatus& s) {
  using L = metrics::Labels;
  const auto with = [](const char* k, const char* v) { return L{{k, v}}; };
  t.gauge("vibfuse_channel_drift_meters_per_second_squared",
          "Stage-1 drift estimate of the high-rate sensor.", {}, s.drift);
  t.gauge("vibfuse_channel_drift_rate_meters_per_second_cubed",
          "Time derivative of the drift estimate.", {}, s.drift_rate);
  t.gauge("vibfuse_channel_innovation_rms_meters_per_second_squared",
          "RMS of the stage-1 innovations (exponential window).", {}, s.innovation_rms);
  const char* noise_help =
      "White-noise density of each sensor estimated by the joint fusion from its innovations "
      "over fusion.noise_window_s, (m/s^2)/sqrt(Hz), one-sided; NaN until the first window.";
  t.gauge("vibfuse_channel_sensor_noise_density", noise_help, with("sensor", "piezo"),
          s.noise_piezo);
  t.gauge("vibfuse_channel_sensor_noise_density", noise_help, with("sensor", "quartz"),
          s.noise_quartz);
  t.gauge("vibfuse_channel_fused_rms_meters_per_second_squared",
          "RMS of the fused signal over the last metrics window.", {}, s.fused_rms);
  t.gauge("vibfuse_channel_fused_peak_meters_per_second_squared",
          "Largest absolute fused value over the last metrics window.", {}, s.fused_peak);
  t.gauge("vibfuse_channel_degraded",
          "1 while the low-rate stream is missing and the last drift model is used.", {},
          s.degraded);
  const char* in_help = "Samples received by the channel, by stream role.";
  t.counter("vibfuse_channel_samples_in_total", in_help, with("stream", "high"), s.high_in);
  t.counter("vibfuse_channel_samples_in_total", in_help, with("stream", "low"), s.low_in);
  t.counter("vibfuse_channel_samples_fused_total", "Fused samples output.", {}, s.fused);
  const char* drop_help = "Samples lost by the channel, by reason.";
  t.counter("vibfuse_channel_samples_dropped_total", drop_help, with("reason", "overlap"),
            s.overlap);
  t.counter("vibfuse_channel_samples_dropped_total", drop_help, with("reason", "non_finite"),
            s.rejected);
  t.counter("vibfuse_channel_samples_dropped_total", drop_help, with("reason", "unpaired_low"),
            s.unpaired);
  t.counter("vibfuse_channel_samples_dropped_total", drop_help, with("reason", "lag_gap"),
            s.lag_lost);
  const char* gaps_help = "Jumps in the sample indices, by stream role.";
  t.counter("vibfuse_channel_gaps_total", gaps_help, with("stream", "high"), s.high_gaps);
  t.counter("vibfuse_channel_gaps_total", gaps_help, with("stream", "low"), s.low_gaps);
  const char* gap_samples_help = "Samples missing in those jumps, by stream role.";
  t.counter("vibfuse_channel_gap_samples_total", gap_samples_help, with("stream", "high"),
            s.high_gap_samples);
  t.counter("vibfuse_channel_gap_samples_total", gap_samples_help, with("stream", "low"),
            s.low_gap_samples);
  t.counter("vibfuse_channel_low_updates_total",
            "Stage-1 updates applied (paired low-rate samples).", {}, s.low_updates);
  t.counter("vibfuse_channel_degraded_events_total", "Transitions into degraded mode.", {},
            s.degraded_events);
}

}  // namespace vibfuse::daemon
