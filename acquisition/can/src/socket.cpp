// The SocketCAN side of the CAN plugin: error-frame classification and bus-state tracking, kernel
// frame conversion, opening a CAN_RAW socket (filters, FD, error frames, timestamps) and the
// reader's receive loop. Over 400 lines: the loop's reads with their ancillary data (timestamps,
// drop counts), reconnects and bus-off reopening share one socket's state and read best together.
#include "vibfuse/can/socket.hpp"

#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <linux/errqueue.h>
#include <linux/net_tstamp.h>
#include <net/if.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <ctime>

#include "vibfuse/acquisition/block.hpp"
#include "vibfuse/asio.hpp"

namespace vibfuse::can {
namespace {

void bump(std::atomic<std::uint64_t>& c, std::uint64_t n = 1) {
  c.store(c.load(std::memory_order_relaxed) + n, std::memory_order_relaxed);
}

std::string errno_text(const char* what) {
  return std::string(what) + ": " + std::strerror(errno);
}

std::int64_t ts_ns(const timespec& t) {
  return static_cast<std::int64_t>(t.tv_sec) * 1'000'000'000 + t.tv_nsec;
}

}  // namespace

std::int64_t monotonic_ns() {
  timespec t{};
  clock_gettime(CLOCK_MONOTONIC, &t);
  return ts_ns(t);
}

std::int64_t realtime_ns() {
  timespec t{};
  clock_gettime(CLOCK_REALTIME, &t);
  return ts_ns(t);
}

std::uint32_t count_error_frame(const Frame& f, ErrorClassCounters& c) {
  const std::uint32_t cls = f.id & CAN_ERR_MASK;
  if (cls & CAN_ERR_TX_TIMEOUT) bump(c.tx_timeout);
  if (cls & CAN_ERR_LOSTARB) bump(c.lost_arbitration);
  if (cls & CAN_ERR_CRTL) {
    bump(c.controller);
    const std::uint8_t d1 = f.length > 1 ? f.data[1] : 0;
    if (d1 & (CAN_ERR_CRTL_RX_OVERFLOW | CAN_ERR_CRTL_TX_OVERFLOW)) bump(c.rx_overflow);
    if (d1 & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING)) bump(c.error_warning);
    if (d1 & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) bump(c.error_passive);
  }
  if (cls & CAN_ERR_PROT) bump(c.protocol);
  if (cls & CAN_ERR_TRX) bump(c.transceiver);
  if (cls & CAN_ERR_ACK) bump(c.no_ack);
  if (cls & CAN_ERR_BUSOFF) bump(c.bus_off);
  if (cls & CAN_ERR_BUSERROR) bump(c.bus_error);
  if (cls & CAN_ERR_RESTARTED) bump(c.restarted);
  return cls;
}

BusState next_bus_state(BusState current, const Frame& f) {
  if (!f.error) return current == BusState::bus_off ? BusState::error_active : current;
  const std::uint32_t cls = f.id & CAN_ERR_MASK;
  if (cls & CAN_ERR_BUSOFF) return BusState::bus_off;
  BusState next = current;
  if (cls & CAN_ERR_RESTARTED) next = BusState::error_active;
  if (cls & CAN_ERR_CRTL) {
    const std::uint8_t d1 = f.length > 1 ? f.data[1] : 0;
    // The most severe condition the byte reports wins; "recovered" only when nothing else is set.
    if (d1 & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) {
      next = BusState::error_passive;
    } else if (d1 & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING)) {
      next = BusState::error_warning;
    } else if (d1 & CAN_ERR_CRTL_ACTIVE) {
      next = BusState::error_active;
    }
  }
  return next;
}

bool frame_from_kernel(const std::uint8_t* buf, std::size_t n, Frame& out) {
  if (n != CAN_MTU && n != CANFD_MTU) return false;
  canfd_frame k{};
  std::memcpy(&k, buf, n);
  out = Frame{};
  out.fd = n == CANFD_MTU;
  const unsigned max_len = out.fd ? CANFD_MAX_DLEN : CAN_MAX_DLEN;
  if (k.len > max_len) return false;
  out.extended = (k.can_id & CAN_EFF_FLAG) != 0;
  out.remote = (k.can_id & CAN_RTR_FLAG) != 0;
  out.error = (k.can_id & CAN_ERR_FLAG) != 0;
  out.id = out.error      ? (k.can_id & CAN_ERR_MASK)
           : out.extended ? (k.can_id & CAN_EFF_MASK)
                          : (k.can_id & CAN_SFF_MASK);
  out.length = k.len;
  out.fd_flags = out.fd ? static_cast<std::uint8_t>(k.flags & (CANFD_BRS | CANFD_ESI)) : 0;
  std::memcpy(out.data.data(), k.data, k.len);
  return true;
}

std::size_t frame_to_kernel(const Frame& f, std::uint8_t* buf) {
  canfd_frame k{};
  k.can_id = f.error ? (f.id | CAN_ERR_FLAG) : f.extended ? (f.id | CAN_EFF_FLAG) : f.id;
  if (f.remote) k.can_id |= CAN_RTR_FLAG;
  k.len = std::min<std::uint8_t>(f.length, f.fd ? CANFD_MAX_DLEN : CAN_MAX_DLEN);
  if (f.fd) k.flags = f.fd_flags;
  std::memcpy(k.data, f.data.data(), k.len);
  const std::size_t n = f.fd ? CANFD_MTU : CAN_MTU;
  std::memcpy(buf, &k, n);
  return n;
}

bool interface_up(const std::string& interface) {
  const int s = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (s < 0) return false;
  ifreq ifr{};
  std::strncpy(ifr.ifr_name, interface.c_str(), IFNAMSIZ - 1);
  const bool ok = ::ioctl(s, SIOCGIFFLAGS, &ifr) == 0 && (ifr.ifr_flags & IFF_UP) &&
                  (ifr.ifr_flags & IFF_RUNNING);
  ::close(s);
  return ok;
}

int open_can_socket(const SocketConfig& cfg, std::string& error) {
  if (cfg.interface.empty() || cfg.interface.size() >= IFNAMSIZ) {
    error = "invalid interface name '" + cfg.interface + "'";
    return -1;
  }
  const int s = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (s < 0) {
    error = errno_text("socket(PF_CAN, SOCK_RAW, CAN_RAW)");
    return -1;
  }
  const auto fail = [&](std::string msg) {
    error = std::move(msg);
    ::close(s);
    return -1;
  };
  const int on = 1;
  if (cfg.fd && ::setsockopt(s, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, sizeof on) != 0) {
    return fail(errno_text("setsockopt(CAN_RAW_FD_FRAMES)"));
  }
  if (!cfg.ids.empty()) {
    std::vector<can_filter> filters;
    filters.reserve(cfg.ids.size());
    for (const auto& [id, ext] : cfg.ids) {
      // The EFF flag is part of the mask so a standard id never matches an extended one.
      filters.push_back(ext ? can_filter{id | CAN_EFF_FLAG, CAN_EFF_FLAG | CAN_EFF_MASK}
                            : can_filter{id, CAN_EFF_FLAG | CAN_SFF_MASK});
    }
    if (::setsockopt(s, SOL_CAN_RAW, CAN_RAW_FILTER, filters.data(),
                     static_cast<socklen_t>(filters.size() * sizeof(can_filter))) != 0) {
      return fail(errno_text("setsockopt(CAN_RAW_FILTER)"));
    }
  }
  if (cfg.error_frames) {
    const can_err_mask_t mask = CAN_ERR_MASK;
    if (::setsockopt(s, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &mask, sizeof mask) != 0) {
      return fail(errno_text("setsockopt(CAN_RAW_ERR_FILTER)"));
    }
  }
  const int ts_flags = SOF_TIMESTAMPING_RX_SOFTWARE | SOF_TIMESTAMPING_SOFTWARE |
                       SOF_TIMESTAMPING_RX_HARDWARE | SOF_TIMESTAMPING_RAW_HARDWARE;
  if (::setsockopt(s, SOL_SOCKET, SO_TIMESTAMPING, &ts_flags, sizeof ts_flags) != 0 &&
      ::setsockopt(s, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on) != 0) {
    return fail(errno_text("setsockopt(SO_TIMESTAMPING)"));
  }
  // Dropped-frame count of the socket queue; not fatal when unsupported.
  (void)::setsockopt(s, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on);
  if (cfg.receive_buffer_bytes > 0) {
    (void)::setsockopt(s, SOL_SOCKET, SO_RCVBUF, &cfg.receive_buffer_bytes,
                       sizeof cfg.receive_buffer_bytes);
  }
  const unsigned ifindex = ::if_nametoindex(cfg.interface.c_str());
  if (ifindex == 0) return fail(errno_text(("interface " + cfg.interface).c_str()));
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(ifindex);
  if (::bind(s, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    return fail(errno_text(("bind " + cfg.interface).c_str()));
  }
  return s;
}

SocketCanReader::SocketCanReader(ReaderConfig cfg, FrameDecoder& decoder, SampleSink& sink,
                                 ReaderCounters& c, Log log)
    : cfg_(std::move(cfg)), decoder_(decoder), sink_(sink), c_(c), log_(std::move(log)) {}

void SocketCanReader::run(std::stop_token stop) {
  namespace asio = boost::asio;
  asio::io_context io;
  std::stop_callback on_stop(stop, [&io] { io.stop(); });
  const auto say = [this](const std::string& m) {
    if (log_) log_(m);
  };
  const auto to_ns = [](double s) { return static_cast<std::int64_t>(s * 1e9); };
  const std::size_t streams = cfg_.nominal_rate_hz.size();
  std::vector<std::uint64_t> window_samples(streams, 0);
  std::vector<std::uint32_t> pending_flags(streams, 0);
  double backoff_s = cfg_.reconnect_min_s;
  bool opened_before = false;
  std::uint32_t last_drops = 0;

  const auto wait_backoff = [&] {
    asio::steady_timer t(io, std::chrono::nanoseconds(to_ns(backoff_s)));
    t.async_wait([](const boost::system::error_code&) {});
    io.restart();
    if (!stop.stop_requested()) io.run();
    backoff_s = std::min(backoff_s * 2.0, cfg_.reconnect_max_s);
  };

  while (!stop.stop_requested()) {
    std::string err;
    int fd = -1;
    if (!interface_up(cfg_.socket.interface)) {
      c_.interface_up.store(0, std::memory_order_relaxed);
      err = "interface " + cfg_.socket.interface + " is down or missing";
    } else {
      c_.interface_up.store(1, std::memory_order_relaxed);
      fd = open_can_socket(cfg_.socket, err);
    }
    if (fd < 0) {
      bump(c_.open_failures);
      c_.connected.store(0, std::memory_order_relaxed);
      sink_.flush();  // lets the sink mirror the disconnected state while no tick runs
      say("socketcan: " + err + "; retrying in " + std::to_string(backoff_s) + " s");
      wait_backoff();
      continue;
    }
    if (opened_before) {
      bump(c_.reconnects);
      decoder_.reset();
    }
    opened_before = true;
    last_drops = 0;
    std::fill(pending_flags.begin(), pending_flags.end(), acquisition::kBlockRestart);
    c_.connected.store(1, std::memory_order_relaxed);
    say("socketcan: listening on " + cfg_.socket.interface);

    asio::posix::stream_descriptor sd(io, fd);  // owns fd from here on
    asio::steady_timer tick(io);
    bool failed = false;
    bool got_frames = false;
    std::int64_t window_start = monotonic_ns();
    std::fill(window_samples.begin(), window_samples.end(), 0);

    alignas(8) std::uint8_t buf[CANFD_MTU];
    alignas(cmsghdr) char ctrl[512];
    std::array<double, kMaxSamplesPerFrame> values{};

    // Reads every queued frame; false when the socket failed (interface down, ...).
    const auto drain = [&]() -> bool {
      const std::int64_t rt_to_mono = monotonic_ns() - realtime_ns();
      for (;;) {
        iovec iov{buf, sizeof buf};
        msghdr msg{};
        msg.msg_iov = &iov;
        msg.msg_iovlen = 1;
        msg.msg_control = ctrl;
        msg.msg_controllen = sizeof ctrl;
        const ssize_t n = ::recvmsg(fd, &msg, MSG_DONTWAIT);
        if (n < 0) {
          if (errno == EAGAIN || errno == EWOULDBLOCK) return true;
          if (errno == EINTR) continue;
          bump(c_.read_errors);
          say("socketcan: " + errno_text("recvmsg"));
          return false;
        }
        bump(c_.frames);
        Frame f;
        if ((msg.msg_flags & MSG_TRUNC) ||
            !frame_from_kernel(buf, static_cast<std::size_t>(n), f)) {
          bump(c_.truncated);
          continue;
        }
        std::int64_t rx_ns = 0;
        for (cmsghdr* cm = CMSG_FIRSTHDR(&msg); cm != nullptr; cm = CMSG_NXTHDR(&msg, cm)) {
          if (cm->cmsg_level != SOL_SOCKET) continue;
          if (cm->cmsg_type == SO_TIMESTAMPING) {
            scm_timestamping t{};
            std::memcpy(&t, CMSG_DATA(cm), sizeof t);
            // ts[2] is the raw hardware stamp when the controller provides one (its own clock,
            // so only the software stamp ts[0] is converted to monotonic time).
            if (t.ts[0].tv_sec != 0 || t.ts[0].tv_nsec != 0) rx_ns = ts_ns(t.ts[0]) + rt_to_mono;
          } else if (cm->cmsg_type == SO_TIMESTAMPNS) {
            timespec t{};
            std::memcpy(&t, CMSG_DATA(cm), sizeof t);
            rx_ns = ts_ns(t) + rt_to_mono;
          } else if (cm->cmsg_type == SO_RXQ_OVFL) {
            std::uint32_t drops = 0;
            std::memcpy(&drops, CMSG_DATA(cm), sizeof drops);
            if (drops != last_drops) bump(c_.kernel_drops, drops - last_drops);
            last_drops = drops;
          }
        }
        if (rx_ns == 0) {
          bump(c_.no_timestamp);
          rx_ns = monotonic_ns();
        }
        const auto bus = static_cast<BusState>(c_.bus_state.load(std::memory_order_relaxed));
        if (f.error || bus == BusState::bus_off) {
          c_.bus_state.store(static_cast<int>(next_bus_state(bus, f)), std::memory_order_relaxed);
        }
        if (f.error) {
          const std::uint32_t cls = count_error_frame(f, c_.errors);
          (void)decoder_.decode(f, values);  // counts it as a rejected frame
          if ((cls & kErrBusOff) && cfg_.reopen_on_bus_off) {
            say("socketcan: controller is bus-off; reopening");
            return false;
          }
          continue;
        }
        const Decoded d = decoder_.decode(f, values);
        if (d.status != DecodeStatus::kOk) continue;
        got_frames = true;
        std::uint32_t flags = 0;
        if (d.stream < streams) {
          flags = pending_flags[d.stream];
          pending_flags[d.stream] = 0;
          window_samples[d.stream] += d.count;
          const double rate = cfg_.nominal_rate_hz[d.stream];
          // The frame left the sensor after its last sample: date the first one back.
          if (rate > 0) rx_ns -= static_cast<std::int64_t>((d.count - 1) * 1e9 / rate);
        }
        if (d.lost_samples > 0 || d.resync) flags |= acquisition::kBlockGapBefore;
        sink_.samples(d.stream, d.first_index, std::span<const double>(values.data(), d.count),
                      rx_ns, flags);
      }
    };

    std::function<void()> arm_read = [&] {
      sd.async_wait(asio::posix::stream_descriptor::wait_read,
                    [&](const boost::system::error_code& ec) {
                      if (ec) {
                        if (ec != asio::error::operation_aborted) failed = true;
                        io.stop();
                        return;
                      }
                      if (!drain()) {
                        failed = true;
                        io.stop();
                        return;
                      }
                      arm_read();
                    });
    };
    std::function<void()> arm_tick = [&] {
      tick.expires_after(std::chrono::nanoseconds(to_ns(cfg_.flush_period_s)));
      tick.async_wait([&](const boost::system::error_code& ec) {
        if (ec) return;
        sink_.flush();
        const std::int64_t now = monotonic_ns();
        const double elapsed_s = static_cast<double>(now - window_start) * 1e-9;
        if (elapsed_s >= cfg_.rate_check_period_s) {
          bool behind = false;
          for (std::size_t i = 0; i < streams; ++i) {
            const double expected = cfg_.nominal_rate_hz[i] * elapsed_s;
            if (expected > 0 &&
                static_cast<double>(window_samples[i]) < (1.0 - cfg_.behind_tolerance) * expected) {
              behind = true;
            }
            window_samples[i] = 0;
          }
          if (behind) bump(c_.behind_events);
          c_.behind.store(behind ? 1 : 0, std::memory_order_relaxed);
          window_start = now;
          if (!interface_up(cfg_.socket.interface)) {
            c_.interface_up.store(0, std::memory_order_relaxed);
            say("socketcan: interface " + cfg_.socket.interface + " went down");
            failed = true;
            io.stop();
            return;
          }
        }
        arm_tick();
      });
    };

    io.restart();
    if (stop.stop_requested()) break;
    arm_read();
    arm_tick();
    io.run();
    boost::system::error_code ignored;
    sd.cancel(ignored);
    tick.cancel();
    sd.close(ignored);
    io.restart();
    io.poll();  // completes the cancelled handlers while their captures are alive
    c_.connected.store(0, std::memory_order_relaxed);
    sink_.flush();
    if (stop.stop_requested()) break;
    if (got_frames) backoff_s = cfg_.reconnect_min_s;
    if (failed) wait_backoff();
  }
  c_.connected.store(0, std::memory_order_relaxed);
}

}  // namespace vibfuse::can
