#pragma once
// Learned baselines (docs/alarms.md, "Learned baselines"): robust statistics of one indicator in
// one operating state over a learning period, and the alarm levels they give by ISO 20816-1's
// rule or a statistical one. Pure computation; the bounded sample reservoir is sized at
// construction, so add() never allocates.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "vibfuse/alarms/state_machine.hpp"
#include "vibfuse/config/schema.hpp"

namespace vibfuse::alarms {

/// How a rule's levels follow from a learned baseline. Plain data; immutable after parsing.
struct LearnedSettings {
  /// "iso_20816": alert = baseline + 0.25 x zone B/C, at most 1.25 x zone B/C; danger = zone C/D
  /// (or danger_factor x alert). "statistical": median + k x robust spread.
  std::string method = "iso_20816";
  std::optional<double> zone_bc;  ///< zone B/C boundary, indicator's unit
  std::optional<double> zone_cd;  ///< zone C/D boundary, indicator's unit
  /// Zones from ISO 10816-3 (velocity_rms_mm_s only) when zone_bc/zone_cd are not given: group
  /// and foundation, as AlarmsSettings::iso_10816_3.
  std::optional<int> iso_group;
  std::optional<std::string> iso_foundation;
  std::optional<double> danger_factor;  ///< danger = factor x alert instead of zone C/D
  double alert_spreads = 6.0;           ///< statistical: alert = median + this x spread
  double danger_spreads = 12.0;         ///< statistical: danger = median + this x spread
  /// statistical: the spread used is at least this fraction of the median (a noise-free
  /// simulated or very steady signal would otherwise alarm on its last digit).
  double min_spread_fraction = 0.05;
  static const config::Schema<LearnedSettings>& schema();
};

/// Learning period and persistence of the learned baselines. Plain data.
struct BaselineSettings {
  double learn_s = 14 * 86400.0;  ///< running time in a state needed to learn it, s
  std::size_t max_samples = 512;  ///< reservoir per (indicator, state); thinned 2:1 when full
  std::size_t min_samples = 10;   ///< fewer windows than this never complete a baseline
  /// The file the baselines persist in (atomic replace, versioned JSON); "" = not persisted.
  std::string file = "/var/lib/vibfuse/baselines.json";
  double save_period_s = 300.0;  ///< how often a changed baseline set is written, s (and at stop)
  /// Changing this string (and reloading, SIGHUP) discards every stored baseline once: the value
  /// is stored with them, and a file carrying another value is relearnt.
  std::string relearn_id;
  static const config::Schema<BaselineSettings>& schema();
};

/// Zone boundaries the ISO 20816-1 rule uses, indicator's unit.
struct ZoneBoundaries {
  double bc = 0.0;
  double cd = 0.0;
};
/// The boundaries of a learned rule on `indicator`, from zone_bc/zone_cd or the ISO 10816-3
/// tables (velocity only); nullopt when neither is configured (the caller reports the error).
std::optional<ZoneBoundaries> zone_boundaries(const LearnedSettings& s,
                                              const std::string& indicator);

/// ISO 20816-1 (Annex on setting alarms): alert = baseline + 0.25 x B/C, never above 1.25 x B/C;
/// danger = C/D, or danger_factor x alert.
AlarmLevels iso_20816_levels(double baseline, const ZoneBoundaries& z,
                             std::optional<double> danger_factor, AlarmLevels timing);

/// A learner's persisted state. Plain data.
struct BaselineRecord {
  std::string indicator;
  std::string state;
  std::string fingerprint;  ///< the state's ranges when it was learnt
  double learned_s = 0.0;
  bool done = false;
  double median = 0.0;
  double spread = 0.0;  ///< 1.4826 x median absolute deviation (the normal-consistent MAD)
  std::uint64_t seen = 0;
  std::uint32_t stride = 1;
  std::vector<double> samples;
};

/// Robust statistics of one indicator in one state. Not thread-safe: one owner thread.
class BaselineLearner {
 public:
  BaselineLearner(const BaselineSettings& s, std::string fingerprint);
  /// One indicator window of dt_s running time (NaN values are skipped). Completes the baseline
  /// once learn_s and min_samples are reached (returns true then, once).
  bool add(double value, double dt_s);
  void reset();
  [[nodiscard]] bool done() const { return done_; }
  [[nodiscard]] double median() const { return median_; }
  [[nodiscard]] double spread() const { return spread_; }
  [[nodiscard]] double learned_s() const { return learned_s_; }
  /// Share of the learning period done, 0..1.
  [[nodiscard]] double progress() const;
  [[nodiscard]] BaselineRecord record() const;
  /// Takes over a stored state; false (and nothing changed) when its fingerprint differs or it
  /// is inconsistent (more samples than the reservoir, non-finite statistics).
  bool restore(const BaselineRecord& r);

 private:
  void finish();

  double learn_s_;
  std::size_t cap_;
  std::size_t min_samples_;
  std::string fingerprint_;
  std::vector<double> samples_;
  std::vector<double> scratch_;
  std::uint64_t seen_ = 0;
  std::uint32_t stride_ = 1;
  double learned_s_ = 0.0;
  bool done_ = false;
  double median_ = 0.0;
  double spread_ = 0.0;
};

/// Levels from a completed learner: the method of `s`, timing and hysteresis from `timing`.
AlarmLevels learned_levels(const LearnedSettings& s, const std::optional<ZoneBoundaries>& z,
                           const BaselineLearner& l, AlarmLevels timing);

}  // namespace vibfuse::alarms
