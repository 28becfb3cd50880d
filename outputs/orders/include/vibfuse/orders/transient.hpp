#pragma once
// Run-up / coast-down capture: while the shaft speed crosses a configured range, the tracked
// orders' amplitude and phase are recorded against speed (a Bode / polar table), and a finished
// table is searched for resonances (an amplitude peak with a phase change of about 180 degrees
// across it, 90 at the peak) whose speeds are the critical speeds. Pure computation: no threads,
// no I/O; the table's storage is reserved at construction.

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "vibfuse/config/schema.hpp"
#include "vibfuse/orders/tracker.hpp"

namespace vibfuse::orders {

/// When to capture and how to judge resonances. Plain data.
struct TransientSettings {
  double low_hz = 0.0;             ///< range bottom, Hz
  double high_hz = 0.0;            ///< range top, Hz
  std::string direction = "both";  ///< run_up, coast_down or both
  std::size_t max_rows = 100000;   ///< table rows at most (one per revolution); then it ends
  /// A peak is a resonance only if the phase changes at least this much across it, degrees.
  double min_phase_change_deg = 90.0;
  /// ... and its amplitude is at least this multiple of the table's median amplitude.
  double min_peak_ratio = 2.0;
  static const config::Schema<TransientSettings>& schema();
};

/// One row: the speed and the tracked orders at one revolution.
struct BodeRow {
  double speed_hz = 0.0;
  double center_index = 0.0;  ///< sample index of the window's middle
  std::array<OrderValue, kMaxOrders> orders{};
};

/// A detected resonance of one order.
struct Resonance {
  std::size_t order_index = 0;     ///< into Transient::orders
  double critical_speed_hz = 0.0;  ///< where the phase is half-way through its change
  double peak_speed_hz = 0.0;      ///< speed of the largest amplitude
  double peak_amplitude = 0.0;     ///< m/s^2
  double phase_change_deg = 0.0;   ///< across the resonance (signed: lag increase > 0)
  double damping_ratio = 0.0;      ///< half-power estimate (f2 - f1) / (2 f_critical)
};

/// A finished capture. Plain data.
struct Transient {
  bool run_up = true;
  std::vector<double> orders;  ///< the tracked orders, in row column order
  std::vector<BodeRow> rows;   ///< in capture order
  std::vector<Resonance> resonances;
};

/// Counters of a capture. Plain data.
struct TransientCounters {
  std::uint64_t started = 0;
  std::uint64_t completed = 0;
  std::uint64_t aborted = 0;    ///< the speed turned back, or the tacho was lost
  std::uint64_t truncated = 0;  ///< ended at max_rows
};

/// Watches the speed and records transients. Not thread-safe: one owner thread.
class TransientCapture {
 public:
  /// Throws std::invalid_argument unless 0 < low_hz < high_hz.
  TransientCapture(const TransientSettings& settings, std::vector<double> orders);

  /// Feeds one revolution; true when it completed a capture (then result() holds it, with its
  /// resonances, until the next push).
  bool push(const Revolution& r);
  /// The tacho was lost: an open capture is dropped (counted), and the next crossing is awaited.
  void abort();
  [[nodiscard]] bool recording() const { return recording_; }
  [[nodiscard]] const Transient& result() const { return current_; }
  [[nodiscard]] const TransientCounters& counters() const { return counters_; }

 private:
  TransientSettings cfg_;
  Transient current_;
  bool recording_ = false;
  bool done_ = false;
  double prev_speed_ = -1.0;
  TransientCounters counters_;
};

/// Resonances of one order of a table (rows in any speed order).
std::vector<Resonance> find_resonances(const Transient& t, std::size_t order_index,
                                       const TransientSettings& settings);

/// The table as CSV: a header `speed_hz,sample_index,<o>x_amplitude_m_s2,<o>x_phase_deg,...`.
std::string to_csv(const Transient& t);
/// The table and its resonances as JSON (docs/orders.md, "Transient files").
nlohmann::json to_json(const Transient& t, const std::string& channel);

}  // namespace vibfuse::orders
