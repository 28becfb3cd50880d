// vibfuse-bench modbus: CPU cost of decoding Modbus registers into values (decode_many, with
// range checks), per data type, to compare with what a Modbus link can deliver (at most 125
// registers per request: about 60 float32 or 125 int16 values per round trip).
#include <algorithm>
#include <cstdio>
#include <ctime>
#include <string>
#include <vector>

#include "command.hpp"
#include "vibfuse/acquisition/modbus/registers.hpp"

namespace {

namespace mb = vibfuse::acquisition::modbus;

double cpu_s() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + static_cast<double>(t.tv_nsec) * 1e-9;
}

int run(const std::vector<std::string>& args) {
  long rounds = 20000;
  CLI::App app{"Modbus register decoder throughput", "vibfuse-bench modbus"};
  app.add_option("rounds,--rounds", rounds, "decode rounds per data type and order")
      ->check(CLI::PositiveNumber);
  if (const int rc = vibfuse::bench::parse_args(app, args); rc >= 0) return rc;
  constexpr std::size_t kValues = 512;  // one SampleBlock
  std::vector<std::uint16_t> regs(2 * kValues);
  for (std::size_t i = 0; i < regs.size(); ++i) {
    regs[i] = static_cast<std::uint16_t>(0x3F00 + (i * 37) % 0x100);  // finite float32 patterns
  }
  std::vector<double> out(kValues);
  std::vector<char> valid_storage(kValues);
  bool* valid = reinterpret_cast<bool*>(valid_storage.data());
  volatile double sink = 0;
  std::printf("%-24s %10s %14s\n", "type/order", "ns/value", "M values/s");
  for (const auto type : {mb::DataType::int16, mb::DataType::uint16, mb::DataType::int32,
                          mb::DataType::uint32, mb::DataType::float32}) {
    for (const auto order : {mb::WordOrder::ABCD, mb::WordOrder::DCBA}) {
      mb::RegisterFormat f;
      f.type = type;
      f.order = order;
      f.scale = 0.001;
      f.offset = 1.0;
      f.valid_min = -1e30;
      f.valid_max = 1e30;
      double best = 1e9;
      for (int rep = 0; rep < 3; ++rep) {
        mb::DecodeCounters c;
        const double t0 = cpu_s();
        for (long r = 0; r < rounds; ++r) {
          mb::decode_many(f, regs, out, std::span<bool>(valid, kValues), c);
          sink = sink + out[static_cast<std::size_t>(r) % kValues];
        }
        best = std::min(best, cpu_s() - t0);
      }
      const double n = static_cast<double>(rounds) * kValues;
      const std::string name =
          std::string(mb::to_string(type)) + "/" + std::string(mb::to_string(order));
      std::printf("%-24s %10.2f %14.1f\n", name.c_str(), best * 1e9 / n, n / best * 1e-6);
    }
  }
  return 0;
}

const vibfuse::bench::Registrar kRegistrar{
    "modbus", "Modbus register decoder throughput (values/s per data type and order)", run};

}  // namespace
