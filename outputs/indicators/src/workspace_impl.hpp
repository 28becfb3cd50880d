#pragma once
// The inside of indicators::Workspace, for the engine's sources: one Eigen FFT object (kissfft
// keeps its plans and twiddles per size in it), work buffers grown to the largest engine's needs,
// and constant tables cached by what they depend on.

// Eigen's FFT module with its default kissfft backend: header-only, MPL2 like the rest of Eigen,
// mixed-radix (any size with small factors), no FFTW (GPL) to license.
#include <unsupported/Eigen/FFT>

#include <cmath>
#include <complex>
#include <functional>
#include <map>
#include <memory>
#include <tuple>
#include <vector>

#include "vibfuse/indicators/workspace.hpp"

namespace vibfuse::indicators {

using Complex = std::complex<double>;
using Table = std::shared_ptr<const std::vector<double>>;

// Table kinds of the workspace cache.
enum TableKind : int { kHannTable, kTukeyTable, kDisplacementGainTable, kCicTable };

// Samples are stored as float32 after subtracting a reference (the first sample since the last
// reset): every indicator is offset-invariant, and float keeps 24 bits of the vibration itself.
// A sample at or beyond this magnitude (or non-finite) cannot be stored so and invalidates the
// windows that hold it, like a non-finite one; no accelerometer reads 1e30 m/s^2.
constexpr double kStorableLimit = 1e30;
inline bool storable(double x) {
  return std::abs(x) < kStorableLimit;  // false for NaN and inf too
}
// 1 + the position of the last unstorable sample of x[0..n), 0 if none.
inline std::size_t last_unstorable(const double* x, std::size_t n) {
  for (std::size_t i = n; i > 0; --i) {
    if (!storable(x[i - 1])) return i;
  }
  return 0;
}

struct Workspace::Impl {
  Impl() { fft.SetFlag(Eigen::FFT<double>::HalfSpectrum); }

  Eigen::FFT<double> fft;  // HalfSpectrum for real transforms; complex ones are unaffected
  // Work buffers. `frame` is a windowed real frame (short window or displacement window);
  // `spec` the short window's spectrum and `env_amp` its envelope spectrum, which stay readable
  // (ChannelEngine::spectrum_amplitude, envelope_spectrum) until another engine computes a
  // window: `spec_owner` and `env_owner` say whose they are.
  std::vector<double> frame;
  std::vector<Complex> spec, dspec, zspec, z, env_spec;
  std::vector<double> env, env_amp;
  const void* spec_owner = nullptr;
  const void* env_owner = nullptr;

  static void grow(std::vector<double>& v, std::size_t n) {
    if (v.size() < n) v.resize(n, 0.0);
  }
  static void grow(std::vector<Complex>& v, std::size_t n) {
    if (v.size() < n) v.resize(n, Complex{});
  }

  /// A constant table, made once per key by `make` and shared by every engine that asks for it.
  /// Key: (kind, size, up to four parameters the table depends on).
  using Key = std::tuple<int, std::size_t, double, double, double, double>;
  Table table(const Key& key, const std::function<std::vector<double>()>& make) {
    auto& slot = tables[key];
    if (!slot) slot = std::make_shared<const std::vector<double>>(make());
    return slot;
  }
  std::map<Key, Table> tables;
};

}  // namespace vibfuse::indicators
