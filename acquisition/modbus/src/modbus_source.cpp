// The Modbus source plugin's run loop (docs/modbus.md): connection and reconnect with backoff,
// the poll plan's reads, decoding into streams (values, block mode, pulse counters), the rate
// check and the per-plugin metrics. Over 400 lines because these share one Impl whose state (the
// libmodbus context, each stream's index and counters) they all touch on the source thread;
// the split pending is the decode step (emit and the pulse-counter path) into its own file.
#include "vibfuse/acquisition/modbus/modbus_source.hpp"

#include "vibfuse/acquisition/pulse_counter.hpp"

#include <modbus.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <limits>
#include <mutex>
#include <optional>
#include <span>
#include <stdexcept>

namespace vibfuse::acquisition::modbus {

namespace {

using Clock = std::chrono::steady_clock;

Clock::duration seconds(double s) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

std::int64_t mono_ns(Clock::time_point t) {
  // steady_clock is CLOCK_MONOTONIC on Linux, the clock SampleBlock::mono_time_ns is defined on.
  return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}

/// Sleeps until `tp` or until stop is requested; false when stopped.
bool sleep_until(const std::stop_token& stop, Clock::time_point tp) {
  std::mutex m;
  std::condition_variable_any cv;
  std::unique_lock lock(m);
  cv.wait_until(lock, stop, tp, [] { return false; });
  return !stop.stop_requested();
}

struct ModbusCloser {
  void operator()(modbus_t* m) const {
    modbus_close(m);
    modbus_free(m);
  }
};
using ModbusPtr = std::unique_ptr<modbus_t, ModbusCloser>;

enum class ReadResult { ok, exception, bad_frame, link_down };

void bump(std::atomic<std::uint64_t>& c, std::uint64_t n = 1) {
  c.fetch_add(n, std::memory_order_relaxed);
}

/// Per-stream polling state, preallocated before the loop starts.
struct StreamState {
  const StreamPlan* plan = nullptr;
  StreamWriter* writer = nullptr;
  std::vector<std::uint16_t> regs;
  std::vector<double> values;
  std::unique_ptr<bool[]> valid;
  BlockCounterTracker tracker{16, 1};
  std::optional<PulseCounter> pulses;  // block counts: pulses
  Clock::duration period{};
  Clock::time_point t0{};
  Clock::time_point next_due{};
  std::int64_t tick = 0;  // plain mode: the sample index of the next poll
  Clock::time_point last_read{};
  bool have_last_read = false;
  Clock::time_point last_flush{};
  std::int64_t next_expected = 0;  // one past the last index written
  bool wrote_any = false;
  std::uint64_t window_samples = 0;  // written in the current rate-check window
  std::uint64_t window_lost = 0;     // indices skipped (gaps) in the current window
  Clock::time_point polled{};        // start of the latest poll
};

// The rate check (vibfuse_source_behind_nominal_rate): windows of this length while connected,
// and the fraction of a window's nominal samples that may be missing before it counts as behind.
constexpr double kRateWindowS = 1.0;
constexpr double kBehindTolerance = 0.05;

/// "host:port" (tcp) or the serial device (rtu): logs and the `device` label.
std::string endpoint_of(const ModbusSettings& s) {
  return s.transport == "tcp" ? s.host + ":" + std::to_string(s.port) : s.device;
}

/// The plugin's labelled series in the host's table (docs/modbus.md, "Metrics"), and the mirror
/// that carries this instance's ModbusCounters into them.
struct ModbusMetrics {
  MetricCell* state = nullptr;  ///< vibfuse_source_connection_state
  BehindSeries behind;
  CounterMirror mirror;

  ModbusMetrics(SourceMetrics& t, const ModbusCounters& mc, const SourceCounters& sc,
                const std::string& device)
      : behind(declare_behind(t, {{"device", device}})) {
    const MetricLabels dev{{"device", device}};
    state = &declare_connection_state(t, dev);
    for (std::size_t code = 0; code < mc.exceptions.size(); ++code) {
      MetricLabels l = dev;
      l.emplace_back("code", code == 0 ? "other" : std::to_string(code));
      mirror.link(mc.exceptions[code],
                  t.counter("vibfuse_source_modbus_exceptions_total",
                            "Modbus exception responses, by exception code.", std::move(l)));
    }
    const auto c = [&](const char* name, const char* help, const std::atomic<std::uint64_t>& a) {
      mirror.link(a, t.counter(name, help, dev));
    };
    c("vibfuse_source_modbus_requests_total", "Modbus read requests sent.", mc.requests);
    c("vibfuse_source_modbus_timeouts_total", "Requests or connects that timed out.", mc.timeouts);
    c("vibfuse_source_modbus_link_errors_total", "I/O errors other than timeouts (EPIPE, ...).",
      mc.link_errors);
    c("vibfuse_source_modbus_bad_frames_total", "Replies with a bad CRC, length or unit id.",
      mc.bad_frames);
    c("vibfuse_source_modbus_connect_failures_total", "Connection attempts that failed.",
      mc.connect_failures);
    c("vibfuse_source_modbus_rejected_values_total",
      "Register values rejected: NaN, infinite or outside valid_min..valid_max.",
      mc.rejected_values);
    c("vibfuse_source_modbus_lost_samples_total",
      "Block mode: device samples overwritten before they were read.", mc.lost_samples);
    c("vibfuse_source_modbus_repeated_reads_total",
      "Block mode: reads that found the sample counter unchanged.", mc.repeated_reads);
    c("vibfuse_source_modbus_device_restarts_total",
      "Block mode: the device's sample counter went backwards.", mc.device_restarts);
    c("vibfuse_source_modbus_torn_reads_total",
      "Block mode: split reads discarded because the counter moved.", mc.torn_reads);
    c("vibfuse_source_modbus_samples_total", "Samples written to the streams.", mc.samples);
    c("vibfuse_source_modbus_pulse_reverse_total",
      "Pulse counters (block counts: pulses) that stepped backwards: reports dropped.",
      mc.pulse_reverse);
    c("vibfuse_source_modbus_pulse_wraps_total",
      "Pulse counters (block counts: pulses) that wrapped.", mc.pulse_wraps);
    c("vibfuse_source_modbus_reconnects_total", "Connections re-established after a loss.",
      sc.reconnects);
  }
  void set_state(ConnectionState st) const { acquisition::set_state(*state, st); }
};

}  // namespace

struct ModbusSource::Impl {
  const ModbusSettings& s;
  ModbusCounters& mc;
  SourceCounters& sc;
  std::stop_token stop;
  std::string name;
  ModbusMetrics& metrics;
  ModbusPtr conn;
  bool ever_connected = false;
  bool failure_logged = false;
  Clock::time_point last_request_end{};
  int last_errno = 0;                // of the last failed request, for the disconnect log line
  Clock::time_point connected_at{};  // of the current connection
  Clock::time_point window_start{};  // of the current rate-check window
  bool window_open = false;
  DecodeCounters decode_counters;

  bool connect() {
    metrics.set_state(ConnectionState::connecting);
    ModbusPtr m;
    if (s.transport == "tcp") {
      m.reset(modbus_new_tcp_pi(s.host.c_str(), std::to_string(s.port).c_str()));
    } else {
      m.reset(modbus_new_rtu(s.device.c_str(), s.baud, s.parity.at(0), s.data_bits, s.stop_bits));
    }
    if (!m) {
      bump(mc.connect_failures);
      bump(sc.errors);
      log_failure("cannot create libmodbus context");
      lost();
      return false;
    }
    modbus_set_slave(m.get(), s.unit_id);
    const double to = s.response_timeout_s;
    const auto to_s = static_cast<std::uint32_t>(to);
    const auto to_us = static_cast<std::uint32_t>(std::lround((to - to_s) * 1e6));
    modbus_set_response_timeout(m.get(), to_s, to_us);
    if (modbus_connect(m.get()) == -1) {
      const int err = errno;
      bump(mc.connect_failures);
      bump(sc.errors);
      if (err == ETIMEDOUT) bump(mc.timeouts);
      log_failure(std::string("connect failed: ") + modbus_strerror(err));
      lost();
      return false;
    }
    conn = std::move(m);
    sc.connected.store(1, std::memory_order_relaxed);
    if (ever_connected) bump(sc.reconnects);
    ever_connected = true;
    failure_logged = false;
    spdlog::info("modbus source '{}': connected to {}", name, endpoint());
    if (s.pause_after_connect_s > 0)
      sleep_until(stop, Clock::now() + seconds(s.pause_after_connect_s));
    last_request_end = Clock::now();
    metrics.set_state(ConnectionState::connected);
    metrics.mirror.sync();
    connected_at = Clock::now();
    return true;
  }

  /// Marks the device down in the metrics (connect failed or connection closed).
  void lost() {
    metrics.set_state(ConnectionState::disconnected);
    metrics.mirror.sync();
  }

  void disconnect(const char* why) {
    if (!conn) return;
    conn.reset();
    window_open = false;
    sc.connected.store(0, std::memory_order_relaxed);
    lost();
    spdlog::warn("modbus source '{}': connection to {} closed ({})", name, endpoint(), why);
  }

  [[nodiscard]] std::string endpoint() const { return endpoint_of(s); }

  void log_failure(const std::string& what) {
    // Once per outage: a dead device retried for hours must not flood the journal.
    if (failure_logged) return;
    failure_logged = true;
    spdlog::warn("modbus source '{}': {} ({}); retrying with backoff", name, what, endpoint());
  }

  ReadResult read(const ReadRequest& r, std::uint16_t* dest) {
    if (s.pause_between_requests_s > 0) {
      sleep_until(stop, last_request_end + seconds(s.pause_between_requests_s));
    }
    bump(mc.requests);
    const int rc = r.function == RegisterFunction::holding
                       ? modbus_read_registers(conn.get(), r.address, r.count, dest)
                       : modbus_read_input_registers(conn.get(), r.address, r.count, dest);
    const int err = errno;
    last_request_end = Clock::now();
    if (rc != r.count) last_errno = err;
    if (rc == r.count) return ReadResult::ok;
    if (rc >= 0) {
      bump(mc.bad_frames);
      bump(sc.bad_input);
      return ReadResult::bad_frame;
    }
    if (err >= EMBXILFUN && err <= EMBXGTAR) {
      const int code = err - MODBUS_ENOBASE;
      bump(mc.exceptions[code > 0 && code < 12 ? static_cast<std::size_t>(code) : 0]);
      bump(sc.errors);
      return ReadResult::exception;
    }
    if (err == EMBBADCRC || err == EMBBADDATA || err == EMBBADEXC || err == EMBUNKEXC ||
        err == EMBMDATA || err == EMBBADSLAVE) {
      bump(mc.bad_frames);
      bump(sc.bad_input);
      modbus_flush(conn.get());
      return ReadResult::bad_frame;
    }
    bump(sc.errors);
    if (err == ETIMEDOUT) {
      bump(mc.timeouts);
    } else {
      bump(mc.link_errors);
    }
    return ReadResult::link_down;
  }

  void emit(StreamState& st, std::int64_t first_index, std::span<const double> v, std::int64_t t_ns,
            std::uint32_t flags) {
    if (v.empty()) return;
    if (st.wrote_any && first_index > st.next_expected) {
      st.window_lost += static_cast<std::uint64_t>(first_index - st.next_expected);
      bump(sc.gaps, static_cast<std::uint64_t>(first_index - st.next_expected));
      flags |= kBlockGapBefore;
    }
    st.writer->write(first_index, v, t_ns, flags);
    st.next_expected = first_index + static_cast<std::int64_t>(v.size());
    st.wrote_any = true;
    st.window_samples += v.size();
    bump(mc.samples, v.size());
  }

  ReadResult poll(StreamState& st) {
    const StreamPlan& p = *st.plan;
    Clock::time_point t_start = Clock::now();
    st.polled = t_start;
    for (int attempt = 0;; ++attempt) {
      t_start = Clock::now();
      for (const auto& r : p.requests) {
        const ReadResult rr = read(r, st.regs.data() + r.buffer_offset);
        if (rr != ReadResult::ok) return rr;
      }
      if (!p.verify_counter) break;
      std::array<std::uint16_t, 2> again{};
      const ReadResult rr = read(p.counter_request, again.data());
      if (rr != ReadResult::ok) return rr;
      if (std::equal(again.begin(), again.begin() + p.counter_request.count,
                     st.regs.begin() + p.counter_offset)) {
        break;
      }
      bump(mc.torn_reads);
      if (attempt == 2) return ReadResult::ok;  // the device keeps moving; try next period
    }
    const std::span<const std::uint16_t> regs(st.regs);
    if (!p.block_mode) {
      double v = 0.0;
      const DecodeStatus ds = decode(p.format, regs.subspan(p.samples_offset), v);
      if (ds != DecodeStatus::ok) {
        bump(mc.rejected_values);
        return ReadResult::ok;  // the tick stays empty: a gap in the stream's indices
      }
      emit(st, st.tick, std::span<const double>(&v, 1), mono_ns(t_start), 0);
      return ReadResult::ok;
    }
    const auto counter =
        decode_raw(p.counter_format.type, p.counter_format.order, regs.subspan(p.counter_offset));
    if (!counter) {
      bump(sc.bad_input);
      return ReadResult::bad_frame;
    }
    if (p.pulse_counter) return pulse_report(st, *counter, regs, t_start);
    const double rate = st.writer->binding().nominal_rate_hz;
    const double expected =
        st.have_last_read && rate > 0
            ? std::chrono::duration<double>(t_start - st.last_read).count() * rate
            : -1.0;
    st.last_read = t_start;
    st.have_last_read = true;
    const auto u = st.tracker.update(static_cast<std::uint32_t>(*counter), expected);
    std::uint32_t flags = 0;
    if (u.repeated) {
      bump(mc.repeated_reads);
      return ReadResult::ok;
    }
    if (u.restart) {
      bump(mc.device_restarts);
      flags |= kBlockRestart;
    }
    if (u.lost > 0) {
      bump(mc.lost_samples, u.lost);
      flags |= kBlockGapBefore;
    }
    const unsigned words = register_count(p.format.type);
    const std::span<double> out(st.values.data(), u.count);
    const std::span<bool> valid(st.valid.get(), u.count);
    const std::size_t ok =
        decode_many(p.format, regs.subspan(p.samples_offset + std::size_t{u.first_slot} * words),
                    out, valid, decode_counters);
    bump(mc.rejected_values, u.count - ok);
    // Sample times: the newest sample was acquired about when the request went out.
    const std::int64_t end_index = u.first_index + u.count;
    const double ns_per_sample = rate > 0 ? 1e9 / rate : 0.0;
    for (std::uint32_t i = 0; i < u.count;) {
      if (!valid[i]) {
        ++i;
        continue;
      }
      std::uint32_t j = i;
      while (j < u.count && valid[j]) ++j;
      const std::int64_t idx = u.first_index + i;
      const auto t_ns =
          mono_ns(t_start) -
          static_cast<std::int64_t>(static_cast<double>(end_index - idx) * ns_per_sample);
      emit(st, idx, std::span<const double>(out.data() + i, j - i), t_ns, flags);
      flags &= ~static_cast<std::uint32_t>(kBlockGapBefore | kBlockRestart);
      i = j;
    }
    return ReadResult::ok;
  }

  /// A pulse-counter report (block counts: pulses): a forward step writes the sample index of
  /// the counter's last increment at the pulse number (skipped pulses leave a gap, which the tacho
  /// decoder fills by interpolation); a repeat or a backward step writes nothing.
  ReadResult pulse_report(StreamState& st, double counter, std::span<const std::uint16_t> regs,
                          Clock::time_point t_start) {
    const StreamPlan& p = *st.plan;
    double position = 0.0;
    if (decode(p.format, regs.subspan(p.samples_offset), position) != DecodeStatus::ok) {
      // The counter is not taken either: the next good report covers this pulse (a gap).
      bump(mc.rejected_values);
      return ReadResult::ok;
    }
    PulseCounter& pc = *st.pulses;
    const std::uint64_t reverse0 = pc.reverse(), wraps0 = pc.wraps(), repeats0 = pc.repeats();
    const double out = pc.report(static_cast<std::uint64_t>(counter), position);
    if (pc.wraps() != wraps0) bump(mc.pulse_wraps);
    if (pc.reverse() != reverse0) bump(mc.pulse_reverse);
    if (pc.repeats() != repeats0) bump(mc.repeated_reads);
    if (std::isnan(out)) return ReadResult::ok;
    emit(st, static_cast<std::int64_t>(pc.pulses()), std::span<const double>(&out, 1),
         mono_ns(t_start), 0);
    return ReadResult::ok;
  }

  /// Brings a stream's schedule back to the present after an outage or a slow poll.
  static void realign(StreamState& st, Clock::time_point now) {
    if (st.plan->block_mode) {
      if (st.next_due + st.period < now) st.next_due = now;
      return;
    }
    // Plain mode labels each sample with the nearest tick of its sample clock, so a poll that is
    // up to half a period late keeps its tick and a later one leaves the tick empty (a gap).
    const double ticks = std::chrono::duration<double>(now - st.t0).count() /
                         std::chrono::duration<double>(st.period).count();
    st.tick = std::max(st.tick, static_cast<std::int64_t>(std::llround(ticks)));
    st.next_due = st.t0 + st.tick * st.period;
  }

  /// Closes a rate-check window every kRateWindowS while connected. A stream with a nominal rate
  /// is behind when the window lost more than kBehindTolerance of its nominal samples (index
  /// gaps: block-mode window overruns, late or failed plain polls), or when its indices advanced
  /// less than the nominal rate allows, beyond one poll's worth (nothing arriving at all, e.g.
  /// every request answered with an exception). Outages are not windows (the connection state
  /// shows them).
  void check_rate(std::vector<StreamState>& states, Clock::time_point now) {
    const double elapsed = std::chrono::duration<double>(now - window_start).count();
    if (window_open && elapsed < kRateWindowS) return;
    // After a (re)connect, the first window opens once every stream has polled: a stream's first
    // poll carries the outage's gap, which is not falling behind.
    const auto polled = [this](const StreamState& st) { return st.polled >= connected_at; };
    if (!window_open && !std::all_of(states.begin(), states.end(), polled)) return;
    if (window_open) {
      bool behind = false;
      for (const auto& st : states) {
        const double rate = st.writer->binding().nominal_rate_hz;
        // A pulse counter's rate is the clock its positions count, not a pulse rate.
        if (rate <= 0 || st.plan->pulse_counter) continue;
        const double expected = rate * elapsed;
        const double per_poll = st.plan->block_mode ? rate * st.plan->poll_period_s : 1.0;
        const auto lost = static_cast<double>(st.window_lost);
        const auto progress = static_cast<double>(st.window_samples) + lost;
        if (lost > kBehindTolerance * expected ||
            progress < (1.0 - kBehindTolerance) * expected - per_poll) {
          behind = true;
        }
      }
      metrics.behind.window(behind);
    }
    for (auto& st : states) st.window_samples = st.window_lost = 0;
    window_start = now;
    window_open = true;
  }

  void loop(std::vector<StreamState>& states) {
    Clock::duration backoff = seconds(s.reconnect_initial_s);
    const Clock::duration backoff_max = seconds(s.reconnect_max_s);
    const Clock::duration flush_period = seconds(s.flush_period_s);
    int consecutive_bad = 0;
    while (!stop.stop_requested()) {
      if (!conn && !connect()) {
        if (!sleep_until(stop, Clock::now() + backoff)) break;
        backoff = std::min(backoff * 2, backoff_max);
        continue;
      }
      const Clock::time_point now = Clock::now();
      for (auto& st : states) realign(st, now);
      auto& st = *std::min_element(states.begin(), states.end(), [](const auto& a, const auto& b) {
        return a.next_due < b.next_due;
      });
      if (!sleep_until(stop, st.next_due)) break;
      const ReadResult r = poll(st);
      if (st.plan->block_mode) {
        st.next_due += st.period;
      } else {
        ++st.tick;
        st.next_due = st.t0 + st.tick * st.period;
      }
      bool down = r == ReadResult::link_down;
      if (r == ReadResult::bad_frame) {
        down = ++consecutive_bad >= 3;  // a garbled line, not noise: start afresh
      } else {
        consecutive_bad = 0;
      }
      if (r == ReadResult::ok || r == ReadResult::exception)
        backoff = seconds(s.reconnect_initial_s);
      metrics.mirror.sync();  // a few relaxed loads and stores per poll
      if (r != ReadResult::link_down) check_rate(states, Clock::now());
      const Clock::time_point after = Clock::now();
      for (auto& w : states) {
        if (down || after - w.last_flush >= flush_period) {
          w.writer->flush();
          w.last_flush = after;
        }
      }
      if (down) {
        disconnect(r == ReadResult::bad_frame ? "repeated bad frames"
                                              : modbus_strerror(last_errno));
        consecutive_bad = 0;
        if (!sleep_until(stop, Clock::now() + backoff)) break;
        backoff = std::min(backoff * 2, backoff_max);
      }
    }
    for (auto& w : states) w.writer->flush();
    disconnect("source stopping");
    lost();
  }
};

ModbusSource::ModbusSource(ModbusSettings settings)
    : settings_(std::move(settings)),
      plans_(compile_plans(settings_)),
      counters_(std::make_shared<ModbusCounters>()) {}

ModbusSource::~ModbusSource() = default;

std::vector<std::string> ModbusSource::stream_names() const {
  std::vector<std::string> names;
  names.reserve(plans_.size());
  for (const auto& p : plans_) names.push_back(p.name);
  return names;
}

void ModbusSource::run(SourceContext& ctx) {
  if (ctx.writers.size() != plans_.size()) {
    throw std::invalid_argument("modbus source '" + ctx.source_name + "': got " +
                                std::to_string(ctx.writers.size()) + " writers for " +
                                std::to_string(plans_.size()) + " streams");
  }
  SourceCounters fallback;
  SourceCounters& sc = ctx.counters != nullptr ? *ctx.counters : fallback;
  sc.connected.store(0, std::memory_order_relaxed);
  std::vector<StreamState> states(plans_.size());
  const Clock::time_point now = Clock::now();
  for (std::size_t i = 0; i < plans_.size(); ++i) {
    auto& st = states[i];
    st.plan = &plans_[i];
    st.writer = ctx.writers[i];
    if (st.writer == nullptr) throw std::invalid_argument("modbus source: null stream writer");
    st.regs.assign(plans_[i].buffer_registers, 0);
    st.values.assign(plans_[i].block_samples, 0.0);
    st.valid = std::make_unique<bool[]>(plans_[i].block_samples);
    st.tracker = BlockCounterTracker(plans_[i].counter_bits, plans_[i].block_samples);
    if (plans_[i].pulse_counter) st.pulses.emplace(static_cast<int>(plans_[i].counter_bits));
    st.period = seconds(plans_[i].poll_period_s);
    st.t0 = now;
    st.next_due = now;
    st.last_flush = now;
    const double rate = st.writer->binding().nominal_rate_hz;
    if (!plans_[i].block_mode && rate > 0 &&
        std::abs(rate * plans_[i].poll_period_s - 1.0) > 1e-6) {
      // Plain mode makes one sample per poll period, so the stream's clock is the poll clock.
      spdlog::warn(
          "modbus source '{}': stream '{}' is polled every {} s but declared at {} Hz; "
          "its sample indices count poll periods",
          ctx.source_name, plans_[i].name, plans_[i].poll_period_s, rate);
    }
  }
  SourceMetrics local_metrics;  // when run without a host (tests), the series go nowhere
  ModbusMetrics metrics(ctx.metrics != nullptr ? *ctx.metrics : local_metrics, *counters_, sc,
                        endpoint_of(settings_));
  Impl impl{settings_, *counters_, sc, ctx.stop, ctx.source_name, metrics, {}};
  impl.loop(states);
}

std::unique_ptr<ModbusSource> make_modbus_source(const config::RawNode& settings,
                                                 const config::Context& ctx) {
  auto parsed = ModbusSettings::schema().parse(settings.node, ctx);
  if (!parsed) return nullptr;
  return std::make_unique<ModbusSource>(std::move(*parsed));
}

}  // namespace vibfuse::acquisition::modbus

namespace vibfuse::acquisition {

const SourceDescriptor& modbus_source_descriptor() {
  static const SourceDescriptor d{
      "modbus",
      "Polls a Modbus TCP or RTU device: plain registers or buffered sample blocks with a "
      "sample counter.",
      [] { return modbus::ModbusSettings::schema().markdown(); },
      [](const config::RawNode& settings, const config::Context& ctx)
          -> std::unique_ptr<SourcePlugin> { return modbus::make_modbus_source(settings, ctx); }};
  return d;
}

}  // namespace vibfuse::acquisition
