#pragma once
// 16-bit block floating point (BFP), the encoding of one block of kBlock float32 samples as one
// int8 exponent and kBlock int16 codes: the sample history (history.hpp, whose head comment
// derives the error bound: |x' - x| <= max(peak / 32767.5, 2^-142), peak the largest |x| of the
// block's finite samples; zero reads back as exactly +0; a non-finite sample reads back as NaN)
// and the displacement indicator's 60 s window (outputs/indicators/src/displacement.hpp) store
// their samples this way. Pure functions on plain memory: a caller that shares the block between
// threads does its own (atomic) loads and stores around them.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>

namespace vibfuse::outputs::bfp {

/// Samples per block (one exponent each).
inline constexpr std::size_t kBlock = 64;
/// Smallest exponent: step 2^-141, so float32 denormals are stored exactly.
inline constexpr int kMinExp = -127;
/// The code of a non-finite sample.
inline constexpr std::int16_t kNaN = -32768;

/// Encodes x[0..kBlock) into q[0..kBlock) and returns the block's exponent e: q = round(x *
/// 2^(14-e)) clamped to +-32767, e = max(kMinExp, floor(log2 peak)).
inline std::int8_t encode(const float* x, std::int16_t* q) {
  float peak = 0;
  for (std::size_t k = 0; k < kBlock; ++k) {
    const float a = std::abs(x[k]);
    if (std::isfinite(a)) peak = std::max(peak, a);
  }
  int e = kMinExp;
  if (peak > 0) {
    int k2 = 0;
    std::frexp(peak, &k2);  // peak = f 2^k2, f in [0.5, 1): 2^(k2-1) <= peak < 2^k2
    e = std::max(kMinExp, k2 - 1);
  }
  const double scale = std::ldexp(1.0, 14 - e);  // double: 2^141 is beyond float32
  for (std::size_t k = 0; k < kBlock; ++k) {
    q[k] = kNaN;
    if (std::isfinite(x[k])) {
      const double v = std::nearbyint(static_cast<double>(x[k]) * scale);
      q[k] = static_cast<std::int16_t>(std::clamp(v, -32767.0, 32767.0));
    }
  }
  return static_cast<std::int8_t>(e);
}

/// The value of one code step of a block of exponent e (exact in float32).
inline float step(int e) {
  return std::ldexp(1.0F, e - 14);
}

/// The sample of code q in a block whose step() is `step_value`.
inline float decode(std::int16_t q, float step_value) {
  return q == kNaN ? std::numeric_limits<float>::quiet_NaN() : static_cast<float>(q) * step_value;
}

}  // namespace vibfuse::outputs::bfp
