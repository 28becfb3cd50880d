// The `simulated` source plugin. One plugin instance runs on its host's thread; all buffers are
// sized in run() before the first sample, so the production loop does not allocate. Over 400
// lines: the settings, the three feeds (live scenario, precomputed loop, CSV replay) and the
// pacing loop share the Stamp and writer plumbing of this one file; the CSV parsing is csv.cpp.
#include "vibfuse/acquisition/simulated.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <stdexcept>
#include <thread>

#include "vibfuse/scenarios/scenario.hpp"

namespace vibfuse::acquisition {

namespace {

/// One fused measurement point: which streams get the piezo (high-rate) and quartz (low-rate)
/// samples, and (scenario/precomputed modes) which scenario generates them. Plain data.
struct SimChannel {
  std::string piezo_stream;
  std::string quartz_stream;
  std::string tacho_stream;
  scenarios::ScenarioSpec scenario;
  static const config::Schema<SimChannel>& schema() {
    static const config::Schema<SimChannel> s = [] {
      config::Schema<SimChannel> sc("simulated channel");
      sc.field("piezo_stream", &SimChannel::piezo_stream,
               {.doc = "stream receiving the high-rate (piezo, sensor 2) samples; empty = none"})
          .field("quartz_stream", &SimChannel::quartz_stream,
                 {.doc = "stream receiving the low-rate (quartz, sensor 1) samples; empty = none"})
          .field("tacho_stream", &SimChannel::tacho_stream,
                 {.doc = "stream receiving the simulated tacho's pulse positions (a `kind: "
                         "pulses` stream; scenario mode, mine-runup); empty = none"})
          .field("scenario", &SimChannel::scenario,
                 {.doc = "scenario generator settings (name, seed, band_hz, ...; "
                         "docs/scenarios.md); not allowed in replay mode"})
          .check([](const SimChannel& ch, const YAML::Node& map, const config::Context& c) {
            if (ch.piezo_stream.empty() && ch.quartz_stream.empty()) {
              c.error(map, "a channel needs piezo_stream, quartz_stream or both");
            }
            if (!ch.piezo_stream.empty() && ch.piezo_stream == ch.quartz_stream) {
              c.child("quartz_stream").error(map, "must differ from piezo_stream");
            }
            if (!ch.tacho_stream.empty() && ch.scenario.name != "mine-runup") {
              c.child("tacho_stream")
                  .error(map["tacho_stream"], "only the mine-runup scenario has a tacho");
            }
          });
      return sc;
    }();
    return s;
  }
};

/// The plugin's settings. Plain data.
struct SimSettings {
  std::string mode = "scenario";
  std::string speed = "realtime";
  double block_period_s = 0.02;
  double duration_s = 0.0;
  bool loop = false;
  double precompute_s = 10.0;
  std::string file;
  std::vector<SimChannel> channels;

  static const config::Schema<SimSettings>& schema() {
    static const config::Schema<SimSettings> s = [] {
      config::Schema<SimSettings> sc("simulated source");
      sc.field("mode", &SimSettings::mode,
               {.doc = "`scenario`: generate live; `replay`: play a vibfuse-csv v1 file; "
                       "`precomputed`: generate precompute_s once, then loop it (benchmarks).",
                .choices = {"scenario", "replay", "precomputed"}})
          .field(
              "speed", &SimSettings::speed,
              {.doc = "`realtime` (paced by CLOCK_MONOTONIC; a full queue drops blocks, counted, "
                      "as with a real sensor), a positive factor of real time (e.g. 10, same), "
                      "or `max` (unpaced; waits while a queue is over half full, so nothing "
                      "is lost and a benchmark measures the consumer)"})
          .field("block_period_s", &SimSettings::block_period_s,
                 {.doc = "samples are produced and flushed in steps of this much signal time, s",
                  .min = 1e-4,
                  .max = 10.0})
          .field("duration_s", &SimSettings::duration_s,
                 {.doc = "signal time after which the source idles until stopped, s; 0 = endless",
                  .min = 0.0})
          .field("loop", &SimSettings::loop,
                 {.doc = "replay: rewind at end of file, sample indices continuing"})
          .field("precompute_s", &SimSettings::precompute_s,
                 {.doc = "precomputed: signal generated once at start and looped, s",
                  .min = 1e-3,
                  .max = 600.0})
          .field("file", &SimSettings::file, {.doc = "replay: path of the vibfuse-csv v1 file"})
          .field("channels", &SimSettings::channels,
                 {.doc = "measurement points: piezo_stream, quartz_stream, scenario",
                  .required = true})
          .check([](const SimSettings& st, const YAML::Node& map, const config::Context& c) {
            if (st.speed != "realtime" && st.speed != "max") {
              const auto f = csv::parse_number(st.speed);
              if (!f || *f <= 0) {
                c.child("speed").error(
                    map["speed"],
                    "'" + st.speed + "' is not `realtime`, `max` or a positive number");
              }
            }
            if (st.channels.empty()) c.child("channels").error(map, "at least one channel");
            if (st.mode == "replay") {
              if (st.file.empty()) c.child("file").error(map, "replay mode needs `file`");
              for (std::size_t i = 0; i < st.channels.size(); ++i) {
                const YAML::Node ch = map["channels"][i];
                if (ch["tacho_stream"]) {
                  c.child("channels")
                      .index(i)
                      .child("tacho_stream")
                      .error(ch["tacho_stream"], "only in scenario mode");
                }
                if (ch["scenario"]) {
                  c.child("channels")
                      .index(i)
                      .child("scenario")
                      .error(ch["scenario"], "not used in replay mode (the file sets the rates)");
                }
              }
            } else if (!st.file.empty()) {
              c.child("file").error(map["file"], "only used in replay mode");
            }
            if (st.loop && st.mode != "replay") {
              c.child("loop").error(map["loop"],
                                    "only used in replay mode (precomputed always loops)");
            }
            std::vector<std::string> seen;
            for (std::size_t i = 0; i < st.channels.size(); ++i) {
              if (st.mode == "precomputed" && !st.channels[i].tacho_stream.empty()) {
                c.child("channels")
                    .index(i)
                    .child("tacho_stream")
                    .error(map["channels"][i]["tacho_stream"], "only in scenario mode");
              }
              for (const auto* n : {&st.channels[i].piezo_stream, &st.channels[i].quartz_stream,
                                    &st.channels[i].tacho_stream}) {
                if (n->empty()) continue;
                if (std::find(seen.begin(), seen.end(), *n) != seen.end()) {
                  c.child("channels")
                      .index(i)
                      .error(map["channels"][i], "stream '" + *n + "' is fed twice");
                }
                seen.push_back(*n);
              }
            }
          });
      return sc;
    }();
    return s;
  }
};

std::int64_t mono_now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

/// A stream's configured rate must be the rate the plugin produces (fusion relies on it); a
/// binding without a rate (0) is not checked. Throws, which the host counts and logs.
void check_rate(const StreamWriter* w, double produced_hz) {
  if (w == nullptr) return;
  const double want = w->binding().nominal_rate_hz;
  if (want > 0 && std::abs(want - produced_hz) > 1e-9 * produced_hz) {
    throw std::runtime_error("stream '" + w->binding().name + "' is configured at " +
                             std::to_string(want) + " Hz but the simulation produces " +
                             std::to_string(produced_hz) + " Hz");
  }
}

/// Maps signal time to CLOCK_MONOTONIC acquisition stamps (SampleBlock::mono_time_ns: when
/// samples[0] was acquired). Samples are written only once the step that holds them has ended,
/// so a block's newest sample is never stamped later than the moment it is handed over, as with
/// the Modbus and CAN sources (their newest sample is stamped at reception). Paced modes stamp
/// each sample with its scheduled time; `max` places the step's end at the moment the chunk is
/// made (`end_ns`) and the earlier samples one nominal period apart before it. Plain data.
struct Stamp {
  bool paced = true;
  std::int64_t t0_ns = 0;   ///< paced: monotonic time of signal time 0, ns
  double speed = 1.0;       ///< paced: signal seconds per wall second
  double end_s = 0.0;       ///< max: signal time at which the current step ends, s
  std::int64_t end_ns = 0;  ///< max: monotonic time the current step is emitted at, ns
  [[nodiscard]] std::int64_t at(double signal_t_s) const {
    return paced ? t0_ns + std::llround(signal_t_s / speed * 1e9)
                 : end_ns - std::llround((end_s - signal_t_s) * 1e9);
  }
};

/// Produces samples of one or more streams up to a given signal time. Owned by the plugin's
/// run(); not thread-safe.
class Feed {
 public:
  virtual ~Feed() = default;
  /// Writes every sample with signal time < t_s. Returns false when the feed has ended.
  virtual bool advance(double t_s, const Stamp& stamp) = 0;
};

/// Live scenario generation for one channel.
class ScenarioFeed final : public Feed {
 public:
  ScenarioFeed(const scenarios::ScenarioSpec& spec, StreamWriter* piezo, StreamWriter* quartz,
               StreamWriter* tacho, double max_step_s)
      : gen_(scenarios::Scenario::make(spec)), piezo_(piezo), quartz_(quartz), tacho_(tacho) {
    const auto& info = gen_->info();
    fs2_ = info.fs2_hz;
    fs1_ = info.fs1_hz;
    check_rate(piezo_, fs2_);
    check_rate(quartz_, fs1_);
    const auto max_chunk = static_cast<std::size_t>(std::ceil(max_step_s * fs2_)) + 2;
    x2_.resize(max_chunk);
    x1_.resize(gen_->low_capacity(max_chunk));
    check_rate(tacho_, fs2_);  // pulse positions count high-rate samples
    pulses_.resize(kBlockCapacity);
  }

  bool advance(double t_s, const Stamp& stamp) override {
    // Samples k2 with k2 / fs2 < t_s, in chunks no larger than the buffers.
    const auto target = static_cast<std::int64_t>(std::ceil(t_s * fs2_ - 1e-9));
    while (gen_->position() < target) {
      const auto n =
          std::min<std::int64_t>(target - gen_->position(), static_cast<std::int64_t>(x2_.size()));
      std::span<double> x2(x2_.data(), static_cast<std::size_t>(n));
      const auto idx = gen_->next(x2, {}, {}, x1_);
      if (piezo_) {
        piezo_->write(idx.first_k2, x2, stamp.at(static_cast<double>(idx.first_k2) / fs2_));
      }
      if (quartz_ && idx.n_x1 > 0) {
        quartz_->write(idx.first_k1, std::span<const double>(x1_.data(), idx.n_x1),
                       stamp.at(static_cast<double>(idx.first_k1) / fs1_));
      }
      // Pulse blocks: first_index counts pulses, each value is a pulse's position.
      for (std::size_t m = 0; (m = gen_->take_pulses(pulses_)) > 0;) {
        if (tacho_) {
          tacho_->write(pulse_count_, std::span<const double>(pulses_.data(), m),
                        stamp.at(pulses_[0] / fs2_));
        }
        pulse_count_ += static_cast<std::int64_t>(m);
      }
    }
    return true;
  }

 private:
  std::unique_ptr<scenarios::Scenario> gen_;
  StreamWriter* piezo_;
  StreamWriter* quartz_;
  StreamWriter* tacho_;
  std::vector<double> pulses_;
  std::int64_t pulse_count_ = 0;
  double fs2_ = 1.0;
  double fs1_ = 1.0;
  std::vector<double> x2_;
  std::vector<double> x1_;
};

/// Precomputed mode: precompute_s of the scenario generated once, then replayed in a loop with
/// continuing indices, so a benchmark measures the daemon rather than the random generator.
class PrecomputedFeed final : public Feed {
 public:
  PrecomputedFeed(const scenarios::ScenarioSpec& spec, StreamWriter* piezo, StreamWriter* quartz,
                  double precompute_s)
      : piezo_(piezo), quartz_(quartz) {
    auto gen = scenarios::Scenario::make(spec);
    const auto& info = gen->info();
    fs2_ = info.fs2_hz;
    ratio_ = info.ratio;
    check_rate(piezo_, fs2_);
    check_rate(quartz_, info.fs1_hz);
    // A whole number of low-rate periods, so the low-rate samples stay on k2 = r*k1 across loops.
    const auto periods =
        std::max<std::int64_t>(1, std::llround(precompute_s * fs2_ / static_cast<double>(ratio_)));
    const auto n = periods * ratio_;
    x2_.resize(static_cast<std::size_t>(n));
    x1_.resize(gen->low_capacity(static_cast<std::size_t>(n)));
    const auto idx = gen->next(x2_, {}, {}, x1_);
    x1_.resize(idx.n_x1);
    if (idx.first_k2 != 0 || idx.first_k1 != 0 || x1_.size() != static_cast<std::size_t>(periods)) {
      throw std::logic_error("precomputed: scenario chunk not aligned on the low-rate clock");
    }
  }

  bool advance(double t_s, const Stamp& stamp) override {
    const auto target = static_cast<std::int64_t>(std::ceil(t_s * fs2_ - 1e-9));
    const auto n = static_cast<std::int64_t>(x2_.size());
    while (pos_ < target) {
      const auto local = pos_ % n;
      const auto take = std::min(target - pos_, n - local);
      if (piezo_) {
        piezo_->write(pos_,
                      std::span<const double>(x2_.data() + local, static_cast<std::size_t>(take)),
                      stamp.at(static_cast<double>(pos_) / fs2_));
      }
      if (quartz_) {
        // Low-rate samples k1 with r*k1 in [pos_, pos_ + take).
        const auto r = static_cast<std::int64_t>(ratio_);
        const auto k1_begin = (pos_ + r - 1) / r;
        const auto k1_end = (pos_ + take + r - 1) / r;
        if (k1_end > k1_begin) {
          const auto l1 = k1_begin % static_cast<std::int64_t>(x1_.size());
          quartz_->write(
              k1_begin,
              std::span<const double>(x1_.data() + l1, static_cast<std::size_t>(k1_end - k1_begin)),
              stamp.at(static_cast<double>(k1_begin * r) / fs2_));
        }
      }
      pos_ += take;
    }
    return true;
  }

 private:
  StreamWriter* piezo_;
  StreamWriter* quartz_;
  double fs2_ = 1.0;
  int ratio_ = 1;
  std::int64_t pos_ = 0;
  std::vector<double> x2_;
  std::vector<double> x1_;
};

/// Replay of a vibfuse-csv v1 file: row k (after the two header lines) is high-rate index k.
/// A malformed row or cell is counted (bad_input) and skipped; its index is consumed, so the
/// StreamWriter sees a jump and flags the gap instead of shifting the stream.
class ReplayFeed final : public Feed {
 public:
  ReplayFeed(std::string path, const std::vector<SimChannel>& channels,
             const std::vector<StreamWriter*>& writers, bool loop, SourceCounters& counters)
      : path_(std::move(path)), loop_(loop), counters_(counters) {
    open();
    for (std::size_t c = 0; c < channels.size(); ++c) {
      bind(channels[c].piezo_stream, writers[2 * c], false);
      bind(channels[c].quartz_stream, writers[2 * c + 1], true);
    }
    fields_.reserve(names_.size());
  }

  bool advance(double t_s, const Stamp& stamp) override {
    const auto target = static_cast<std::int64_t>(std::ceil(t_s * header_.rate_hz - 1e-9));
    while (next_k2_ < target) {
      if (!std::getline(in_, line_)) {
        if (!loop_ || rows_this_pass_ == 0) return false;
        open();  // rewind: indices continue from next_k2_
        continue;
      }
      ++rows_this_pass_;
      row(next_k2_++, stamp);
    }
    return true;
  }

 private:
  struct Column {
    std::size_t index = 0;
    StreamWriter* writer = nullptr;
    bool low_rate = false;
  };

  void bad() { counters_.bad_input.fetch_add(1, std::memory_order_relaxed); }

  void open() {
    in_.close();
    in_.clear();
    in_.open(path_);
    if (!in_) throw std::runtime_error("replay: cannot open '" + path_ + "'");
    std::string magic;
    std::string header;
    if (!std::getline(in_, magic) || !std::getline(in_, header)) {
      bad();
      throw std::runtime_error("replay: '" + path_ + "' lacks the two header lines");
    }
    std::string err;
    const auto h = csv::parse_magic(magic, err);
    if (!h) {
      bad();
      throw std::runtime_error("replay: " + path_ + ":1: " + err);
    }
    if (rows_total_passes_ > 0 && (h->rate_hz != header_.rate_hz || h->ratio != header_.ratio)) {
      throw std::runtime_error("replay: '" + path_ + "' changed while looping");
    }
    header_ = *h;
    std::vector<std::string_view> parts;
    csv::split(header, parts);
    names_.assign(parts.begin(), parts.end());
    ++rows_total_passes_;
    rows_this_pass_ = 0;
  }

  void bind(const std::string& name, StreamWriter* w, bool low) {
    if (name.empty()) return;
    const auto it = std::find(names_.begin(), names_.end(), name);
    if (it == names_.end()) {
      throw std::runtime_error("replay: " + path_ + ":2: no column named '" + name + "'");
    }
    check_rate(w, low ? header_.rate_hz / header_.ratio : header_.rate_hz);
    columns_.push_back(Column{static_cast<std::size_t>(it - names_.begin()), w, low});
    refs_.push_back(csv::ColumnRef{columns_.back().index, low});
    values_.resize(columns_.size());
  }

  void row(std::int64_t k2, const Stamp& stamp) {
    const auto r = static_cast<std::int64_t>(header_.ratio);
    const auto n_bad = csv::decode_row(line_, names_.size(), refs_, k2 % r == 0, fields_, values_);
    if (n_bad > 0) counters_.bad_input.fetch_add(n_bad, std::memory_order_relaxed);
    for (std::size_t i = 0; i < columns_.size(); ++i) {
      if (!values_[i]) continue;
      const double value = *values_[i];
      const auto index = columns_[i].low_rate ? k2 / r : k2;
      columns_[i].writer->write(index, std::span<const double>(&value, 1),
                                stamp.at(static_cast<double>(k2) / header_.rate_hz));
    }
  }

  std::string path_;
  bool loop_;
  SourceCounters& counters_;
  std::ifstream in_;
  csv::Header header_;
  std::vector<std::string> names_;
  std::vector<Column> columns_;
  std::vector<csv::ColumnRef> refs_;           // columns_' positions, for csv::decode_row
  std::vector<std::optional<double>> values_;  // one row's decoded cells, one per column
  std::string line_;
  std::vector<std::string_view> fields_;
  std::int64_t next_k2_ = 0;
  std::int64_t rows_this_pass_ = 0;
  std::int64_t rows_total_passes_ = 0;
};

/// The plugin instance: settings validated at construction; feeds built and paced in run().
class SimulatedSource final : public SourcePlugin {
 public:
  explicit SimulatedSource(SimSettings s) : settings_(std::move(s)) {}

  [[nodiscard]] std::vector<std::string> stream_names() const override {
    std::vector<std::string> out;
    for (const auto& ch : settings_.channels) {
      if (!ch.piezo_stream.empty()) out.push_back(ch.piezo_stream);
      if (!ch.quartz_stream.empty()) out.push_back(ch.quartz_stream);
      if (!ch.tacho_stream.empty()) out.push_back(ch.tacho_stream);
    }
    return out;
  }

  void run(SourceContext& ctx) override {
    // Writers arrive in stream_names() order; spread them to (piezo, quartz) per channel.
    std::vector<StreamWriter*> slots;
    std::vector<StreamWriter*> tachos;  // per channel
    std::size_t w = 0;
    for (const auto& ch : settings_.channels) {
      slots.push_back(ch.piezo_stream.empty() ? nullptr : ctx.writers.at(w++));
      slots.push_back(ch.quartz_stream.empty() ? nullptr : ctx.writers.at(w++));
      tachos.push_back(ch.tacho_stream.empty() ? nullptr : ctx.writers.at(w++));
    }
    const double step = settings_.block_period_s;
    std::vector<std::unique_ptr<Feed>> feeds;
    if (settings_.mode == "replay") {
      feeds.push_back(std::make_unique<ReplayFeed>(settings_.file, settings_.channels, slots,
                                                   settings_.loop, *ctx.counters));
    } else {
      for (std::size_t c = 0; c < settings_.channels.size(); ++c) {
        const auto& spec = settings_.channels[c].scenario;
        if (settings_.mode == "precomputed") {
          feeds.push_back(std::make_unique<PrecomputedFeed>(spec, slots[2 * c], slots[2 * c + 1],
                                                            settings_.precompute_s));
        } else {
          feeds.push_back(std::make_unique<ScenarioFeed>(spec, slots[2 * c], slots[2 * c + 1],
                                                         tachos[c], step));
        }
      }
    }

    Stamp stamp;
    stamp.paced = settings_.speed != "max";
    stamp.speed = settings_.speed == "realtime" || !stamp.paced
                      ? 1.0
                      : csv::parse_number(settings_.speed).value_or(1.0);
    stamp.t0_ns = mono_now_ns();
    // Paced faster (or slower) than real time, samples are acquired 1/speed periods apart.
    for (auto* s : slots) {
      if (s && stamp.paced) s->set_time_scale(1.0 / stamp.speed);
    }
    const auto t0 = std::chrono::steady_clock::time_point(std::chrono::nanoseconds(stamp.t0_ns));
    const double end_s = settings_.duration_s > 0 ? settings_.duration_s : 0.0;
    if (ctx.counters) ctx.counters->connected.store(1, std::memory_order_relaxed);

    bool live = true;
    for (std::int64_t j = 1; live && !ctx.stop.stop_requested(); ++j) {
      // Absolute schedule: step j ends at signal time j*step, so sleep errors never accumulate.
      double t = static_cast<double>(j) * step;
      if (end_s > 0 && t >= end_s) {
        t = end_s;
        live = false;
      }
      if (stamp.paced) {
        // The step's samples (signal time < t) exist only once t has come: emit them then, not
        // at the start of the step, so no block carries samples from the future.
        sleep_until(t0 + std::chrono::nanoseconds(std::llround(t / stamp.speed * 1e9)), ctx.stop);
        if (ctx.stop.stop_requested()) break;
      }
      stamp.end_s = t;
      stamp.end_ns = mono_now_ns();
      bool any = false;
      for (auto& f : feeds) any = f->advance(t, stamp) || any;
      for (auto* s : slots) {
        if (s) s->flush();
      }
      for (auto* s : tachos) {
        if (s) s->flush();
      }
      if (!any) live = false;
      if (!stamp.paced) wait_for_room(slots, ctx.stop);
    }
    if (ctx.counters) ctx.counters->connected.store(0, std::memory_order_relaxed);
    // Finished (duration or end of file): idle until stopped; returning early means failure.
    while (!ctx.stop.stop_requested()) {
      sleep_until(std::chrono::steady_clock::now() + std::chrono::milliseconds(50), ctx.stop);
    }
  }

 private:
  /// Sleeps until `when` in slices, so a stop request is honoured within ~50 ms.
  static void sleep_until(std::chrono::steady_clock::time_point when, const std::stop_token& st) {
    constexpr auto kSlice = std::chrono::milliseconds(50);
    while (!st.stop_requested()) {
      const auto now = std::chrono::steady_clock::now();
      if (now >= when) return;
      std::this_thread::sleep_until(std::min(when, now + kSlice));
    }
  }

  /// `max` speed: back-pressure instead of loss. A simulated source is not a real sensor, so
  /// losing its data would only blur the benchmark measuring the consumer.
  static void wait_for_room(const std::vector<StreamWriter*>& writers, const std::stop_token& st) {
    for (auto* w : writers) {
      if (w == nullptr) continue;
      while (w->queue().fill() > w->queue().capacity() / 2 && !st.stop_requested()) {
        std::this_thread::sleep_for(std::chrono::microseconds(100));
      }
    }
  }

  SimSettings settings_;
};

}  // namespace

const SourceDescriptor& simulated_source_descriptor() {
  static const SourceDescriptor d{
      .type = "simulated",
      .summary = "simulated sensors: scenario generator, CSV replay, or precomputed blocks",
      .settings_markdown =
          [] {
            return SimSettings::schema().markdown() + "\nEach entry of `channels`:\n\n" +
                   SimChannel::schema().markdown();
          },
      .create = [](const config::RawNode& settings,
                   const config::Context& ctx) -> std::unique_ptr<SourcePlugin> {
        auto s = SimSettings::schema().parse(settings.node, ctx);
        if (!s) return nullptr;
        // The scenario parameters the field bounds cannot check (e.g. a band above Nyquist) were
        // checked by ScenarioSpec's schema, which builds each generator once (it opens nothing);
        // building them all a second time here made validation twice as slow.
        return std::make_unique<SimulatedSource>(std::move(*s));
      }};
  return d;
}

}  // namespace vibfuse::acquisition
