#pragma once
// Spectral alarms (docs/alarms.md, "Spectral alarms"): the highest line of a band of the
// acceleration, velocity or envelope spectrum, in Hz or in orders of the shaft speed, becomes a
// value the alarm rules judge like any indicator ("spectral_<band>_<unit>"), with the frequency
// of that line kept for the alarm event. Pure computation, no allocation after construction.

#include <optional>
#include <string>
#include <vector>

#include "vibfuse/alarms/baseline.hpp"
#include "vibfuse/config/schema.hpp"
#include "vibfuse/indicators/engine.hpp"

namespace vibfuse::alarms {

/// One band of a spectrum with its alarm levels. Plain data; immutable after parsing.
struct SpectralBandSettings {
  std::string name;
  std::optional<double> low_hz;
  std::optional<double> high_hz;
  std::optional<double> low_order;  ///< multiples of the shaft speed (SpeedSource)
  std::optional<double> high_order;
  /// acceleration (m/s^2), velocity (mm/s, each line integrated) or envelope (m/s^2; needs
  /// indicators.envelope.enabled). Values are sine amplitudes of the highest line.
  std::string spectrum = "acceleration";
  std::optional<double> alert;  ///< the value's unit
  std::optional<double> danger;
  std::optional<LearnedSettings> learned;  ///< levels from this band's baseline per state
  double hysteresis = 0.1;
  double on_delay_s = 5.0;
  double off_delay_s = 10.0;
  bool latch = false;
  static const config::Schema<SpectralBandSettings>& schema();
  /// The value's name as published and judged: spectral_<name>_<m_s2|mm_s>.
  [[nodiscard]] std::string value_name() const;
};

/// Highest line per band of one channel's latest window. Not thread-safe: one owner thread.
class SpectralBands {
 public:
  /// Throws std::invalid_argument on an envelope band without envelope analysis.
  SpectralBands(std::vector<SpectralBandSettings> bands, const indicators::IndicatorSettings& ind);
  /// Recomputes every band from the engine's latest window; speed_hz for order bands (NaN: those
  /// bands read NaN). valid = the window held only finite samples.
  void compute(const indicators::ChannelEngine& e, double speed_hz, bool valid);
  [[nodiscard]] std::size_t size() const { return bands_.size(); }
  [[nodiscard]] const SpectralBandSettings& band(std::size_t i) const { return bands_[i]; }
  /// Value (sine amplitude of the highest line) and frequency of that line, Hz (NaN: none).
  [[nodiscard]] double value(std::size_t i) const { return value_[i]; }
  [[nodiscard]] double frequency_hz(std::size_t i) const { return freq_[i]; }

 private:
  std::vector<SpectralBandSettings> bands_;
  std::vector<double> value_;
  std::vector<double> freq_;
};

}  // namespace vibfuse::alarms
