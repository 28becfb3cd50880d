#pragma once
// The "stream" publisher: a Boost.Asio TCP server that streams fused blocks to subscribed clients
// (protocol in protocol.hpp / docs/streaming.md), and the routes it mounts on the daemon's HTTP
// server: the latest waveform and spectrum of each channel and the web UI's live view over a
// WebSocket. All run on the publisher's own thread, in one io_context, so the per-client queues
// and waveform histories need no locks.

#include <atomic>
#include <complex>
#include <cstdint>
#include <string>
#include <vector>

#include "vibfuse/config/schema.hpp"
#include "vibfuse/outputs/publisher.hpp"
#include "vibfuse/web/settings.hpp"

namespace vibfuse::stream {

/// Settings of the stream publisher (see docs/streaming.md). Plain data.
struct StreamSettings {
  std::string listen = "127.0.0.1:7878";
  std::uint32_t max_clients = 8;
  std::uint32_t client_queue_blocks = 256;
  std::uint32_t send_buffer_bytes = 0;
  std::uint32_t history_samples = 16384;
  std::uint32_t live_max_clients = 16;   ///< live-view WebSockets at once
  double live_rate_hz = 15.0;            ///< live-view frames per second
  std::uint32_t live_max_points = 4096;  ///< min/max pairs per live frame (pixels)
  double poll_period_s = 0.002;
  double subscribe_timeout_s = 10.0;  ///< a client must subscribe within this after connecting, s
  double stall_timeout_s = 30.0;      ///< a client whose write is pending longer is closed, s
  static const config::Schema<StreamSettings>& schema();
};

/// Splits "host:port" (port 0 = any free port); false on a malformed text.
using web::parse_host_port;

/// Single-sided amplitude spectrum of `x` (length a power of two >= 8) with a Hann window, scaled
/// by the window's coherent gain so a sine of amplitude A on a bin centre reads A. Result has
/// x.size()/2+1 bins spaced fs/N. Unit: that of x (m/s^2).
std::vector<double> amplitude_spectrum(const std::vector<double>& x);

/// The stream publisher. Thread-safety: run() on the host's thread; stream_port() from any thread.
class StreamPublisher final : public outputs::Publisher {
 public:
  explicit StreamPublisher(StreamSettings s) : settings_(std::move(s)) {}
  void run(outputs::PublisherContext& ctx) override;
  /// The bound TCP stream port (0 until listening); useful when configured with port 0. Once it
  /// is non-zero the publisher's HTTP mount (PublisherContext::http) takes requests too.
  [[nodiscard]] std::uint16_t stream_port() const { return stream_port_.load(); }

 private:
  StreamSettings settings_;
  std::atomic<std::uint16_t> stream_port_{0};
};

/// The descriptor the daemon registers (type "stream").
outputs::PublisherDescriptor stream_publisher_descriptor();

}  // namespace vibfuse::stream
