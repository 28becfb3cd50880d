// The stream publisher's server and run loop. Everything runs on the publisher thread inside one
// io_context: the fused-block poll timer, the TCP stream clients (tcp_clients.cpp), the live
// WebSocket sessions (live.cpp) and the HTTP API requests handed over by the daemon's HTTP server
// (api.cpp), so the histories and client queues need no locks.

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/websocket/rfc6455.hpp>
#include <chrono>
#include <functional>

#include "api.hpp"
#include "core.hpp"
#include "live.hpp"
#include "vibfuse/web/adopt.hpp"

namespace vibfuse::stream {
namespace detail {

namespace {
std::int64_t clock_ns(clockid_t id) {
  timespec ts{};
  clock_gettime(id, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}
}  // namespace

Metrics::Metrics(prometheus::Registry& r) {
  auto& conn = prometheus::BuildCounter()
                   .Name("vibfuse_wavestream_connections_total")
                   .Help("Stream connections by outcome (accepted, or refused at max_clients)")
                   .Register(r);
  accepted = &conn.Add({{"outcome", "accepted"}});
  refused = &conn.Add({{"outcome", "refused"}});
  auto& blocks = prometheus::BuildCounter()
                     .Name("vibfuse_wavestream_blocks_total")
                     .Help(
                         "Fused blocks per stream client: queued for sending, or dropped "
                         "because that client's queue was full")
                     .Register(r);
  sent_blocks = &blocks.Add({{"outcome", "queued"}});
  dropped_blocks = &blocks.Add({{"outcome", "dropped"}});
  protocol_errors = &prometheus::BuildCounter()
                         .Name("vibfuse_wavestream_protocol_errors_total")
                         .Help("Malformed messages from stream clients (connection closed)")
                         .Register(r)
                         .Add({});
  bad_blocks = &prometheus::BuildCounter()
                    .Name("vibfuse_wavestream_bad_blocks_total")
                    .Help("Fused blocks with an unknown channel or count, ignored")
                    .Register(r)
                    .Add({});
  auto& closed = prometheus::BuildCounter()
                     .Name("vibfuse_wavestream_clients_closed_total")
                     .Help(
                         "Stream clients the server closed: no_subscribe (none within "
                         "subscribe_timeout_s), stalled (took nothing for stall_timeout_s)")
                     .Register(r);
  closed_no_subscribe = &closed.Add({{"reason", "no_subscribe"}});
  closed_stalled = &closed.Add({{"reason", "stalled"}});
  clients = &prometheus::BuildGauge()
                 .Name("vibfuse_wavestream_clients")
                 .Help("Stream clients connected")
                 .Register(r)
                 .Add({});
  http_requests = &prometheus::BuildCounter()
                       .Name("vibfuse_http_api_requests_total")
                       .Help("Waveform HTTP API requests (routes of this publisher) by status code")
                       .Register(r);
  auto& live = prometheus::BuildCounter()
                   .Name("vibfuse_live_connections_total")
                   .Help(
                       "Live waveform WebSocket connections by outcome (accepted, or refused at "
                       "live_max_clients)")
                   .Register(r);
  live_accepted = &live.Add({{"outcome", "accepted"}});
  live_refused = &live.Add({{"outcome", "refused"}});
  auto& frames = prometheus::BuildCounter()
                     .Name("vibfuse_live_frames_total")
                     .Help(
                         "Live waveform frames: sent, or skipped because the previous one was "
                         "still being written")
                     .Register(r);
  live_frames_sent = &frames.Add({{"outcome", "sent"}});
  live_frames_skipped = &frames.Add({{"outcome", "skipped"}});
  live_clients = &prometheus::BuildGauge()
                      .Name("vibfuse_live_clients")
                      .Help("Live waveform WebSocket clients connected")
                      .Register(r)
                      .Add({});
}

Server::Server(asio::io_context& io, const StreamSettings& s, outputs::PublisherContext& ctx,
               prometheus::Registry& registry)
    : io_(io), s_(s), ctx_(ctx), m_(registry), stream_acc_(io) {
  // The daemon's shared history when it holds history_samples of every channel (it does when it
  // sized it from this type's descriptor), else one of our own, written in publish().
  const outputs::SampleHistory* shared = ctx.history;
  for (std::uint32_t c = 0; shared != nullptr && c < ctx.channels.size(); ++c) {
    if (shared->capacity(c) < s.history_samples) shared = nullptr;
  }
  if (shared == nullptr) {
    own_history_ = std::make_unique<outputs::SampleHistory>(
        std::vector<std::size_t>(ctx.channels.size(), s.history_samples));
  }
  histories_.resize(ctx.channels.size());
  for (std::uint32_t c = 0; c < histories_.size(); ++c) {
    histories_[c].samples = shared != nullptr ? shared : own_history_.get();
    histories_[c].channel = c;
    histories_[c].capacity = s.history_samples;
  }
  scratch_.resize(kSlotBytes);
  refresh_clock();
}

void Server::start(std::atomic<std::uint16_t>& stream_port) {
  std::string host;
  std::uint16_t port = 0;
  web::parse_host_port(s_.listen, host, port);  // validated by the schema
  const tcp::endpoint ep(asio::ip::make_address(host), port);
  stream_acc_.open(ep.protocol());
  stream_acc_.set_option(tcp::acceptor::reuse_address(true));
  stream_acc_.bind(ep);
  stream_acc_.listen();
  spdlog::info("stream: listening on {}:{}", host, stream_acc_.local_endpoint().port());
  accept_stream();
  if (ctx_.http != nullptr) ctx_.http->set_open(true);
  // The stream port is published last: once it reads non-zero, the mount takes requests too.
  stream_port = stream_acc_.local_endpoint().port();
}

void Server::publish(const outputs::FusedBlock& b) {
  if (b.channel >= histories_.size() || b.count > acquisition::kBlockCapacity) {
    m_.bad_blocks->Increment();
    if (ctx_.errors != nullptr) ctx_.errors->fetch_add(1, std::memory_order_relaxed);
    return;
  }
  auto& h = histories_[b.channel];
  if (own_history_) own_history_->write(b.channel, b.first_index, b.samples.data(), b.count);
  h.passed(b.first_index, b.count);
  h.newest_first = b.first_index;
  h.newest_time_ns = b.mono_time_ns + realtime_offset_ns_;
  if (clients_.empty()) return;
  DataHeader dh;
  dh.channel = b.channel;
  dh.flags = b.flags;
  dh.fs_hz = ctx_.channels[b.channel].fs_hz;
  dh.first_index = b.first_index;
  dh.time_ns = h.newest_time_ns;
  dh.count = b.count;
  const std::size_t bytes = data_message_bytes(b.count);
  // Encoded once; each client copies the frame and patches its own `dropped` field.
  encode_data(scratch_, dh, std::span<const double>(b.samples.data(), b.count));
  for (auto& c : clients_) {
    if (c->wants(b.channel)) c->offer(b.channel, scratch_.data(), bytes);
  }
}

void Server::refresh_clock() {
  realtime_offset_ns_ = clock_ns(CLOCK_REALTIME) - clock_ns(CLOCK_MONOTONIC);
}

void Server::remove(Client* c) {
  std::erase_if(clients_, [c](const auto& p) { return p.get() == c; });
  m_.clients->Set(static_cast<double>(clients_.size()));
}

void Server::remove(LiveSession* s) {
  std::erase_if(lives_, [s](const auto& p) { return p.get() == s; });
  m_.live_clients->Set(static_cast<double>(lives_.size()));
}

void Server::adopt_handoffs() {
  if (ctx_.http == nullptr) return;
  // Bounded per poll, like the block batch, so a burst of requests cannot starve publishing.
  for (int i = 0; i < 16; ++i) {
    auto h = ctx_.http->take();
    if (!h) return;
    serve(std::move(h));
  }
}

void Server::serve(std::unique_ptr<web::Handoff> h) {
  auto adopted = web::adopt(io_, *h);
  if (!adopted) return;  // the peer is gone; the handoff closes what is left
  tcp::socket sock = std::move(*adopted);
  auto& req = h->request;
  const web::Request r = web::to_request(*h);
  auto reply = [&](web::Reply rep) {
    m_.http_requests->Add({{"status", std::to_string(rep.status)}}).Increment();
    web::write_and_close(std::move(sock), std::move(rep), std::move(h->ticket), req.version());
  };
  if (web::path_of(r.target) == "/api/v1/live") {
    std::size_t ch = 0;
    web::Reply err;
    if (!boost::beast::websocket::is_upgrade(req)) {
      reply(web::json_error(426, "a WebSocket upgrade is expected here", "bad_request"));
    } else if (!web::same_origin(r)) {
      reply(web::json_error(403, "cross-origin WebSocket refused", "forbidden"));
    } else if (!find_channel(ctx_.channels, r.target, ch, err)) {
      reply(std::move(err));
    } else if (lives_.size() >= s_.live_max_clients) {
      m_.live_refused->Increment();
      reply(web::json_error(503, fmt::format("live_max_clients={} reached", s_.live_max_clients),
                            "too_many_live_clients"));
    } else if (auto live = start_live(*this, std::move(sock), *h, ch)) {
      m_.http_requests->Add({{"status", "101"}}).Increment();
      lives_.push_back(std::move(live));
      m_.live_clients->Set(static_cast<double>(lives_.size()));
    }
    return;
  }
  if (req.method() != boost::beast::http::verb::get) {
    auto e = web::json_error(405, "only GET is supported here", "method");
    e.headers.emplace_back("Allow", "GET");
    reply(std::move(e));
    return;
  }
  ApiView v;
  v.channels = &ctx_.channels;
  v.histories = &histories_;
  for (const auto& c : clients_) v.clients.push_back({c->peer, c->queued, c->dropped});
  reply(handle_api(v, r));
}

void Server::accept_stream() {
  stream_acc_.async_accept([this](const boost::system::error_code& ec, tcp::socket sock) {
    if (stopping_) return;
    if (!ec) {
      boost::system::error_code ignore;
      sock.set_option(tcp::no_delay(true), ignore);
      if (s_.send_buffer_bytes > 0) {
        sock.set_option(asio::socket_base::send_buffer_size(static_cast<int>(s_.send_buffer_bytes)),
                        ignore);
      }
      if (clients_.size() >= s_.max_clients) {
        m_.refused->Increment();
        // Refuse politely: say why, then close. The message fits any socket buffer, so the
        // write completes at once and cannot be held up by a peer that never reads.
        auto msg = std::make_shared<std::vector<std::uint8_t>>(encode_error(
            ErrorCode::kServerFull,
            fmt::format("server full: max_clients={} reached, try later", s_.max_clients)));
        auto s = std::make_shared<tcp::socket>(std::move(sock));
        asio::async_write(*s, asio::buffer(*msg),
                          [s, msg](const boost::system::error_code&, std::size_t) {
                            boost::system::error_code e;
                            s->shutdown(tcp::socket::shutdown_both, e);
                            s->close(e);
                          });
      } else {
        m_.accepted->Increment();
        auto c = std::make_shared<Client>(*this, std::move(sock), s_.client_queue_blocks,
                                          ctx_.channels.size());
        clients_.push_back(c);
        m_.clients->Set(static_cast<double>(clients_.size()));
        spdlog::info("stream: client {} connected ({} of {})", c->peer, clients_.size(),
                     s_.max_clients);
        c->start();
      }
    } else if (ec == asio::error::operation_aborted) {
      return;
    }
    accept_stream();
  });
}

void Server::shutdown() {
  stopping_ = true;
  if (ctx_.http != nullptr) ctx_.http->set_open(false);
  boost::system::error_code ec;
  stream_acc_.close(ec);
  const auto clients = clients_;
  for (const auto& c : clients) c->close();
  const auto lives = lives_;
  for (const auto& l : lives) close_live(*l);
}

}  // namespace detail

namespace asio = boost::asio;

void StreamPublisher::run(outputs::PublisherContext& ctx) {
  std::shared_ptr<prometheus::Registry> own_registry;
  prometheus::Registry* reg = ctx.registry;
  if (reg == nullptr) {
    own_registry = std::make_shared<prometheus::Registry>();
    reg = own_registry.get();
  }
  asio::io_context io(1);
  detail::Server srv(io, settings_, ctx, *reg);
  srv.start(stream_port_);
  asio::steady_timer timer(io);
  const auto period = std::chrono::duration_cast<asio::steady_timer::duration>(
      std::chrono::duration<double>(settings_.poll_period_s));
  std::function<void()> poll;
  std::size_t ticks = 0;
  poll = [&]() {
    if (ctx.stop.stop_requested()) {
      srv.shutdown();
      return;
    }
    if (++ticks % 1024 == 0) srv.refresh_clock();  // follow NTP steps of CLOCK_REALTIME
    srv.adopt_handoffs();
    // Bounded batch so socket handlers run between batches even under a backlog.
    std::size_t n = 0;
    while (n < 256) {
      const outputs::FusedBlock* b = ctx.next();
      if (b == nullptr) break;
      srv.publish(*b);
      ++n;
    }
    if (n == 256) {
      asio::post(io, poll);
    } else {
      timer.expires_after(period);
      timer.async_wait([&](const boost::system::error_code& ec) {
        if (!ec) poll();
      });
    }
  };
  asio::post(io, poll);
  io.run();
  // Let aborted handlers finish while the server still exists.
  io.restart();
  io.run_for(std::chrono::seconds(2));
  stream_port_ = 0;
}

outputs::PublisherDescriptor stream_publisher_descriptor() {
  outputs::PublisherDescriptor d;
  d.type = "stream";
  d.summary =
      "TCP waveform streaming server (binary protocol); waveform/spectrum API and live WebSocket "
      "on the daemon's HTTP server";
  d.http_prefixes = detail::api_prefixes();
  d.settings_markdown = [] { return StreamSettings::schema().markdown(); };
  // Its frames carry float32 samples, and its waveforms are read from the shared history.
  d.float32_samples = true;
  d.history_samples = [](const config::RawNode& settings, const outputs::ChannelInfo&) {
    StreamSettings s;
    config::Diagnostics diag("stream");
    if (settings.present() && !StreamSettings::schema().parse_into(
                                  settings.node, s, config::Context{diag, settings.path})) {
      return std::size_t{0};  // invalid settings build no publisher (create() reports why)
    }
    return static_cast<std::size_t>(s.history_samples);
  };
  d.create = [](const config::RawNode& settings,
                const config::Context& c) -> std::unique_ptr<outputs::Publisher> {
    StreamSettings s;
    if (settings.present() && !StreamSettings::schema().parse_into(settings.node, s, c)) {
      return nullptr;
    }
    return std::make_unique<StreamPublisher>(std::move(s));
  };
  return d;
}

}  // namespace vibfuse::stream
