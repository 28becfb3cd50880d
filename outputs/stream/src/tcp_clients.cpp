// TCP stream clients (docs/streaming.md): each owns a fixed ring of pre-encoded frames; when its
// ring is full (the peer reads too slowly) new blocks for it are dropped and counted, and nobody
// else waits.
#include <spdlog/spdlog.h>

#include <algorithm>
#include <boost/asio/read.hpp>
#include <boost/asio/write.hpp>
#include <cstring>

#include "core.hpp"

namespace vibfuse::stream::detail {

Client::Client(Server& srv, tcp::socket sock, std::size_t queue_blocks, std::size_t n_channels)
    : srv_(srv),
      sock_(std::move(sock)),
      slots_(queue_blocks),
      dropped_since_sent_(n_channels, 0),
      subscribed_(n_channels, false),
      watchdog_(sock_.get_executor()) {
  boost::system::error_code ec;
  const auto ep = sock_.remote_endpoint(ec);
  peer = ec ? std::string("?") : ep.address().to_string() + ":" + std::to_string(ep.port());
  gather_.reserve(16);
}

void Client::start() {
  Hello h;
  h.max_block_samples = acquisition::kBlockCapacity;
  for (const auto& c : srv_.channels()) h.channels.push_back({c.id, c.fs_hz, c.name});
  send_control(encode_hello(h));
  read_header();
  watch();
}

void Client::watch() {
  watchdog_.expires_after(std::chrono::seconds(1));
  watchdog_.async_wait([self = shared_from_this()](const boost::system::error_code& ec) {
    if (ec || self->closed_) return;
    const auto now = std::chrono::steady_clock::now();
    const auto& s = self->srv_.settings();
    const auto after = [&](std::chrono::steady_clock::time_point t, double limit_s) {
      return std::chrono::duration<double>(now - t).count() > limit_s;
    };
    if (!self->subscribed_once_ && after(self->connected_at_, s.subscribe_timeout_s)) {
      self->srv_.metrics().closed_no_subscribe->Increment();
      spdlog::warn("stream: client {}: no subscribe within {} s; closing", self->peer,
                   s.subscribe_timeout_s);
      self->close();
      return;
    }
    if (self->writing_ && after(self->write_since_, s.stall_timeout_s)) {
      self->srv_.metrics().closed_stalled->Increment();
      spdlog::warn("stream: client {}: a write pending for over {} s; closing", self->peer,
                   s.stall_timeout_s);
      self->close();
      return;
    }
    self->watch();
  });
}

void Client::offer(std::uint32_t channel, const std::uint8_t* frame, std::size_t bytes) {
  if (closed_ || closing_) return;
  if (slots_.full()) {
    ++dropped;
    ++dropped_since_sent_[channel];
    srv_.metrics().dropped_blocks->Increment();
    return;
  }
  slots_.push_back(Slot{});
  Slot& slot = slots_.back();
  std::uint8_t* dst = slot.bytes.data();
  std::memcpy(dst, frame, bytes);
  for (std::size_t i = 0; i < 4; ++i) {
    dst[kDroppedOffset + i] = static_cast<std::uint8_t>(dropped_since_sent_[channel] >> (8 * i));
  }
  dropped_since_sent_[channel] = 0;
  slot.len = static_cast<std::uint32_t>(bytes);
  ++queued;
  srv_.metrics().sent_blocks->Increment();
  pump();
}

void Client::send_control(std::vector<std::uint8_t> msg) {
  control_.push_back(std::move(msg));
  pump();
}

void Client::pump() {
  if (writing_ || closed_) return;
  gather_.clear();
  if (!control_.empty()) {
    // Control messages go first so a subscribe reply never waits behind a full data ring.
    gather_.emplace_back(asio::buffer(control_.front()));
    control_in_flight_ = true;
    in_flight_ = 0;
  } else if (closing_) {
    close();
    return;
  } else if (!slots_.empty()) {
    in_flight_ = 0;
    while (in_flight_ < slots_.size() && in_flight_ < gather_.capacity()) {
      const Slot& slot = slots_[in_flight_];
      gather_.emplace_back(slot.bytes.data(), slot.len);
      ++in_flight_;
    }
  } else {
    return;
  }
  writing_ = true;
  write_since_ = std::chrono::steady_clock::now();
  asio::async_write(sock_, gather_,
                    [self = shared_from_this()](const boost::system::error_code& ec, std::size_t) {
                      self->writing_ = false;
                      if (ec) {
                        self->close();
                        return;
                      }
                      if (self->control_in_flight_) {
                        self->control_.pop_front();
                        self->control_in_flight_ = false;
                      } else {
                        self->slots_.erase_begin(self->in_flight_);
                        self->in_flight_ = 0;
                      }
                      self->pump();
                    });
}

void Client::read_header() {
  asio::async_read(sock_, asio::buffer(header_),
                   [self = shared_from_this()](const boost::system::error_code& ec, std::size_t) {
                     if (ec) {
                       self->close();
                       return;
                     }
                     const auto h = decode_header(self->header_);
                     if (!h) {
                       self->fail_protocol("bad magic or protocol version");
                       return;
                     }
                     if (h->type != MsgType::kSubscribe) {
                       self->fail_protocol("only subscribe messages are accepted from clients");
                       return;
                     }
                     if (h->payload_bytes > kMaxClientPayloadBytes) {
                       self->fail_protocol("message too large");
                       return;
                     }
                     self->payload_.resize(h->payload_bytes);
                     asio::async_read(self->sock_, asio::buffer(self->payload_),
                                      [self](const boost::system::error_code& ec2, std::size_t) {
                                        if (ec2) {
                                          self->close();
                                          return;
                                        }
                                        self->on_message();
                                      });
                   });
}

void Client::on_message() {
  const auto names = decode_subscribe(payload_);
  if (!names) {
    fail_protocol("malformed subscribe");
    return;
  }
  const auto& chans = srv_.channels();
  std::vector<bool> want(chans.size(), names->empty());
  std::string unknown;
  for (const auto& n : *names) {
    const auto it =
        std::find_if(chans.begin(), chans.end(), [&](const auto& c) { return c.name == n; });
    if (it == chans.end()) {
      unknown += (unknown.empty() ? "" : ", ") + n;
    } else {
      want[static_cast<std::size_t>(it - chans.begin())] = true;
    }
  }
  if (!unknown.empty())
    send_control(encode_error(ErrorCode::kUnknownChannel, "unknown channel(s): " + unknown));
  subscribed_ = want;
  subscribed_once_ = true;
  std::vector<std::uint32_t> ids;
  for (std::size_t i = 0; i < want.size(); ++i) {
    if (want[i]) ids.push_back(chans[i].id);
  }
  send_control(encode_subscribed(ids));
  read_header();
}

void Client::fail_protocol(const std::string& why) {
  srv_.metrics().protocol_errors->Increment();
  spdlog::warn("stream: client {}: {}; closing", peer, why);
  send_control(encode_error(ErrorCode::kBadMessage, why));
  closing_ = true;
  pump();
}

void Client::close() {
  if (closed_) return;
  closed_ = true;
  watchdog_.cancel();
  boost::system::error_code ec;
  sock_.shutdown(tcp::socket::shutdown_both, ec);
  sock_.close(ec);
  srv_.remove(this);
}

}  // namespace vibfuse::stream::detail
