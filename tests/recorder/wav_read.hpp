#pragma once
// Shared by the recorder tests: a test signal exactly representable in float32, a fresh
// directory per test, and WAV files read back with sox/soxi (an independent reader that handles
// IEEE-float format 3).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

namespace vibfuse::recorder::test {

/// Exactly representable in float32 and inside (-1, 1): sox converts through normalised
/// integers and would clip or round anything else. Also exact in the pre-trigger history's
/// 16-bit block floating point (outputs/history.hpp): multiples of 2^-13 of magnitude at most
/// 2^-1, so a block's step (at most 2^-15) divides them; captures of it compare bit-exactly.
inline double value(std::int64_t idx) {
  return static_cast<double>((idx % 8192) - 4096) / 8192.0;
}

/// A fresh, empty temporary directory named after `prefix`, the process and the running test
/// (the fixtures remove it in TearDown).
inline std::filesystem::path fresh_test_dir(const std::string& prefix) {
  const auto dir = std::filesystem::temp_directory_path() /
                   (prefix + std::to_string(::getpid()) + "-" +
                    testing::UnitTest::GetInstance()->current_test_info()->name());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

inline std::string run_capture(const std::string& cmd) {
  std::string out;
  FILE* p = popen(cmd.c_str(), "r");
  if (p == nullptr) return out;
  char buf[65536];
  std::size_t n = 0;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  pclose(p);
  return out;
}

inline long soxi_samples(const std::filesystem::path& f) {
  return std::atol(run_capture("soxi -s '" + f.string() + "' 2>/dev/null").c_str());
}

inline std::vector<float> sox_read(const std::filesystem::path& f) {
  const auto raw = run_capture("sox '" + f.string() + "' -t f32 - 2>/dev/null");
  std::vector<float> x(raw.size() / 4);
  std::memcpy(x.data(), raw.data(), x.size() * 4);
  return x;
}

}  // namespace vibfuse::recorder::test
