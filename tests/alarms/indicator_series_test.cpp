// Every indicator a channel monitor makes (the engine's, bands, envelope and bearing defects,
// spectral bands in both units) has a family in base units with one unit per family
// (vibfuse/outputs/indicator_series.hpp, docs/metrics.md "Indicator families"), no two indicators
// share a series, and the readers' inverse (web JSON, MQTT) gives back the name and the value in
// the indicator's own unit.
#include <gtest/gtest.h>
#include <prometheus/registry.h>

#include <cmath>
#include <regex>
#include <set>

#include "vibfuse/alarms/indicator_families.hpp"
#include "vibfuse/alarms/monitor.hpp"
#include "vibfuse/outputs/indicator_series.hpp"

namespace vibfuse::alarms {
namespace {

ChannelMonitor rich_monitor() {
  indicators::IndicatorSettings ind;
  ind.shaft_speed_hz = 25.0;
  indicators::BandSettings b;
  b.name = "gear";
  b.low_hz = 100.0;
  b.high_hz = 400.0;
  ind.bands = {b};
  ind.envelope.enabled = true;
  indicators::BearingSettings bearing;
  bearing.bpfo_hz = 87.0;
  bearing.bpfi_hz = 133.0;
  bearing.bsf_hz = 57.0;
  bearing.ftf_hz = 10.0;
  ind.envelope.bearing = bearing;
  AlarmsSettings al;
  SpectralBandSettings acc;
  acc.name = "mesh";
  acc.low_hz = 200.0;
  acc.high_hz = 300.0;
  acc.alert = 1.0;
  SpectralBandSettings vel = acc;
  vel.name = "onex";
  vel.spectrum = "velocity";
  al.spectral = {acc, vel};
  return ChannelMonitor(ind, al, 25600.0);
}

TEST(IndicatorSeries, EveryIndicatorHasABaseUnitFamilyAndReadsBack) {
  const ChannelMonitor m = rich_monitor();
  const auto& names = m.indicator_names();
  ASSERT_GE(names.size(), 16U);  // 9 fixed + band + 4 defects + 2 spectral
  prometheus::Registry reg;
  IndicatorFamilies families(&reg);
  // Base units only (Prometheus naming guide), in the family name's suffix.
  const std::regex unit_suffix(
      "^vibfuse_[a-z_]+_(meters_per_second_squared|meters_per_second|meters|ratio)$");
  std::set<std::pair<std::string, std::string>> seen;  // (family, band/defect label)
  for (std::size_t i = 0; i < names.size(); ++i) {
    const auto s = outputs::indicator_series(names[i]);
    ASSERT_TRUE(s.has_value()) << names[i];
    for (const auto& f :
         {s->value_family(), s->baseline_family(), s->spread_family(), s->threshold_family()}) {
      EXPECT_TRUE(std::regex_match(f, unit_suffix)) << names[i] << " -> " << f;
    }
    EXPECT_TRUE(seen.emplace(s->value_family(), s->label_value).second) << names[i];
    // A value in the indicator's unit: 1.5 (mm/s, µm, m/s², ratio).
    families.add(IndicatorFamilies::Kind::kValue, names[i], {{"channel", "c"}}).set(1.5);
  }
  std::set<std::string> read_back;
  for (const auto& f : reg.Collect()) {
    for (const auto& metric : f.metric) {
      const auto r = outputs::indicator_of_series(f.name, metric);
      ASSERT_TRUE(r.has_value()) << f.name;
      EXPECT_NEAR(r->value, 1.5, 1e-12) << r->name;
      read_back.insert(r->name);
      // The exported value is in the base unit: mm/s and µm scaled down.
      const auto s = outputs::indicator_series(r->name);
      EXPECT_NEAR(metric.gauge.value, 1.5 / s->per_base, 1e-15) << f.name;
    }
  }
  EXPECT_EQ(read_back, std::set<std::string>(names.begin(), names.end()));
  EXPECT_NEAR(outputs::indicator_series("velocity_rms_mm_s")->per_base, 1e3, 0);
  EXPECT_NEAR(outputs::indicator_series("displacement_pk2pk_um")->per_base, 1e6, 0);
  EXPECT_FALSE(outputs::indicator_series("no_such_indicator").has_value());
}

}  // namespace
}  // namespace vibfuse::alarms
