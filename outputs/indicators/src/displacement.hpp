#pragma once
// The displacement indicator's path of one channel (docs/indicators.md, "Displacement"): CIC
// decimation to >= 8x the band's high edge, a long window of the decimated signal (16-bit block
// floating point, outputs/bfp.hpp: half of float32's 192 kB a channel at 800 Hz, issue 14), and
// per update a forward FFT, double integration with the band edges, an inverse FFT and the
// peak-to-peak of the window's middle third. Split from engine.cpp, which owns the rest.

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "vibfuse/indicators/engine.hpp"
#include "vibfuse/indicators/settings.hpp"
#include "vibfuse/outputs/bfp.hpp"
#include "workspace_impl.hpp"

namespace vibfuse::indicators {

/// One channel's displacement path. Not thread-safe: its engine's thread (and workspace).
/// The constructor throws std::invalid_argument when the rate cannot honour the settings.
class DisplacementPath {
 public:
  DisplacementPath(const IndicatorSettings& cfg, double fs_hz, double hop_phase,
                   Workspace::Impl& ws);

  /// Forgets all history (the next window is due after a full window plus the phase).
  void reset();
  /// Feeds a block; `any_bad`: it holds unstorable samples. Each completed window sets `value_um`
  /// (NaN for a window that held one, counted in `c`). Returns how many windows completed.
  std::uint32_t push(const double* x, std::size_t m, bool any_bad, double& value_um,
                     EngineCounters& c);
  /// Computes the current window into `value_um` (also the constructor's FFT warm-up).
  void compute(double& value_um);

  [[nodiscard]] double rate_hz() const { return fs_d_; }
  [[nodiscard]] std::size_t window_samples() const { return nd_; }

 private:
  friend struct DisplacementPathTestAccess;  // tests/indicators: the float32 reference
  static constexpr std::size_t kBlock = outputs::bfp::kBlock;
  [[nodiscard]] std::vector<double> gain() const;
  // The transform of the window already in ws_.frame[0..nd_) (oldest first, before the mean).
  void compute_frame(double& value_um);
  [[nodiscard]] double decimated_sample() const;
  std::uint32_t push_decimated(double y, double& value_um, EngineCounters& c);

  double low_hz_ = 0, high_hz_ = 0;  // the band's -3 dB edges
  double fs_ = 0;
  double hop_phase_ = 0;
  Workspace::Impl& ws_;
  std::size_t decim_ = 1;  // decimation factor D
  double fs_d_ = 0;
  Table cic_;                 // FIR taps of the CIC, normalised to unit DC gain
  std::size_t taps_ = 0;      // cic_->size()
  std::vector<double> hist_;  // doubled history ring of `taps_` input samples
  std::size_t hist_pos_ = 0, decim_phase_ = 0;
  std::uint64_t in_total_ = 0;     // input samples since reset, for the taint check
  std::uint64_t in_last_bad_ = 0;  // 1 + index of the latest unstorable input sample; 0: none
  std::size_t nd_ = 0, hop_d_ = 0;
  // The window: decimated samples minus ref_. Sample p (counted by total_) is in tail_[p % kBlock]
  // (float32) until its block is complete, then BFP-encoded in block (p / kBlock) % blocks_ of
  // q_ / exp_. blocks_ = nd_ / kBlock + 1 hold the window's complete blocks at any alignment.
  std::vector<std::int16_t> q_;   // blocks_ * kBlock codes
  std::vector<std::int8_t> exp_;  // blocks_ exponents
  std::array<float, kBlock> tail_{};
  std::size_t blocks_ = 0;
  double ref_ = 0;
  bool ref_set_ = false;
  std::uint64_t total_ = 0;     // decimated samples since reset
  std::uint64_t last_bad_ = 0;  // 1 + index of the latest unstorable decimated sample; 0: none
  std::size_t to_window_ = 0;   // decimated samples until the next window is due
  Table tukey_, gain_;
};

}  // namespace vibfuse::indicators
