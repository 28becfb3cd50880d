#pragma once
// The inside of indicators::ChannelEngine, shared by its source files: engine.cpp (settings
// checks, set-up, the public interface), short_window.cpp (sample intake and the short window's
// time-domain indicators and spectrum) and spectrum.cpp (bands, shaft speed, envelope). Its
// members are grouped by those jobs. Not installed.
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <numbers>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "displacement.hpp"
#include "vibfuse/indicators/engine.hpp"
#include "workspace_impl.hpp"

namespace vibfuse::indicators {

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
inline constexpr double kTwoPi = 2.0 * std::numbers::pi;
// |z| as sqrt(re^2 + im^2): std::abs on a complex is hypot(), whose overflow care costs more
// than the FFTs around it here (16 % of the monitoring thread), for magnitudes of m/s^2.
inline double magnitude(const Complex& z) {
  return std::sqrt(std::norm(z));
}

/// One channel's indicator pipeline. Not thread-safe: its ChannelEngine's owner thread.
struct ChannelEngine::Impl {
  struct BinRange {
    std::size_t lo = 0, hi = 0;  // inclusive bins
  };
  // Order bands keep their orders: with a measured speed their bins move every window.
  struct OrderBand {
    std::size_t index = 0;  // into Spectrum::bands
    double low_order = 0, high_order = 0;
    bool valid = true;  // false: this window's speed is unknown (band reads NaN)
  };

  /// The short window's samples and schedule (short_window.cpp).
  struct Window {
    // The last n samples minus `ref`, float32 (the one copy of the raw window); oldest at
    // ring_pos. Empty with a shared history, which then holds the window
    // (EngineOptions::history).
    std::vector<float> ring;
    const outputs::SampleHistory* history = nullptr;
    std::uint32_t history_channel = 0;
    std::int64_t block_first = 0;  // sample index of the block being pushed
    std::int64_t next_first = 0;   // after the last block pushed (push() without an index)
    std::size_t ring_pos = 0;
    double ref = 0;  // subtracted before storing; the first storable sample since reset
    bool ref_set = false;
    std::uint64_t total = 0;     // samples since reset
    std::uint64_t last_bad = 0;  // 1 + index (since reset) of the latest unstorable sample; 0: none
    std::size_t to_short = 0;    // samples until the next short window is due
  };
  /// The short window's taper and the spectral bands read from its spectrum (spectrum.cpp).
  struct Spectrum {
    Table hann;
    double hann_sum = 0, hann_sq_sum = 0;
    std::size_t bins = 0;  // n/2+1; the spectrum itself is the workspace's
    BinRange velocity;
    std::vector<BinRange> bands;
    std::vector<OrderBand> order_bands;
  };
  /// The shaft speed in use and how it is found (spectrum.cpp).
  struct Shaft {
    double nominal = kNaN;   // configured shaft_speed_hz
    double speed = kNaN;     // in use for this window: nominal, or measured (NaN: not found)
    double external = kNaN;  // from a tacho; finite: replaces speed_search
    bool search = false;
    BinRange bins;
    bool geometry_defects = false;  // defects from bearing geometry: they scale with the speed
    DefectFrequencies nominal_defects;
  };
  /// Envelope analysis of the short window's band (spectrum.cpp).
  struct Envelope {
    bool on = false;
    BinRange bins;
    std::size_t m = 0;  // envelope frame length after shifting the band to 0 Hz (<= n)
    Table hann;
    double hann_sum = 0, hann_sq_sum = 0;
    std::size_t index = 0;  // position of envelope_rms in values
  };

  IndicatorSettings cfg;
  double fs = 0;
  std::vector<std::string> names;
  std::vector<double> values;
  EngineCounters counters;
  DefectFrequencies defects;  // in use: from the settings, or following the shaft speed

  std::shared_ptr<Workspace> ws_owner;  // keeps the shared workspace alive
  Workspace::Impl* ws = nullptr;
  double hop_phase = 0;
  std::size_t n = 0, hop = 0;  // the short window and its hop, samples

  Window window;
  Spectrum spectrum;
  Shaft shaft;
  Envelope envelope;
  std::optional<DisplacementPath> disp;  // made after the checks above it in the constructor

  /// Checks the settings against the rate (std::invalid_argument), sizes every buffer and runs
  /// each transform once.
  Impl(const IndicatorSettings& s, double fs_hz, EngineOptions opt);
  ~Impl();
  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;

  void reset();
  PushResult push(std::span<const double> xs, std::int64_t first_index);
  void push_short(const double* x, std::size_t m, bool any_bad, PushResult& r);
  bool fill_frame(double* frame, bool warm_up, std::int64_t end);
  bool compute_short(bool warm_up, std::int64_t end = 0);
  [[nodiscard]] double band_power(BinRange b, bool velocity) const;
  void follow_speed();
  void apply_speed(double df);
  void compute_envelope();
};

/// Periodic Hann window of `n` points.
std::vector<double> hann_table(std::size_t n);

}  // namespace vibfuse::indicators
