#pragma once
// Condition indicators of one channel, computed from fused acceleration samples (m/s^2).
// Pure computation: no threads, no I/O, no logging; every buffer and FFT plan is sized in the
// constructor, so push() never allocates. Method and accuracy: docs/indicators.md.
// Memory: a channel keeps its two sample rings (float32) and its values; FFT plans, work
// buffers and constant tables live in a Workspace that the engines of one thread may share.

#include <complex>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "vibfuse/indicators/settings.hpp"
#include "vibfuse/indicators/workspace.hpp"

namespace vibfuse::outputs {
class SampleHistory;
}

namespace vibfuse::indicators {

/// Fixed positions of the indicators every engine computes (bands and envelope values follow).
enum Index : std::size_t {
  kAccRms = 0,        ///< acceleration RMS of the mean-removed window, m/s^2
  kAccPeak,           ///< max |x - mean|, m/s^2
  kAccPeakToPeak,     ///< max - min, m/s^2
  kCrestFactor,       ///< peak / RMS, dimensionless
  kKurtosis,          ///< Pearson (non-excess) kurtosis m4/m2^2: 3 for Gaussian, 1.5 for a sine
  kVelocityRms,       ///< velocity RMS in [velocity_low_hz, velocity_high_hz], mm/s
  kVelocityPeak,      ///< derived ("equivalent") velocity peak, sqrt2 * velocity RMS, mm/s
  kDisplacementPkPk,  ///< displacement peak-to-peak in the displacement band, micrometres
  kFirstBand,         ///< bands, then envelope_rms and the four defect amplitudes (if enabled)
};

/// What one push() produced.
struct PushResult {
  std::uint32_t short_windows = 0;         ///< short-window indicators were recomputed this often
  std::uint32_t displacement_windows = 0;  ///< the displacement indicator was recomputed
};

/// Counters of one engine. Plain data.
struct EngineCounters {
  std::uint64_t samples = 0;
  std::uint64_t nonfinite_samples = 0;  ///< NaN/inf inputs (their windows publish NaN)
  std::uint64_t short_windows = 0;
  std::uint64_t invalid_short_windows = 0;  ///< windows that held a non-finite sample
  std::uint64_t displacement_windows = 0;
  std::uint64_t invalid_displacement_windows = 0;
  std::uint64_t resets = 0;
  std::uint64_t speed_not_found = 0;  ///< speed_search: windows without a line near nominal
  /// Short windows not computed because the shared history no longer held their samples (this
  /// thread fell behind the fusion thread by more than the history's slack); they publish NaN.
  std::uint64_t history_lost_windows = 0;
};

/// How an engine shares and schedules its work. Plain data.
struct EngineOptions {
  /// Shared with the other engines of the owner thread; null: the engine makes its own.
  std::shared_ptr<Workspace> workspace;
  /// Delays every short and displacement window by this fraction of its hop, [0, 1): engines of
  /// many channels fed the same blocks then do not all compute in the same instant (the
  /// monitoring publisher gives channel i of N the phase i/N).
  double hop_phase = 0.0;
  /// The daemon's shared history (outputs/history.hpp): when set, the short window is read from
  /// channel `history_channel` of it instead of from a ring of the engine's own, and push() must
  /// be given each block's first sample index. Must outlive the engine and hold >= one window.
  const outputs::SampleHistory* history = nullptr;
  std::uint32_t history_channel = 0;
};

/// Computes every indicator of one channel. Not thread-safe: one owner thread (and every engine
/// sharing its Workspace has the same one).
/// The constructor validates settings against the sample rate and throws std::invalid_argument.
class ChannelEngine {
 public:
  ChannelEngine(const IndicatorSettings& settings, double fs_hz, EngineOptions options = {});
  ~ChannelEngine();
  ChannelEngine(ChannelEngine&&) noexcept;
  ChannelEngine& operator=(ChannelEngine&&) noexcept;
  ChannelEngine(const ChannelEngine&) = delete;
  ChannelEngine& operator=(const ChannelEngine&) = delete;

  /// Feeds consecutive samples (m/s^2). Indicators are recomputed whenever a hop completes;
  /// values() then holds the latest ones (NaN until the first window is full).
  PushResult push(std::span<const double> samples);
  /// The same, for samples whose first has sample index `first_index` (the fused block's): the
  /// short window is then read from EngineOptions::history by index.
  PushResult push(std::span<const double> samples, std::int64_t first_index);
  /// Forgets all history (after a gap: a window spanning it would mix unrelated signal).
  void reset();

  /// Indicator names, with their unit as suffix (e.g. "velocity_rms_mm_s"); fixed at construction.
  [[nodiscard]] const std::vector<std::string>& names() const;
  /// Latest values, same order as names().
  [[nodiscard]] std::span<const double> values() const;
  [[nodiscard]] const EngineCounters& counters() const;

  /// Short window length actually used (samples; rounded up to an FFT-friendly size) and its hop.
  [[nodiscard]] std::size_t window_samples() const;
  [[nodiscard]] std::size_t hop_samples() const;
  /// The displacement path's decimated rate, Hz, and long window length, samples.
  [[nodiscard]] double displacement_rate_hz() const;
  [[nodiscard]] std::size_t displacement_window_samples() const;
  /// Amplitude envelope spectrum of the latest window (m/s^2 per bin, Hann amplitude-corrected);
  /// empty when envelope analysis is off, before the first window, or once another engine of a
  /// shared Workspace has computed one (read it right after push()). Bin k is at
  /// k * envelope_bin_hz().
  [[nodiscard]] std::span<const double> envelope_spectrum() const;
  [[nodiscard]] double envelope_bin_hz() const;
  /// Sine amplitude (m/s^2, Hann amplitude-corrected) of acceleration bin k of the latest short
  /// window, k in [0, spectrum_bins()); bin k is at k * spectrum_bin_hz(). For spectral alarms.
  /// NaN before the first window and once another engine of a shared Workspace has computed one
  /// (the spectrum is a shared work buffer: read it right after push()).
  [[nodiscard]] double spectrum_amplitude(std::size_t k) const;
  [[nodiscard]] std::size_t spectrum_bins() const;
  [[nodiscard]] double spectrum_bin_hz() const;
  /// Bearing defect frequencies in use (all zero without a bearing); from geometry with
  /// speed_search they follow the latest window's measured speed (NaN when it was not found).
  [[nodiscard]] const DefectFrequencies& defect_frequencies() const;
  /// Shaft speed of the latest window, Hz: the configured shaft_speed_hz, or with speed_search
  /// the measured one (NaN before the first window and when no line was found near nominal);
  /// NaN without shaft_speed_hz. Order bands and geometry defect frequencies use this speed.
  [[nodiscard]] double shaft_speed_hz() const;
  /// A measured speed from outside (a tacho, docs/orders.md), Hz, used instead of speed_search
  /// by the windows that complete while it is set; NaN: none (speed_search measures again).
  /// Without speed_search the configured shaft_speed_hz stays in use.
  void set_external_speed(double hz);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Smallest n' >= n whose only prime factors are 2, 3 and 5, and even (kissfft's fast radices).
std::size_t next_fast_fft_size(std::size_t n);

}  // namespace vibfuse::indicators
