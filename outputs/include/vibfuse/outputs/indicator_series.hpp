#pragma once
// The Prometheus families of the condition indicators: one family per indicator, in base SI units
// (Prometheus' naming guide: one unit per family, base units), so `velocity_rms_mm_s` is exported
// as vibfuse_velocity_rms_meters_per_second in m/s. The indicator engine and the alarm rules keep
// their names and units (mm/s, µm: what ISO 10816-3 and operators use); only the metrics change.
// The monitoring publisher writes these families, and the readers of the registry (web UI JSON,
// MQTT uplink) map them back to the indicator names with indicator_of_series(), so their
// payloads keep the indicator names and units. The table of names is docs/metrics.md, "Indicator
// families". Pure functions; thread-safe.

#include <prometheus/client_metric.h>

#include <array>
#include <optional>
#include <string>
#include <string_view>

namespace vibfuse::outputs {

/// How one indicator is exported: family stem and unit, the factor from the indicator's own unit
/// to the base unit, and the label that tells apart indicators sharing a family (band, defect).
struct IndicatorSeries {
  std::string stem;  ///< e.g. "vibfuse_velocity_rms"
  std::string unit;  ///< e.g. "meters_per_second" (base unit, Prometheus spelling)
  /// Indicator units per base unit: exported value = indicator value / per_base (mm/s -> m/s:
  /// 1000). A division by the exact 1000 or 1e6 keeps 4.5 mm/s at 0.0045, not 0.004500000000000001.
  double per_base = 1.0;
  std::string label_key;    ///< "" or "band" / "defect"
  std::string label_value;  ///< the band's name or the defect (bpfo, bpfi, bsf, ftf)

  /// The indicator's current value.
  [[nodiscard]] std::string value_family() const { return stem + "_" + unit; }
  /// Its baseline (exponential mean; with a `state` label the learnt median).
  [[nodiscard]] std::string baseline_family() const { return stem + "_baseline_" + unit; }
  /// The robust spread of a learnt baseline (1.4826 x MAD), `state` label.
  [[nodiscard]] std::string spread_family() const { return stem + "_baseline_spread_" + unit; }
  /// The alarm levels on it, `level` label (alert, danger).
  [[nodiscard]] std::string threshold_family() const { return stem + "_threshold_" + unit; }
};

namespace detail {
struct FixedIndicator {
  std::string_view name, stem, unit;
  double per_base;
};
inline constexpr std::string_view kMs2 = "meters_per_second_squared";
// The engine's fixed indicators (indicators/src/engine.cpp), in its order.
inline constexpr std::array<FixedIndicator, 9> kFixedIndicators{{
    {"acceleration_rms_m_s2", "vibfuse_acceleration_rms", kMs2, 1.0},
    {"acceleration_peak_m_s2", "vibfuse_acceleration_peak", kMs2, 1.0},
    {"acceleration_pk2pk_m_s2", "vibfuse_acceleration_peak_to_peak", kMs2, 1.0},
    {"crest_factor", "vibfuse_crest_factor", "ratio", 1.0},
    {"kurtosis", "vibfuse_kurtosis", "ratio", 1.0},
    {"velocity_rms_mm_s", "vibfuse_velocity_rms", "meters_per_second", 1e3},
    {"velocity_peak_mm_s", "vibfuse_velocity_peak", "meters_per_second", 1e3},
    {"displacement_pk2pk_um", "vibfuse_displacement_peak_to_peak", "meters", 1e6},
    {"envelope_rms_m_s2", "vibfuse_envelope_rms", kMs2, 1.0},
}};
inline constexpr std::string_view kBandStem = "vibfuse_band_acceleration_rms";
inline constexpr std::string_view kDefectStem = "vibfuse_envelope_defect_amplitude";
inline constexpr std::string_view kSpectralStem = "vibfuse_spectral_band_amplitude";
inline constexpr std::array<std::string_view, 4> kDefects{"bpfo", "bpfi", "bsf", "ftf"};
inline bool ends_with(std::string_view s, std::string_view t) {
  return s.size() >= t.size() && s.substr(s.size() - t.size()) == t;
}
inline bool starts_with(std::string_view s, std::string_view t) {
  return s.size() >= t.size() && s.substr(0, t.size()) == t;
}
}  // namespace detail

/// The family of an indicator name of the engine; nullopt for a name the engine does not make.
inline std::optional<IndicatorSeries> indicator_series(std::string_view name) {
  using namespace detail;
  for (const auto& f : kFixedIndicators) {
    if (f.name == name)
      return IndicatorSeries{std::string(f.stem), std::string(f.unit), f.per_base};
  }
  // band_<name>_rms_m_s2 (a configured band of the acceleration spectrum)
  if (starts_with(name, "band_") && ends_with(name, "_rms_m_s2") && name.size() > 14) {
    return IndicatorSeries{std::string(kBandStem), std::string(kMs2), 1.0, "band",
                           std::string(name.substr(5, name.size() - 14))};
  }
  // spectral_<name>_m_s2 | _mm_s (alarms' spectral bands: highest line, docs/alarms.md)
  if (starts_with(name, "spectral_") && name.size() > 9) {
    const auto rest = name.substr(9);
    if (ends_with(rest, "_m_s2") && rest.size() > 5) {
      return IndicatorSeries{std::string(kSpectralStem), std::string(kMs2), 1.0, "band",
                             std::string(rest.substr(0, rest.size() - 5))};
    }
    if (ends_with(rest, "_mm_s") && rest.size() > 5) {
      return IndicatorSeries{std::string(kSpectralStem), "meters_per_second", 1e3, "band",
                             std::string(rest.substr(0, rest.size() - 5))};
    }
  }
  // envelope_<defect>_m_s2 (envelope spectrum amplitude at a bearing defect frequency)
  for (const auto d : kDefects) {
    if (name == "envelope_" + std::string(d) + "_m_s2") {
      return IndicatorSeries{std::string(kDefectStem), std::string(kMs2), 1.0, "defect",
                             std::string(d)};
    }
  }
  return std::nullopt;
}

/// An indicator read back from a value family: its engine name and value in the engine's unit.
struct IndicatorReading {
  std::string name;
  double value = 0.0;
};

/// The inverse of indicator_series() for a value family: nullopt when `family` is not one.
inline std::optional<IndicatorReading> indicator_of_series(const std::string& family,
                                                           const prometheus::ClientMetric& m) {
  using namespace detail;
  auto label = [&](std::string_view key) -> const std::string* {
    for (const auto& l : m.label)
      if (l.name == key) return &l.value;
    return nullptr;
  };
  const double v = m.gauge.value;
  for (const auto& f : kFixedIndicators) {
    if (family == std::string(f.stem) + "_" + std::string(f.unit)) {
      return IndicatorReading{std::string(f.name), v * f.per_base};
    }
  }
  if (family == std::string(kBandStem) + "_" + std::string(kMs2)) {
    if (const auto* b = label("band")) return IndicatorReading{"band_" + *b + "_rms_m_s2", v};
  }
  if (family == std::string(kSpectralStem) + "_" + std::string(kMs2)) {
    if (const auto* b = label("band")) return IndicatorReading{"spectral_" + *b + "_m_s2", v};
  }
  if (family == std::string(kSpectralStem) + "_meters_per_second") {
    if (const auto* b = label("band")) return IndicatorReading{"spectral_" + *b + "_mm_s", v * 1e3};
  }
  if (family == std::string(kDefectStem) + "_" + std::string(kMs2)) {
    if (const auto* d = label("defect")) return IndicatorReading{"envelope_" + *d + "_m_s2", v};
  }
  return std::nullopt;
}

}  // namespace vibfuse::outputs
