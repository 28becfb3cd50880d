#pragma once
// The tacho series of the daemon's /metrics (docs/orders.md): per channel the tacho speed
// (`vibfuse_shaft_speed_hz{source="tacho"}`, never NaN) and state, per pulse stream the pulse
// counters, declared over a TachoStatus in metrics::SeriesTables (docs/metrics.md, "How a
// component declares its series") that the MetricsBridge binds. Kept here so the tacho code stays
// in one place.

#include <memory>

#include "vibfuse/daemon/tacho_link.hpp"
#include "vibfuse/metrics/series.hpp"

namespace vibfuse::daemon {

/// Help of `vibfuse_shaft_speed_hz`, a family the monitoring publisher adds its own series to
/// (alarms publisher.cpp): the MetricsBridge registers it first with this help, as before the
/// series were declared, so the help does not depend on which side registers first.
inline constexpr const char* kShaftSpeedHelp =
    "Shaft speed: source=tacho from the channel's pulse stream (0 unless its tacho state is ok); "
    "see docs/orders.md";

/// Series of a channel on a tacho: speed and state (the binding adds the channel's labels). The
/// getters hold `st`.
inline constexpr std::size_t kTachoChannelSeries = 4;
void declare_channel_series(metrics::SeriesTable& t, const std::shared_ptr<TachoStatus>& st);

/// Series of a tacho's pulse stream, once per stream however many channels share it (the binding
/// adds `stream`). `st` must outlive the table's binding.
inline constexpr std::size_t kTachoStreamSeries = 9;
void declare_stream_series(metrics::SeriesTable& t, const TachoStatus& st);

}  // namespace vibfuse::daemon
