#pragma once
// Computed order tracking: the fused signal is resampled at equal shaft-angle increments
// interpolated from the tacho pulses, then analysed per revolution (amplitude and phase of the
// tracked orders relative to the keyphasor) and per frame (the order spectrum). Pure computation:
// no threads, no I/O; every buffer and FFT plan is sized in the constructor, so push_*() never
// allocate. Method and accuracy: docs/orders.md.

#include <array>
#include <complex>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "vibfuse/config/schema.hpp"
#include "vibfuse/orders/tacho.hpp"

namespace vibfuse::orders {

/// Orders one tracker follows at most.
inline constexpr std::size_t kMaxOrders = 8;

/// Order-tracking settings (part of the `orders` publisher's settings). Plain data.
struct TrackerSettings {
  int samples_per_rev = 64;  ///< angle-domain rate; orders up to samples_per_rev / 2 * 0.8
  int track_revs = 4;        ///< window of the tracked orders' amplitude and phase, revolutions
  int spectrum_revs = 16;    ///< order-spectrum frame, revolutions (resolution 1/spectrum_revs)
  std::vector<double> orders{1.0, 2.0};  ///< tracked orders (1 = 1x)
  double min_speed_hz = 0.5;             ///< slower: no tracking (pulse intervals too long to hold)
  static const config::Schema<TrackerSettings>& schema();
};

/// Amplitude (peak, in the signal's unit: m/s^2) and phase lag (degrees in [0, 360), from the
/// keyphasor to the order's positive peak, Bently convention) of one order. Plain data.
struct OrderValue {
  double amplitude = 0.0;
  double phase_deg = 0.0;
};

/// One revolution's result: the tracked orders over the last track_revs revolutions.
struct Revolution {
  std::int64_t rev = 0;                         ///< revolutions since the tracker's reference pulse
  double center_index = 0.0;                    ///< sample index at the middle of the window
  double speed_hz = 0.0;                        ///< mean shaft speed over the window
  std::array<OrderValue, kMaxOrders> orders{};  ///< TrackerSettings::orders order
};

/// A line found in the order spectrum.
struct OrderLine {
  double order = 0.0;      ///< interpolated position
  double amplitude = 0.0;  ///< peak, window-corrected
};

/// Counters of a tracker. Plain data.
struct TrackerCounters {
  std::uint64_t samples = 0;
  std::uint64_t angle_samples = 0;  ///< resampled points
  std::uint64_t revolutions = 0;    ///< Revolution results
  std::uint64_t spectra = 0;
  std::uint64_t restarts = 0;         ///< tracking restarted (sample gap, pulse break, too slow)
  std::uint64_t late_pulses = 0;      ///< pulses arriving after their samples left the history
  std::uint64_t invalid_windows = 0;  ///< windows holding a non-finite sample (skipped)
};

/// Tracks the orders of one channel. Not thread-safe: one owner thread. The constructor throws
/// std::invalid_argument on bad settings (too many orders, an order above the usable band, a
/// sample rate too low for the angle-domain rate at min_speed_hz, ...).
class OrderTracker {
 public:
  OrderTracker(const TrackerSettings& settings, int pulses_per_rev, double fs_hz);
  ~OrderTracker();
  OrderTracker(OrderTracker&&) noexcept;
  OrderTracker& operator=(OrderTracker&&) noexcept;

  /// Validated tacho pulses (any order relative to the samples; positions on this channel's
  /// sample clock). A break in the sequence restarts tracking.
  void push_pulses(std::span<const Pulse> pulses);
  /// Consecutive signal samples starting at sample index first_index; a jump restarts tracking.
  void push_samples(std::int64_t first_index, std::span<const double> samples);
  /// Revolutions completed since the previous call (valid until the next push).
  std::span<const Revolution> take();
  /// Forgets samples and pulses (counted as a restart).
  void reset();

  /// Amplitude order spectrum of the newest frame (peak amplitude per bin, Hann-corrected); bin k
  /// is order k / spectrum_revs. Empty before the first frame.
  [[nodiscard]] std::span<const double> spectrum() const;
  [[nodiscard]] double spectrum_bin_order() const;
  /// The largest line of spectrum() in [low_order, high_order], refined between bins (exact
  /// for a lone line under the Hann window); amplitude 0 when the spectrum is empty.
  [[nodiscard]] OrderLine find_line(double low_order, double high_order) const;

  [[nodiscard]] const TrackerSettings& settings() const;
  [[nodiscard]] const TrackerCounters& counters() const;
  /// The latest revolution (rev = -1 before the first).
  [[nodiscard]] const Revolution& latest() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace vibfuse::orders
