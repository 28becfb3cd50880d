// The one metrics mechanism from the daemon's side: a channel declares its series over its
// ChannelStatus in a metrics::SeriesTable, and the generalised exporter (metrics::SeriesExporter)
// exports them with the binding's labels and the status's values; a rebind drops what is not
// bound again, and a counter of an object bound again stays monotonic.
#include <gtest/gtest.h>
#include <prometheus/registry.h>

#include <map>
#include <memory>
#include <optional>
#include <string>

#include "vibfuse/daemon/engine.hpp"
#include "vibfuse/metrics/series.hpp"
#include "vibfuse/metrics/series_exporter.hpp"

// Named per file: the test binary is one unity translation unit (tests/CMakeLists.txt).
namespace vibfuse::daemon::series_test {
namespace {

using LabelMap = std::map<std::string, std::string>;

/// The value of series `name` with exactly `labels` in `reg`, or nullopt when it is not exported.
std::optional<double> exported(prometheus::Registry& reg, const std::string& name,
                               const LabelMap& labels) {
  for (const auto& f : reg.Collect()) {
    if (f.name != name) continue;
    for (const auto& m : f.metric) {
      LabelMap l;
      for (const auto& kv : m.label) l[kv.name] = kv.value;
      if (l != labels) continue;
      return f.type == prometheus::MetricType::Counter ? m.counter.value : m.gauge.value;
    }
  }
  return std::nullopt;
}

/// Exported series whose label `key` reads `value`, over every family.
std::size_t series_with(prometheus::Registry& reg, const std::string& key,
                        const std::string& value) {
  std::size_t n = 0;
  for (const auto& f : reg.Collect()) {
    for (const auto& m : f.metric) {
      for (const auto& kv : m.label) n += (kv.name == key && kv.value == value) ? 1 : 0;
    }
  }
  return n;
}

LabelMap with(LabelMap l, const std::string& k, const std::string& v) {
  l[k] = v;
  return l;
}

TEST(ChannelSeries, AppearWithTheBindingsLabelsAndTheStatusValues) {
  prometheus::Registry reg;
  metrics::SeriesExporter ex(reg);
  ChannelStatus s;
  s.high_in = 5;
  s.low_in = 2;
  s.rejected = 3;
  s.drift = 0.25;
  s.degraded = 1;
  s.noise_quartz = 1e-4;
  metrics::SeriesTable t(kChannelSeries);
  declare_series(t, s);
  EXPECT_EQ(t.size(), kChannelSeries);  // the constant the daemon sizes its tables by
  EXPECT_EQ(t.overflow(), 0U);
  // A static label `stream` (allowed in the config) loses to the series' own role label.
  const LabelMap base{{"channel", "c1"}, {"machine", "pump"}, {"stream", "static"}};
  ex.bind(t, base);
  // bind() copies the values at once, before any update().
  EXPECT_EQ(exported(reg, "vibfuse_channel_samples_in_total", with(base, "stream", "high")), 5.0);
  EXPECT_EQ(exported(reg, "vibfuse_channel_samples_in_total", with(base, "stream", "low")), 2.0);
  EXPECT_EQ(
      exported(reg, "vibfuse_channel_samples_dropped_total", with(base, "reason", "non_finite")),
      3.0);
  EXPECT_EQ(exported(reg, "vibfuse_channel_samples_dropped_total", with(base, "reason", "overlap")),
            0.0);
  EXPECT_EQ(exported(reg, "vibfuse_channel_drift_meters_per_second_squared", base), 0.25);
  EXPECT_EQ(exported(reg, "vibfuse_channel_degraded", base), 1.0);
  EXPECT_EQ(exported(reg, "vibfuse_channel_sensor_noise_density", with(base, "sensor", "quartz")),
            1e-4);
  // update() follows the atomics.
  s.high_in = 9;
  s.degraded = 0;
  ex.update();
  EXPECT_EQ(exported(reg, "vibfuse_channel_samples_in_total", with(base, "stream", "high")), 9.0);
  EXPECT_EQ(exported(reg, "vibfuse_channel_degraded", base), 0.0);
  EXPECT_EQ(ex.rejected(), 0U);
}

TEST(ChannelSeries, ASeriesNotBoundAgainDisappearsOnRebind) {
  prometheus::Registry reg;
  metrics::SeriesExporter ex(reg);
  ChannelStatus s1, s2;
  metrics::SeriesTable t1(kChannelSeries), t2(kChannelSeries);
  declare_series(t1, s1);
  declare_series(t2, s2);
  ex.bind(t1, {{"channel", "c1"}});
  ex.bind(t2, {{"channel", "c2"}});
  EXPECT_EQ(series_with(reg, "channel", "c1"), kChannelSeries);
  EXPECT_EQ(series_with(reg, "channel", "c2"), kChannelSeries);
  ex.clear();  // a reload that drops c2
  ex.bind(t1, {{"channel", "c1"}});
  ex.update();
  EXPECT_EQ(series_with(reg, "channel", "c1"), kChannelSeries);
  EXPECT_EQ(series_with(reg, "channel", "c2"), 0U);
  EXPECT_EQ(exported(reg, "vibfuse_channel_samples_fused_total", {{"channel", "c2"}}),
            std::nullopt);
}

TEST(ChannelSeries, CountersOfAnObjectBoundAgainStayMonotonic) {
  prometheus::Registry reg;
  metrics::SeriesExporter ex(reg);
  ChannelStatus s;
  metrics::SeriesTable t(kChannelSeries);
  declare_series(t, s);
  const LabelMap l{{"channel", "c1"}};
  ex.bind(t, l);
  s.fused = 7;
  ex.update();
  EXPECT_EQ(exported(reg, "vibfuse_channel_samples_fused_total", l), 7.0);
  // A reload that keeps the channel rebinds its status: the counter resumes where it was, at
  // once (no scrape after the rebind sees it lower).
  ex.clear();
  s.fused = 9;
  ex.bind(t, l);
  EXPECT_EQ(exported(reg, "vibfuse_channel_samples_fused_total", l), 9.0);
  // A source that reads lower (a getter over a rebuilt object) never takes a counter down.
  double source = 4.0;
  metrics::SeriesTable g(1);
  g.counter("vibfuse_test_events_total", "Test events.", {}, [&source] { return source; });
  ex.bind(g, {{"channel", "c1"}});
  source = 2.0;
  ex.update();
  EXPECT_EQ(exported(reg, "vibfuse_test_events_total", l), 4.0);
  source = 6.0;
  ex.update();
  EXPECT_EQ(exported(reg, "vibfuse_test_events_total", l), 6.0);
}

}  // namespace
}  // namespace vibfuse::daemon::series_test
