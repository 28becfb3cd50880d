#include <Eigen/Core>
#include <unsupported/Eigen/FFT>

#include <cmath>
#include <numbers>

#include "vibfuse/stream/stream_publisher.hpp"

namespace vibfuse::stream {

const config::Schema<StreamSettings>& StreamSettings::schema() {
  static const config::Schema<StreamSettings> s = [] {
    config::Schema<StreamSettings> sc("stream publisher settings");
    sc.field("listen", &StreamSettings::listen,
             {.doc = "host:port of the TCP stream server (port 0 = any free port). Default "
                     "loopback only: put a proxy or firewall rule in front before exposing it."})
        .field("max_clients", &StreamSettings::max_clients,
               {.doc = "stream connections served at once; more are refused with an error "
                       "message and counted.",
                .min = 1,
                .max = 1024})
        .field("client_queue_blocks", &StreamSettings::client_queue_blocks,
               {.doc = "blocks queued per client; when full, that client's new blocks are "
                       "dropped and counted (other clients and fusion are unaffected).",
                .min = 2,
                .max = 65536})
        .field("send_buffer_bytes", &StreamSettings::send_buffer_bytes,
               {.doc = "SO_SNDBUF of client sockets, bytes; 0 keeps the kernel default. Smaller "
                       "bounds the latency a slow client can build up in the kernel.",
                .max = 64 * 1024 * 1024})
        .field("history_samples", &StreamSettings::history_samples,
               {.doc = "latest samples kept per channel for the HTTP waveform/spectrum API "
                       "(largest FFT length).",
                .min = 64,
                .max = 1 << 22})
        .field("live_max_clients", &StreamSettings::live_max_clients,
               {.doc = "live-view WebSockets (/api/v1/live) served at once; more are answered "
                       "503 and counted.",
                .min = 1,
                .max = 256})
        .field("live_rate_hz", &StreamSettings::live_rate_hz,
               {.doc = "live-view frames per second and client.", .min = 1, .max = 30})
        .field("live_max_points", &StreamSettings::live_max_points,
               {.doc = "largest min/max pairs per live frame (a client asks for its plot's "
                       "width in pixels).",
                .min = 16,
                .max = 16384})
        .field("poll_period_s", &StreamSettings::poll_period_s,
               {.doc = "how often the publisher thread takes fused blocks when idle, s.",
                .min = 0.0001,
                .max = 0.1})
        .field("subscribe_timeout_s", &StreamSettings::subscribe_timeout_s,
               {.doc = "a stream client that has not subscribed this long after connecting is "
                       "closed and counted (reason no_subscribe), so idle connections cannot "
                       "hold the max_clients slots, s.",
                .min = 0.1,
                .max = 3600})
        .field("stall_timeout_s", &StreamSettings::stall_timeout_s,
               {.doc = "a stream client whose pending write has not completed for this long is "
                       "closed and counted (reason stalled), s. Its blocks are dropped and "
                       "counted meanwhile, as for any slow client.",
                .min = 0.1,
                .max = 3600});
    sc.check([](const StreamSettings& v, const YAML::Node& map, const config::Context& c) {
      std::string h;
      std::uint16_t p = 0;
      if (!parse_host_port(v.listen, h, p)) {
        c.child("listen").error(map["listen"], "expected host:port, got '" + v.listen + "'");
      }
    });
    return sc;
  }();
  return s;
}

std::vector<double> amplitude_spectrum(const std::vector<double>& x) {
  const std::size_t n = x.size();
  std::vector<double> windowed(n);
  double gain = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    // Periodic Hann: exactly periodic in N, so bin-centred tones do not leak.
    const double w = 0.5 - 0.5 * std::cos(2.0 * std::numbers::pi * static_cast<double>(i) /
                                          static_cast<double>(n));
    windowed[i] = x[i] * w;
    gain += w;
  }
  Eigen::FFT<double> fft;
  std::vector<std::complex<double>> spec;
  fft.fwd(spec, windowed);
  std::vector<double> amp(n / 2 + 1);
  for (std::size_t k = 0; k <= n / 2; ++k) {
    // Single-sided: every bin except DC and Nyquist carries half the tone's energy.
    const double scale = (k == 0 || k == n / 2) ? 1.0 : 2.0;
    amp[k] = scale * std::abs(spec[k]) / gain;
  }
  return amp;
}

}  // namespace vibfuse::stream
