#pragma once
// Internals of the stream publisher, all on the publisher's thread inside one io_context: the
// server that owns the TCP stream clients, the live WebSocket sessions and the waveform
// histories; the HTTP API handlers (api.hpp) read them through a const view.

#include <prometheus/counter.h>
#include <prometheus/family.h>
#include <prometheus/gauge.h>
#include <prometheus/registry.h>

#include <algorithm>
#include <array>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/circular_buffer.hpp>
#include <chrono>
#include <cstdint>
#include <ctime>
#include <deque>
#include <list>
#include <memory>
#include <string>
#include <vector>

#include "vibfuse/outputs/history.hpp"
#include "vibfuse/stream/protocol.hpp"
#include "vibfuse/stream/stream_publisher.hpp"
#include "vibfuse/web/http.hpp"
#include "vibfuse/web/mount.hpp"

namespace vibfuse::stream::detail {

namespace asio = boost::asio;
using tcp = asio::ip::tcp;

constexpr std::size_t kSlotBytes = data_message_bytes(acquisition::kBlockCapacity);
constexpr std::size_t kDroppedOffset = kHeaderBytes + 36;  // DataHeader::dropped on the wire

/// The publisher's counters, registered in the daemon's registry.
struct Metrics {
  prometheus::Counter* accepted;
  prometheus::Counter* refused;
  prometheus::Counter* sent_blocks;
  prometheus::Counter* dropped_blocks;
  prometheus::Counter* protocol_errors;
  prometheus::Counter* bad_blocks;
  prometheus::Gauge* clients;
  prometheus::Family<prometheus::Counter>* http_requests;
  prometheus::Counter* live_accepted;
  prometheus::Counter* live_refused;
  prometheus::Counter* live_frames_sent;
  prometheus::Counter* live_frames_skipped;
  prometheus::Gauge* live_clients;
  prometheus::Counter* closed_no_subscribe;  ///< clients closed for never subscribing
  prometheus::Counter* closed_stalled;       ///< clients closed for taking nothing
  explicit Metrics(prometheus::Registry& r);
};

/// Latest samples of one channel, for the HTTP API and the live view: where they are (the
/// daemon's shared float32 history, or the server's own when it has none) and what the publisher
/// has seen of them. Publisher thread only.
struct History {
  const outputs::SampleHistory* samples = nullptr;  ///< shared, or the server's own
  std::uint32_t channel = 0;                        ///< ChannelInfo::id
  std::size_t capacity = 0;                         ///< StreamSettings::history_samples
  std::int64_t run_first = 0;       ///< first sample index of the contiguous run seen
  std::int64_t next_index = 0;      ///< sample index after the newest sample seen
  std::int64_t newest_time_ns = 0;  ///< CLOCK_REALTIME of the newest block's first sample, ns
  std::int64_t newest_first = 0;    ///< sample index of that block's first sample
  bool seen = false;                ///< a block has passed

  /// A block passed: a gap (or a restart) starts a new run, as in the history itself.
  void passed(std::int64_t first_index, std::size_t n) {
    if (!seen || first_index != next_index) run_first = first_index;
    seen = true;
    next_index = first_index + static_cast<std::int64_t>(n);
  }
  /// Samples held: the contiguous run seen so far, at most `capacity`.
  [[nodiscard]] std::size_t size() const {
    return seen ? std::min(capacity, static_cast<std::size_t>(next_index - run_first)) : 0;
  }
  /// The newest n samples seen (n <= size()), oldest first, in m/s^2 (float32 values); empty
  /// when the shared history no longer holds them (counted in its lost_reads()).
  [[nodiscard]] std::vector<double> latest(std::size_t n) const {
    std::vector<float> f(n);
    if (!samples->read(channel, next_index - static_cast<std::int64_t>(n), n, f.data())) return {};
    return {f.begin(), f.end()};
  }
};

class Server;

/// One stream connection: its subscription, its bounded frame ring and its counters.
/// Publisher thread only (all handlers run in the publisher's io_context).
class Client : public std::enable_shared_from_this<Client> {
 public:
  Client(Server& srv, tcp::socket sock, std::size_t queue_blocks, std::size_t n_channels);
  void start();
  /// Queues a pre-encoded DATA frame (kSlotBytes max) or drops it when the ring is full.
  void offer(std::uint32_t channel, const std::uint8_t* frame, std::size_t bytes);
  void close();
  [[nodiscard]] bool wants(std::uint32_t channel) const {
    return channel < subscribed_.size() && subscribed_[channel];
  }
  std::string peer;
  std::uint64_t queued = 0;
  std::uint64_t dropped = 0;

 private:
  void read_header();
  void on_message();
  void send_control(std::vector<std::uint8_t> msg);
  void pump();
  void fail_protocol(const std::string& why);
  /// Every second: closes a client that never subscribed or whose write is stuck.
  void watch();

  Server& srv_;
  tcp::socket sock_;
  /// One pre-encoded DATA frame (with its dropped-count patched in) and its length.
  struct Slot {
    std::array<std::uint8_t, kSlotBytes> bytes;
    std::uint32_t len;
  };
  // Queued frames, oldest first, including the in_flight_ ones being written (their memory does
  // not move while they are: a circular_buffer only moves on insert/erase in the middle).
  boost::circular_buffer<Slot> slots_;
  std::size_t in_flight_ = 0;
  std::deque<std::vector<std::uint8_t>> control_;
  bool control_in_flight_ = false;
  bool writing_ = false;
  bool closing_ = false;  // close once the control queue is flushed
  bool closed_ = false;
  std::vector<std::uint32_t> dropped_since_sent_;  // per channel
  std::vector<bool> subscribed_;
  std::array<std::uint8_t, kHeaderBytes> header_{};
  std::vector<std::uint8_t> payload_;
  std::vector<asio::const_buffer> gather_;
  asio::steady_timer watchdog_;
  std::chrono::steady_clock::time_point connected_at_ = std::chrono::steady_clock::now();
  std::chrono::steady_clock::time_point write_since_{};  // start of the pending write
  bool subscribed_once_ = false;
};

class LiveSession;

/// Owns the stream acceptor, the clients, the live sessions and the histories. Publisher thread
/// only.
class Server {
 public:
  Server(asio::io_context& io, const StreamSettings& s, outputs::PublisherContext& ctx,
         prometheus::Registry& registry);
  /// Listens; the stream port is published last, once everything is ready.
  void start(std::atomic<std::uint16_t>& stream_port);
  void publish(const outputs::FusedBlock& b);
  /// Takes the requests the HTTP server handed over (web::Mount) and serves them.
  void adopt_handoffs();
  void refresh_clock();
  void remove(Client* c);
  void remove(LiveSession* s);
  void shutdown();

  [[nodiscard]] const std::vector<outputs::ChannelInfo>& channels() const { return ctx_.channels; }
  [[nodiscard]] const std::vector<History>& histories() const { return histories_; }
  [[nodiscard]] const std::vector<std::shared_ptr<Client>>& clients() const { return clients_; }
  [[nodiscard]] const StreamSettings& settings() const { return s_; }
  [[nodiscard]] std::int64_t realtime_offset_ns() const { return realtime_offset_ns_; }
  Metrics& metrics() { return m_; }

 private:
  void accept_stream();
  void serve(std::unique_ptr<web::Handoff> h);

  asio::io_context& io_;
  const StreamSettings& s_;
  outputs::PublisherContext& ctx_;
  Metrics m_;
  tcp::acceptor stream_acc_;
  std::unique_ptr<outputs::SampleHistory> own_history_;  // when the daemon keeps none
  std::vector<History> histories_;
  std::vector<std::shared_ptr<Client>> clients_;
  std::vector<std::shared_ptr<LiveSession>> lives_;
  std::vector<std::uint8_t> scratch_;
  std::int64_t realtime_offset_ns_ = 0;
  bool stopping_ = false;
};

/// Starts a live waveform session (WebSocket) on an adopted connection; false when refused
/// (the reply is already on its way).
std::shared_ptr<LiveSession> start_live(Server& srv, tcp::socket sock, web::Handoff& h,
                                        std::size_t channel);
/// Closes a live session (server shutdown).
void close_live(LiveSession& s);

}  // namespace vibfuse::stream::detail
