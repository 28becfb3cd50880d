// Live WebSocket sessions and HTTP replies on connections adopted from the daemon's HTTP server.
#include "live.hpp"

#include <algorithm>
#include <boost/asio/steady_timer.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <chrono>
#include <cstring>

#include "api.hpp"
#include "core.hpp"
#include "vibfuse/web/adopt.hpp"

namespace vibfuse::stream {

void decimate_minmax(std::span<const double> x, std::size_t points, std::vector<float>& mins,
                     std::vector<float>& maxs) {
  mins.assign(points, 0.0F);
  maxs.assign(points, 0.0F);
  const std::size_t n = x.size();
  for (std::size_t p = 0; p < points; ++p) {
    const std::size_t b = p * n / points;
    const std::size_t e = std::max(b + 1, (p + 1) * n / points);
    const auto [lo, hi] = std::minmax_element(x.begin() + static_cast<std::ptrdiff_t>(b),
                                              x.begin() + static_cast<std::ptrdiff_t>(e));
    mins[p] = static_cast<float>(*lo);
    maxs[p] = static_cast<float>(*hi);
  }
}

namespace {
template <class T>
void put(std::vector<std::uint8_t>& out, std::size_t at, T v) {
  std::memcpy(out.data() + at, &v, sizeof v);  // x86/ARM little-endian, as the protocol says
}
}  // namespace

std::vector<std::uint8_t> encode_live_frame(std::uint16_t channel, double fs_hz,
                                            std::int64_t first_index, double time_s,
                                            std::uint32_t window_samples,
                                            const std::vector<float>& mins,
                                            const std::vector<float>& maxs) {
  const auto points = static_cast<std::uint32_t>(mins.size());
  std::vector<std::uint8_t> out(kLiveHeaderBytes + 8 * static_cast<std::size_t>(points));
  put(out, 0, kLiveMagic);
  put(out, 4, std::uint16_t{1});
  put(out, 6, channel);
  put(out, 8, fs_hz);
  put(out, 16, first_index);
  put(out, 24, window_samples);
  put(out, 28, points);
  put(out, 32, time_s);
  std::memcpy(out.data() + kLiveHeaderBytes, mins.data(), 4 * static_cast<std::size_t>(points));
  std::memcpy(out.data() + kLiveHeaderBytes + 4 * points, maxs.data(),
              4 * static_cast<std::size_t>(points));
  return out;
}

namespace detail {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;

/// One browser's live view of one channel. Publisher thread only.
class LiveSession : public std::enable_shared_from_this<LiveSession> {
 public:
  LiveSession(Server& srv, tcp::socket sock, web::ConnectionTicket ticket, std::size_t channel,
              std::size_t window, std::size_t points, double rate_hz)
      : srv_(srv),
        ws_(std::move(sock)),
        ticket_(std::move(ticket)),
        timer_(ws_.get_executor()),
        channel_(channel),
        window_(window),
        points_(points),
        period_(std::chrono::duration_cast<std::chrono::steady_clock::duration>(
            std::chrono::duration<double>(1.0 / rate_hz))) {}

  void start(http::request<http::string_body> req) {
    ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
    ws_.set_option(websocket::stream_base::decorator(
        [](websocket::response_type& res) { res.set(http::field::server, "vibfuse"); }));
    ws_.read_message_max(4096);  // the browser only ever sends close frames
    ws_.binary(true);
    ws_.async_accept(req, [self = shared_from_this()](beast::error_code ec) {
      if (ec) {
        self->close();
        return;
      }
      self->srv_.metrics().live_accepted->Increment();
      self->read();
      self->tick();
    });
  }

  void close() {
    if (closed_) return;
    closed_ = true;
    timer_.cancel();
    beast::error_code ec;
    ws_.next_layer().socket().shutdown(tcp::socket::shutdown_both, ec);
    ws_.next_layer().close();
    srv_.remove(this);
  }

 private:
  void read() {
    ws_.async_read(in_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      if (ec) {
        self->close();
        return;
      }
      self->in_.consume(self->in_.size());
      self->read();
    });
  }

  void tick() {
    if (closed_) return;
    if (writing_) {
      srv_.metrics().live_frames_skipped->Increment();
    } else {
      send_frame();
    }
    timer_.expires_after(period_);
    timer_.async_wait([self = shared_from_this()](beast::error_code ec) {
      if (!ec) self->tick();
    });
  }

  void send_frame() {
    const History& h = srv_.histories()[channel_];
    const std::size_t n = std::min(window_, h.size());
    if (n == 0) return;
    const auto x = h.latest(n);
    if (x.empty()) return;  // no longer in the shared history: the next tick tries again
    decimate_minmax(x, std::min(points_, n), mins_, maxs_);
    const auto& info = srv_.channels()[channel_];
    const std::int64_t first = h.next_index - static_cast<std::int64_t>(n);
    const double t0_s = static_cast<double>(h.newest_time_ns) * 1e-9 -
                        static_cast<double>(h.newest_first - first) / info.fs_hz;
    frame_ = encode_live_frame(static_cast<std::uint16_t>(info.id), info.fs_hz, first, t0_s,
                               static_cast<std::uint32_t>(n), mins_, maxs_);
    writing_ = true;
    ws_.async_write(asio::buffer(frame_),
                    [self = shared_from_this()](beast::error_code ec, std::size_t) {
                      self->writing_ = false;
                      if (ec) {
                        self->close();
                        return;
                      }
                      self->srv_.metrics().live_frames_sent->Increment();
                    });
  }

  Server& srv_;
  websocket::stream<beast::tcp_stream> ws_;
  web::ConnectionTicket ticket_;
  asio::steady_timer timer_;
  std::size_t channel_;
  std::size_t window_;
  std::size_t points_;
  std::chrono::steady_clock::duration period_;
  beast::flat_buffer in_;
  std::vector<float> mins_, maxs_;
  std::vector<std::uint8_t> frame_;
  bool writing_ = false;
  bool closed_ = false;
};

void close_live(LiveSession& s) {
  s.close();
}

std::shared_ptr<LiveSession> start_live(Server& srv, tcp::socket sock, web::Handoff& h,
                                        std::size_t channel) {
  const auto& s = srv.settings();
  const auto q =
      web::parse_query(std::string_view(h.request.target().data(), h.request.target().size()));
  std::uint64_t points = std::min<std::uint64_t>(1000, s.live_max_points);
  std::uint64_t window = std::min<std::uint64_t>(4096, s.history_samples);
  double rate = s.live_rate_hz;
  web::Reply err;
  if (const auto it = q.find("points");
      it != q.end() && !web::parse_count(it->second, s.live_max_points, points)) {
    err =
        web::json_error(400, "points must be 1.." + std::to_string(s.live_max_points), "bad_query");
  } else if (const auto w = q.find("window");
             w != q.end() && !web::parse_count(w->second, s.history_samples, window)) {
    err = web::json_error(
        400, "window must be 1.." + std::to_string(s.history_samples) + " samples", "bad_query");
  }
  if (err.status != 200) {
    web::write_and_close(std::move(sock), std::move(err), std::move(h.ticket), h.request.version());
    return nullptr;
  }
  auto live = std::make_shared<LiveSession>(srv, std::move(sock), std::move(h.ticket), channel,
                                            window, points, rate);
  live->start(std::move(h.request));
  return live;
}

}  // namespace detail
}  // namespace vibfuse::stream
