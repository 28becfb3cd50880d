// vibfuse-bench can: CPU cost of the CAN frame decoder and the candump line parser, to compare
// with what a bus can deliver (~7 400 classic or ~6 200 FD frames/s per bus, docs/can.md).
#include <array>
#include <cstdio>
#include <ctime>
#include <string>

#include "command.hpp"
#include "vibfuse/can/candump.hpp"
#include "vibfuse/can/decoder.hpp"

namespace {

using namespace vibfuse::can;

double cpu_s() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + static_cast<double>(t.tv_nsec) * 1e-9;
}

template <class F>
void report(const char* what, long n, std::size_t samples_per_item, F&& body) {
  double best = 1e9;
  for (int rep = 0; rep < 3; ++rep) {
    const double t0 = cpu_s();
    body();
    best = std::min(best, cpu_s() - t0);
  }
  std::printf("%-34s %8.1f ns/frame  %7.2f M frames/s  %7.1f M samples/s\n", what,
              best * 1e9 / static_cast<double>(n), static_cast<double>(n) / best * 1e-6,
              static_cast<double>(n * static_cast<long>(samples_per_item)) / best * 1e-6);
}

int run(const std::vector<std::string>& args) {
  long n = 2'000'000;
  CLI::App app{"CAN frame decoder and candump parser CPU cost", "vibfuse-bench can"};
  app.add_option("frames,--frames", n, "frames (lines) per case")->check(CLI::PositiveNumber);
  if (const int rc = vibfuse::bench::parse_args(app, args); rc >= 0) return rc;
  Layout classic;
  classic.id = 0x100;
  classic.samples_per_frame = 3;
  classic.sequence_byte = 6;
  Layout fd;
  fd.id = 0x1ABCDEF;
  fd.extended = true;
  fd.fd = true;
  fd.samples_per_frame = 30;
  fd.sequence_byte = 60;
  fd.stream = 1;
  std::array<double, kMaxSamplesPerFrame> out{};
  volatile double sink = 0;

  report("decode classic 3 x int16 + seq", n, 3, [&] {
    FrameDecoder dec({classic, fd});
    Frame f;
    f.id = 0x100;
    f.length = 7;
    for (long i = 0; i < n; ++i) {
      f.data[0] = static_cast<std::uint8_t>(i);
      f.data[6] = static_cast<std::uint8_t>(i);
      sink = sink + dec.decode(f, out).count;
    }
  });
  report("decode FD 30 x int16 + seq", n, 30, [&] {
    FrameDecoder dec({classic, fd});
    Frame f;
    f.id = 0x1ABCDEF;
    f.extended = true;
    f.fd = true;
    f.length = 64;
    for (long i = 0; i < n; ++i) {
      f.data[0] = static_cast<std::uint8_t>(i);
      f.data[60] = static_cast<std::uint8_t>(i);
      sink = sink + dec.decode(f, out).count;
    }
  });
  const std::string classic_line = "(1436509052.249713) can0 100#01000200030007";
  std::string fd_line = "(1436509052.249713) can0 01ABCDEF##1";
  for (int i = 0; i < 64; ++i) fd_line += "A5";
  report("candump parse classic line", n, 3, [&] {
    CandumpRecord r;
    for (long i = 0; i < n; ++i)
      sink = sink + static_cast<int>(parse_candump_line(classic_line, r));
  });
  report("candump parse FD 64-byte line", n, 30, [&] {
    CandumpRecord r;
    for (long i = 0; i < n; ++i) sink = sink + static_cast<int>(parse_candump_line(fd_line, r));
  });
  return 0;
}

const vibfuse::bench::Registrar reg{"can", "CAN frame decoder and candump parser CPU cost", run};

}  // namespace
