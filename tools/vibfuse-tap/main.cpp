// vibfuse-tap: subscribes to a vibfuse stream server and writes CSV, float32 WAV files (one per
// channel), or prints live per-channel statistics once per second.
#include <fmt/format.h>

#include <CLI/CLI.hpp>

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "vibfuse/recorder/wav.hpp"
#include "vibfuse/stream/client.hpp"
#include "vibfuse/stream/stream_publisher.hpp"

namespace {

volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) {
  g_stop = 1;
}

/// Per-channel statistics over the current one-second window.
struct Stats {
  double sum2 = 0.0;
  double peak = 0.0;
  std::uint64_t samples = 0;
  std::uint64_t dropped = 0;
  std::uint64_t gaps = 0;
  std::int64_t next_index = -1;
};

}  // namespace

int main(int argc, char** argv) {
  std::string connect = "127.0.0.1:7878";
  std::vector<std::string> channels;
  std::string csv_path;
  std::string wav_prefix;
  bool list = false;
  bool stats_flag = false;
  double duration_s = 0.0;
  long long max_blocks = 0;
  CLI::App app{
      "vibfuse-tap: subscribes to a vibfuse stream server and writes CSV, float32 WAV "
      "files (one per channel) or live statistics (docs/streaming.md)",
      "vibfuse-tap"};
  app.add_option("--connect", connect, "stream server")
      ->option_text("HOST:PORT")
      ->capture_default_str();
  app.add_option("--channel", channels, "channel to subscribe (repeatable; default: all)")
      ->option_text("NAME")
      ->allow_extra_args(false);
  app.add_flag("--list", list, "print the server's channels and exit");
  auto* csv_opt = app.add_option("--csv", csv_path,
                                 "write channel,index,time_ns,accel_m_s2 rows ('-' = stdout)")
                      ->option_text("FILE|-");
  auto* wav_opt =
      app.add_option("--wav", wav_prefix,
                     "write PREFIX<channel>.wav per channel (mono float32, IEEE format 3)")
          ->option_text("PREFIX");
  // --stats is the default mode; given with --csv or --wav it used to be overridden silently.
  app.add_flag("--stats", stats_flag,
               "print RMS, peak and sample rate per channel every second (default)")
      ->excludes(csv_opt)
      ->excludes(wav_opt);
  app.add_option("--duration-s", duration_s, "stop after S seconds")
      ->option_text("S")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--blocks", max_blocks, "stop after N data blocks")
      ->option_text("N")
      ->check(CLI::NonNegativeNumber);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);  // the help (rc 0) or the error, on stderr
    return rc == 0 ? 0 : 2;
  }
  std::string host;
  std::uint16_t port = 0;
  if (!vibfuse::stream::parse_host_port(connect, host, port)) {
    std::fprintf(stderr, "vibfuse-tap: --connect wants HOST:PORT, got '%s'\n", connect.c_str());
    return 2;
  }
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  std::signal(SIGPIPE, SIG_IGN);

  try {
    vibfuse::stream::StreamClient client;
    client.connect(host, port);
    if (!client.accepted()) {
      std::fprintf(stderr, "vibfuse-tap: refused by server: %s\n", client.refusal().text.c_str());
      return 3;
    }
    const auto& hello = client.hello();
    if (list) {
      for (const auto& c : hello.channels)
        std::printf("%u\t%s\t%.6g Hz\n", c.id, c.name.c_str(), c.fs_hz);
      return 0;
    }
    std::map<std::uint32_t, std::string> names;
    for (const auto& c : hello.channels) names[c.id] = c.name;
    const auto ids = client.subscribe(channels);
    for (const auto& w : client.warnings())
      std::fprintf(stderr, "vibfuse-tap: %s\n", w.text.c_str());
    if (ids.empty()) {
      std::fprintf(stderr, "vibfuse-tap: no channel subscribed\n");
      return 3;
    }

    std::FILE* csv = nullptr;
    if (!csv_path.empty()) {
      csv = csv_path == "-" ? stdout : std::fopen(csv_path.c_str(), "w");
      if (csv == nullptr) {
        std::perror(csv_path.c_str());
        return 1;
      }
      std::fputs("channel,index,time_ns,accel_m_s2\n", csv);
    }
    std::map<std::uint32_t, std::unique_ptr<vibfuse::recorder::WavWriter>> wavs;
    const bool stats_mode = csv == nullptr && wav_prefix.empty();
    std::map<std::uint32_t, Stats> stats;
    const auto t0 = std::chrono::steady_clock::now();
    auto window_start = t0;
    long long blocks = 0;
    int rc = 0;
    vibfuse::stream::Received r;
    while (g_stop == 0) {
      const auto now = std::chrono::steady_clock::now();
      if (duration_s > 0 && now - t0 >= std::chrono::duration<double>(duration_s)) break;
      if (max_blocks > 0 && blocks >= max_blocks) break;
      if (stats_mode && now - window_start >= std::chrono::seconds(1)) {
        const double secs = std::chrono::duration<double>(now - window_start).count();
        for (auto& [id, s] : stats) {
          const double rms = s.samples ? std::sqrt(s.sum2 / static_cast<double>(s.samples)) : 0.0;
          std::printf(
              "%-16s rate %9.1f Hz  rms %10.5g m/s^2  peak %10.5g m/s^2  dropped %llu  gaps %llu\n",
              names[id].c_str(), static_cast<double>(s.samples) / secs, rms, s.peak,
              static_cast<unsigned long long>(s.dropped), static_cast<unsigned long long>(s.gaps));
          const auto keep = s.next_index;
          s = Stats{};
          s.next_index = keep;
        }
        std::fflush(stdout);
        window_start = now;
      }
      if (!client.read(r, 0.25)) {
        if (g_stop == 0 &&
            std::chrono::steady_clock::now() - now < std::chrono::milliseconds(200)) {
          std::fprintf(stderr, "vibfuse-tap: server closed the connection\n");
          rc = 1;
          break;
        }
        continue;
      }
      if (r.type == vibfuse::stream::MsgType::kError) {
        std::fprintf(stderr, "vibfuse-tap: server: %s\n", r.error.text.c_str());
        continue;
      }
      if (r.type != vibfuse::stream::MsgType::kData) continue;
      ++blocks;
      const auto& d = r.data;
      auto& s = stats[d.channel];
      s.dropped += d.dropped;
      if (s.next_index >= 0 && d.first_index != s.next_index) ++s.gaps;
      s.next_index = d.first_index + d.count;
      if (stats_mode) {
        for (const float v : r.samples) {
          s.sum2 += static_cast<double>(v) * static_cast<double>(v);
          s.peak = std::max(s.peak, std::abs(static_cast<double>(v)));
        }
        s.samples += d.count;
      }
      if (csv != nullptr) {
        for (std::uint32_t i = 0; i < d.count; ++i) {
          const auto t = d.time_ns + static_cast<std::int64_t>(std::llround(i * 1e9 / d.fs_hz));
          std::fprintf(csv, "%s,%lld,%lld,%.9g\n", names[d.channel].c_str(),
                       static_cast<long long>(d.first_index + i), static_cast<long long>(t),
                       static_cast<double>(r.samples[i]));
        }
      }
      if (!wav_prefix.empty()) {
        auto& w = wavs[d.channel];
        if (!w) {
          w = std::make_unique<vibfuse::recorder::WavWriter>();
          std::string err;
          const auto path = wav_prefix + names[d.channel] + ".wav";
          if (!w->open(path, static_cast<std::uint32_t>(std::lround(d.fs_hz)), err)) {
            std::fprintf(stderr, "vibfuse-tap: %s\n", err.c_str());
            return 1;
          }
        }
        if (!w->write(r.samples.data(), r.samples.size())) {
          std::fprintf(stderr, "vibfuse-tap: write to %s failed\n", w->path().c_str());
          return 1;
        }
        if (blocks % 64 == 0) w->update_header();
      }
    }
    if (csv != nullptr && csv != stdout) std::fclose(csv);
    for (auto& [id, w] : wavs) w->close();
    std::uint64_t dropped = 0;
    for (const auto& [id, s] : stats) dropped += s.dropped;
    std::fprintf(stderr, "vibfuse-tap: %lld blocks received, %llu dropped by the server\n", blocks,
                 static_cast<unsigned long long>(dropped));
    return rc;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "vibfuse-tap: %s\n", e.what());
    return 1;
  }
}
