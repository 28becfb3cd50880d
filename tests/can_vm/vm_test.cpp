// End-to-end test of the SocketCAN receive loop on a real (virtual) CAN interface. Built fully
// static so it runs as the payload of a busybox initramfs under qemu (the CI host kernel has no
// CAN), or natively where vcan0 exists. It starts the real SocketCanReader on vcan0, sends frames
// from a second CAN_RAW socket and checks what the reader decoded. Prints one
// "CAN_VM_TEST: PASS" or "CAN_VM_TEST: FAIL ..." line; exit code 0 on pass.
//
// Last, a throughput phase (bench/RESULTS.md, "CAN"): N classic and N FD frames sent from one
// thread as fast as the socket takes them, unpaced ("burst") and with at most 64 frames in
// flight ("window64", the reader's sustained rate without receive-queue overflow). It prints
// "CANVM-BENCH ..." lines with frames/s received and decoded and the drops; it checks only that
// every frame the reader got was decoded or counted, never a speed (under TCG the figure depends
// on the host).
//
// What vcan can and cannot emulate: frames written with CAN_ERR_FLAG are delivered to error-frame
// listeners exactly like controller error frames, so error classes and the bus-off reopen are
// tested; real bus errors (bit/stuff errors, error counters, automatic bus-off recovery) need a
// controller and are not. Interface down/up is real.
//
// Usage: can_vm_test [--create] [--bench-frames N] [interface]
//   --create makes the vcan interface via netlink; --bench-frames sets N (default 20000, 0 skips
//   the throughput phase).
// Over 400 lines: it is the whole payload of the VM (one static binary): functional checks and
// the throughput phase.
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <linux/if_link.h>
#include <linux/netlink.h>
#include <linux/rtnetlink.h>
#include <net/if.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <sched.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "vibfuse/can/decoder.hpp"
#include "vibfuse/can/socket.hpp"

using namespace vibfuse::can;

namespace {

std::vector<std::string> failures;
void check(bool ok, const std::string& what) {
  std::printf("  %s %s\n", ok ? "ok  " : "FAIL", what.c_str());
  if (!ok) failures.push_back(what);
}

void add_attr(nlmsghdr* n, unsigned short type, const void* data, std::size_t len) {
  auto* rta = reinterpret_cast<rtattr*>(reinterpret_cast<char*>(n) + NLMSG_ALIGN(n->nlmsg_len));
  rta->rta_type = type;
  rta->rta_len = static_cast<unsigned short>(RTA_LENGTH(len));
  if (len) std::memcpy(reinterpret_cast<char*>(rta) + RTA_LENGTH(0), data, len);
  n->nlmsg_len = NLMSG_ALIGN(n->nlmsg_len) + RTA_ALIGN(rta->rta_len);
}

// `ip link add dev NAME type vcan` by hand: busybox ip cannot create vcan links.
bool create_vcan(const std::string& name) {
  const int s = socket(AF_NETLINK, SOCK_RAW | SOCK_CLOEXEC, NETLINK_ROUTE);
  if (s < 0) return false;
  alignas(nlmsghdr) char buf[512] = {};
  auto* n = reinterpret_cast<nlmsghdr*>(buf);
  n->nlmsg_len = NLMSG_LENGTH(sizeof(ifinfomsg));
  n->nlmsg_type = RTM_NEWLINK;
  n->nlmsg_flags = NLM_F_REQUEST | NLM_F_CREATE | NLM_F_EXCL | NLM_F_ACK;
  auto* ifi = reinterpret_cast<ifinfomsg*>(buf + NLMSG_HDRLEN);
  ifi->ifi_family = AF_UNSPEC;
  add_attr(n, IFLA_IFNAME, name.c_str(), name.size() + 1);
  auto* linkinfo = reinterpret_cast<rtattr*>(buf + NLMSG_ALIGN(n->nlmsg_len));
  add_attr(n, IFLA_LINKINFO, nullptr, 0);
  add_attr(n, IFLA_INFO_KIND, "vcan", 4);
  linkinfo->rta_len =
      static_cast<unsigned short>(buf + n->nlmsg_len - reinterpret_cast<char*>(linkinfo));
  sockaddr_nl sa{};
  sa.nl_family = AF_NETLINK;
  bool ok = sendto(s, buf, n->nlmsg_len, 0, reinterpret_cast<sockaddr*>(&sa), sizeof sa) >= 0;
  alignas(nlmsghdr) char reply[512];
  const ssize_t r = ok ? recv(s, reply, sizeof reply, 0) : -1;
  if (r >= static_cast<ssize_t>(NLMSG_LENGTH(sizeof(nlmsgerr)))) {
    const auto* e = reinterpret_cast<const nlmsgerr*>(reply + NLMSG_HDRLEN);
    ok = e->error == 0 || e->error == -EEXIST;
    if (!ok) std::printf("RTM_NEWLINK: %s\n", std::strerror(-e->error));
  } else {
    ok = false;
  }
  close(s);
  return ok;
}

bool set_link(const std::string& name, bool up, int mtu) {
  const int s = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (s < 0) return false;
  ifreq ifr{};
  std::strncpy(ifr.ifr_name, name.c_str(), IFNAMSIZ - 1);
  bool ok = ioctl(s, SIOCGIFFLAGS, &ifr) == 0;
  if (ok && mtu > 0 && !up) {
    ifreq m = ifr;
    m.ifr_mtu = mtu;
    ok = ioctl(s, SIOCSIFMTU, &m) == 0;
  }
  if (ok) {
    if (up)
      ifr.ifr_flags = static_cast<short>(ifr.ifr_flags | IFF_UP);
    else
      ifr.ifr_flags = static_cast<short>(ifr.ifr_flags & ~IFF_UP);
    ok = ioctl(s, SIOCSIFFLAGS, &ifr) == 0;
  }
  close(s);
  return ok;
}

struct Rec {
  std::uint32_t stream;
  std::int64_t first_index;
  std::vector<double> v;
  std::int64_t t_ns;
  std::uint32_t flags;
};

/// Records samples from the reader thread; the main thread reads under the same mutex.
class Sink final : public SampleSink {
 public:
  void samples(std::uint32_t stream, std::int64_t first, std::span<const double> v, std::int64_t t,
               std::uint32_t flags) override {
    // The throughput phase only counts: recording 20 000 frames would measure this sink's
    // allocations, not the reader.
    if (count_only.load(std::memory_order_relaxed)) {
      counted.fetch_add(v.size(), std::memory_order_relaxed);
      return;
    }
    std::lock_guard g(m);
    recs.push_back({stream, first, {v.begin(), v.end()}, t, flags});
  }
  void flush() override {}
  std::size_t size() {
    std::lock_guard g(m);
    return recs.size();
  }
  std::mutex m;
  std::vector<Rec> recs;
  std::atomic<bool> count_only{false};
  std::atomic<std::uint64_t> counted{0};  ///< samples seen while count_only
};

template <class Pred>
bool wait_for(Pred p, int timeout_ms = 5000) {
  for (int i = 0; i < timeout_ms; ++i) {
    if (p()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return p();
}

Frame classic(std::uint32_t id, std::uint8_t seq, std::int16_t base) {
  Frame f;
  f.id = id;
  f.length = 7;
  for (int i = 0; i < 3; ++i) {
    const auto v = static_cast<std::uint16_t>(base + i);
    f.data[static_cast<std::size_t>(2 * i)] = static_cast<std::uint8_t>(v & 0xFF);
    f.data[static_cast<std::size_t>(2 * i + 1)] = static_cast<std::uint8_t>(v >> 8);
  }
  f.data[6] = seq;
  return f;
}

/// A 64-byte FD frame of the FD layout (extended id, bit-rate switch): samples -(i + base) and
/// sequence byte 60 = `seq`.
Frame fd_frame(std::uint32_t id, std::uint8_t seq, int base) {
  Frame f;
  f.id = id;
  f.extended = true;
  f.fd = true;
  f.fd_flags = CANFD_BRS;
  f.length = 64;
  for (int i = 0; i < 30; ++i) {
    const auto v = static_cast<std::uint16_t>(-(i + base));
    f.data[static_cast<std::size_t>(2 * i)] = static_cast<std::uint8_t>(v & 0xFF);
    f.data[static_cast<std::size_t>(2 * i + 1)] = static_cast<std::uint8_t>(v >> 8);
  }
  f.data[60] = seq;
  return f;
}

}  // namespace

int main(int argc, char** argv) {
  std::setvbuf(stdout, nullptr, _IONBF, 0);
  bool create = false;
  std::string ifname = "vcan0";
  std::size_t bench_frames = 20000;
  for (int i = 1; i < argc; ++i) {
    if (std::string(argv[i]) == "--create")
      create = true;
    else if (std::string(argv[i]) == "--bench-frames" && i + 1 < argc)
      bench_frames = std::stoul(argv[++i]);
    else
      ifname = argv[i];
  }
  if (create && !create_vcan(ifname)) {
    std::printf("CAN_VM_TEST: FAIL cannot create %s\n", ifname.c_str());
    return 1;
  }
  // CAN FD needs the FD MTU (72) on the interface; set while down.
  set_link(ifname, false, CANFD_MTU);
  if (!set_link(ifname, true, 0)) {
    std::printf("CAN_VM_TEST: FAIL cannot bring %s up\n", ifname.c_str());
    return 1;
  }

  Layout a;  // classic 0x100: 3 int16 + sequence byte
  a.id = 0x100;
  a.samples_per_frame = 3;
  a.sequence_byte = 6;
  a.stream = 0;
  Layout b;  // FD extended 0x1ABCDEF: 30 int16 + sequence byte 60, 64-byte frames
  b.id = 0x1ABCDEF;
  b.extended = true;
  b.fd = true;
  b.samples_per_frame = 30;
  b.sequence_byte = 60;
  b.stream = 1;
  FrameDecoder dec({a, b});
  Sink sink;
  ReaderCounters rc;
  ReaderConfig cfg;
  cfg.socket.interface = ifname;
  cfg.socket.fd = true;
  cfg.socket.ids = {{a.id, a.extended}, {b.id, b.extended}};
  cfg.nominal_rate_hz = {1000.0, 0.0};  // stream 0 nominally 1 kHz: we send far less
  cfg.reconnect_min_s = 0.05;
  cfg.reconnect_max_s = 0.2;
  cfg.rate_check_period_s = 0.2;
  std::jthread reader_thread([&](std::stop_token st) {
    SocketCanReader r(cfg, dec, sink, rc, [](std::string_view m) {
      std::printf("  reader: %.*s\n", static_cast<int>(m.size()), m.data());
    });
    r.run(st);
  });
  check(wait_for([&] { return rc.connected.load() == 1; }), "reader connected");

  std::string err;
  SocketConfig scfg{.interface = ifname, .fd = true, .error_frames = false};
  int tx = open_can_socket(scfg, err);
  if (tx < 0) {
    std::printf("CAN_VM_TEST: FAIL sender socket: %s\n", err.c_str());
    return 1;
  }
  // The sender must not receive its own traffic into its queue forever: it never reads, which
  // is fine for the few frames sent here.
  const auto send = [&](const Frame& f) {
    std::uint8_t buf[CANFD_MTU];
    const std::size_t n = frame_to_kernel(f, buf);
    if (write(tx, buf, n) != static_cast<ssize_t>(n)) {
      std::printf("  write: %s\n", std::strerror(errno));
      return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
    return true;
  };
  const std::int64_t t_start = monotonic_ns();

  // 1. Classic frames with a lost sequence number (3 missing).
  for (std::uint8_t s : {0, 1, 2, 4, 5}) send(classic(0x100, s, static_cast<std::int16_t>(10 * s)));
  // 2. Frames the kernel filter must drop: unknown id, extended id with the same number.
  send(classic(0x555, 9, 0));
  Frame ext = classic(0x100, 9, 0);
  ext.extended = true;
  send(ext);
  // 3. Malformed for the layout: wrong length, FD frame on the classic id.
  Frame shortf = classic(0x100, 6, 0);
  shortf.length = 6;
  send(shortf);
  Frame fdc = classic(0x100, 6, 0);
  fdc.fd = true;
  fdc.length = 8;
  send(fdc);
  // 4. Two FD frames, samples -i.
  for (std::uint8_t s = 0; s < 2; ++s) send(fd_frame(b.id, s, 100 * s));
  check(wait_for([&] { return sink.size() >= 7; }), "7 sample frames received");
  {
    std::lock_guard g(sink.m);
    std::vector<std::int64_t> idx0;
    for (const auto& r : sink.recs) {
      if (r.stream == 0) idx0.push_back(r.first_index);
    }
    check(idx0 == std::vector<std::int64_t>({0, 3, 6, 12, 15}),
          "classic indices 0 3 6 12 15 (seq 3 lost -> gap)");
    bool vals = sink.recs.size() >= 4 && sink.recs[3].v == std::vector<double>({40, 41, 42});
    check(vals, "classic samples of seq 4 are 40 41 42");
    check(sink.recs.size() >= 4 && (sink.recs[3].flags & 1U) != 0,
          "gap flag on the frame after the loss");
    int fd_ok = 0;
    for (const auto& r : sink.recs) {
      if (r.stream == 1 && r.v.size() == 30 &&
          r.v[29] == -(29 + 100.0 * static_cast<double>(r.first_index / 30)))
        ++fd_ok;
    }
    check(fd_ok == 2, "two 64-byte FD frames decoded (30 samples each)");
    bool ts_ok = true;
    for (const auto& r : sink.recs)
      ts_ok = ts_ok && r.t_ns > t_start - 1'000'000'000 && r.t_ns <= monotonic_ns();
    check(ts_ok, "kernel receive timestamps converted to CLOCK_MONOTONIC");
  }
  check(rc.no_timestamp.load() == 0, "every frame carried a kernel timestamp");
  check(dec.counters().wrong_length.load() == 1, "wrong-length frame counted");
  check(dec.counters().fd_mismatch.load() == 1, "FD frame on classic layout counted");
  check(dec.counters().unknown_id.load() == 0, "kernel filter dropped unknown and extended ids");
  check(dec.counters().lost_frames.load() == 1, "one lost frame counted");

  // 5. Error frames (emulated: CAN_ERR_FLAG frames reach error listeners like controller ones).
  Frame e;
  e.error = true;
  e.id = CAN_ERR_CRTL | CAN_ERR_PROT;
  e.length = 8;
  e.data[1] = CAN_ERR_CRTL_RX_PASSIVE;
  send(e);
  check(wait_for([&] { return rc.errors.controller.load() == 1; }),
        "controller error frame counted");
  check(rc.errors.protocol.load() == 1 && rc.errors.error_passive.load() == 1,
        "protocol and error-passive classes counted");
  Frame busoff;
  busoff.error = true;
  busoff.id = CAN_ERR_BUSOFF;
  busoff.length = 8;
  send(busoff);
  check(wait_for([&] { return rc.reconnects.load() >= 1 && rc.connected.load() == 1; }),
        "bus-off: socket reopened");
  check(rc.errors.bus_off.load() == 1, "bus-off counted");

  // 6. Interface down and up again: survived, data continues with increasing indices.
  const std::uint64_t before = rc.reconnects.load();
  set_link(ifname, false, 0);
  check(wait_for([&] { return rc.connected.load() == 0; }), "interface down noticed");
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  set_link(ifname, true, 0);
  check(wait_for([&] { return rc.reconnects.load() > before && rc.connected.load() == 1; }),
        "reconnected after interface up");
  // The sender's socket got ENETDOWN as well: a sender reopens too.
  close(tx);
  tx = open_can_socket(scfg, err);
  check(tx >= 0, "sender reopened: " + err);
  const std::size_t n_before = sink.size();
  for (std::uint8_t s : {6, 7}) send(classic(0x100, s, static_cast<std::int16_t>(10 * s)));
  check(wait_for([&] { return sink.size() >= n_before + 2; }), "frames after reconnect received");
  {
    std::lock_guard g(sink.m);
    std::int64_t last = -1;
    bool inc = true;
    for (const auto& r : sink.recs) {
      if (r.stream != 0) continue;
      inc = inc && r.first_index > last;
      last = r.first_index;
    }
    check(inc, "stream 0 indices strictly increasing across reconnects");
  }
  // 7. Falling behind: stream 0 is nominally 1 kHz, we sent a handful of frames.
  check(wait_for([&] { return rc.behind_events.load() > 0; }), "falling behind reported");

  // 8. Throughput through the real reader (printed, not checked: see the header comment).
  if (bench_frames > 0) {
    sink.count_only = true;
    std::uint8_t seq_classic = 8;  // continues stream 0 after seq 7 above
    std::uint8_t seq_fd = 2;       // continues stream 1 after the two FD frames above
    struct Run {
      double frames_per_s = 0, decoded_per_s = 0, samples_per_s = 0, send_per_s = 0;
      std::uint64_t received = 0, decoded = 0, rejected = 0, kernel_drops = 0, drops = 0;
      std::uint64_t enobufs = 0;
    };
    // Sends `n` frames like `proto` (sequence byte `seq_at` from `seq` on), keeping at most
    // `window` frames not yet read by the reader (0: unpaced), then waits for the reader to
    // stop making progress.
    const auto run = [&](Frame proto, std::size_t seq_at, std::uint8_t& seq, std::size_t n,
                         std::size_t window) {
      const std::uint64_t frames0 = rc.frames.load(), drops0 = rc.kernel_drops.load();
      const std::uint64_t ok0 = dec.counters().ok.load();
      const std::uint64_t rej0 = dec.counters().rejected();
      const std::uint64_t samples0 = sink.counted.load();
      const auto read_so_far = [&] { return rc.frames.load() - frames0; };
      Run r;
      std::uint8_t buf[CANFD_MTU];
      const auto send_one = [&] {
        proto.data[seq_at] = seq;
        const std::size_t len = frame_to_kernel(proto, buf);
        while (write(tx, buf, len) != static_cast<ssize_t>(len)) {
          if (errno != ENOBUFS && errno != EAGAIN) {
            std::printf("  bench write: %s\n", std::strerror(errno));
            return false;
          }
          ++r.enobufs;  // the socket's send queue is full: let the receive side run, retry
          sched_yield();
        }
        ++seq;
        return true;
      };
      // Frames given up on in window mode (dropped: they will never be read), so that a drop
      // does not stall the window for good.
      std::uint64_t written_off = 0;
      const std::int64_t t0 = monotonic_ns();
      for (std::uint64_t i = 0; i < n; ++i) {
        // On one vCPU the reader only runs when we yield.
        for (std::int64_t t_wait = monotonic_ns();
             window > 0 && i - written_off - read_so_far() >= window;) {
          if (monotonic_ns() - t_wait > 100'000'000) {
            written_off = i - read_so_far();
            break;
          }
          sched_yield();
        }
        if (!send_one()) break;
      }
      const std::int64_t t_sent = monotonic_ns();
      std::uint64_t last = read_so_far();
      std::int64_t t_last = monotonic_ns();
      while (last < n && monotonic_ns() - t_last < 500'000'000) {
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
        if (read_so_far() != last) {
          last = read_so_far();
          t_last = monotonic_ns();
        }
      }
      const double recv_s = static_cast<double>(t_last - t0) * 1e-9;
      r.frames_per_s = static_cast<double>(last) / recv_s;
      r.decoded_per_s = static_cast<double>(dec.counters().ok.load() - ok0) / recv_s;
      r.samples_per_s = static_cast<double>(sink.counted.load() - samples0) / recv_s;
      r.send_per_s = static_cast<double>(n) / (static_cast<double>(t_sent - t0) * 1e-9);
      // SO_RXQ_OVFL reports drops with the next frame read: one more frame closes this run's
      // drop count (it is counted as sent, received and decoded).
      if (send_one()) wait_for([&] { return read_so_far() > last; }, 1000);
      r.received = read_so_far();
      r.kernel_drops = rc.kernel_drops.load() - drops0;
      r.drops = n + 1 - r.received;
      r.decoded = dec.counters().ok.load() - ok0;
      r.rejected = dec.counters().rejected() - rej0;
      return r;
    };
    const Frame fdp = fd_frame(b.id, 0, 0);
    const auto field = [](const char* kind, const Run& r) {
      std::printf(
          " %s frames_per_s=%.0f decoded_per_s=%.0f samples_per_s=%.0f sent_per_s=%.0f "
          "received=%llu decoded=%llu drops=%llu kernel_drops=%llu enobufs=%llu",
          kind, r.frames_per_s, r.decoded_per_s, r.samples_per_s, r.send_per_s,
          static_cast<unsigned long long>(r.received), static_cast<unsigned long long>(r.decoded),
          static_cast<unsigned long long>(r.drops), static_cast<unsigned long long>(r.kernel_drops),
          static_cast<unsigned long long>(r.enobufs));
    };
    for (const std::size_t window : {std::size_t{0}, std::size_t{64}}) {
      const Run c = run(classic(0x100, 0, 7), 6, seq_classic, bench_frames, window);
      const Run f = run(fdp, 60, seq_fd, bench_frames, window);
      std::printf("CANVM-BENCH mode=%s n=%zu", window == 0 ? "burst" : "window64", bench_frames);
      field("classic", c);
      field("fd", f);
      std::printf("\n");
      for (const Run* r : {&c, &f}) {
        check(r->decoded + r->rejected == r->received,
              std::string("bench ") + (r == &c ? "classic" : "fd") + " " +
                  (window == 0 ? "burst" : "window64") +
                  ": every received frame decoded or counted as rejected");
      }
    }
    sink.count_only = false;
  }

  close(tx);
  reader_thread.request_stop();
  reader_thread.join();
  if (failures.empty()) {
    std::printf("CAN_VM_TEST: PASS\n");
    return 0;
  }
  std::printf("CAN_VM_TEST: FAIL %zu check(s): %s\n", failures.size(), failures.front().c_str());
  return 1;
}
