#pragma once
// The routes the HTTP server answers itself, as pure functions of a request and a read-only view
// (the metric families, the channel table, the trend history, the embedded UI), so every status
// they give is tested without sockets. Publisher-owned routes (waveforms, the WebSocket stream)
// are mounts (mount.hpp) and never reach these.

#include <prometheus/metric_family.h>

#include <boost/circular_buffer.hpp>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "vibfuse/outputs/events.hpp"
#include "vibfuse/outputs/publisher.hpp"
#include "vibfuse/web/http.hpp"

namespace vibfuse::web {

/// The indicators the trend history keeps (the UI's trend plots).
inline const std::vector<std::string>& trended_indicators() {
  static const std::vector<std::string> k = {"velocity_rms_mm_s", "kurtosis", "envelope_rms_m_s2"};
  return k;
}

/// A small history of selected indicator values per channel, sampled from the metrics registry
/// by the server's thread (trended_indicators()). Not thread-safe: the server's thread only.
class TrendStore {
 public:
  explicit TrendStore(std::size_t points = 720) : points_(points) {}
  /// Appends one sample of every (channel, indicator) found in `families`, at `time_s` (Unix s).
  void sample(const std::vector<prometheus::MetricFamily>& families, double time_s);
  /// {"channel":..,"time_s":[..],"series":{indicator:[..]}}; 404 for a channel never seen.
  [[nodiscard]] Reply reply(const std::string& channel) const;

 private:
  // The last points_ samples of a channel (the oldest overwritten): capacity set on first use.
  struct Series {
    boost::circular_buffer<double> time_s;
    std::map<std::string, boost::circular_buffer<double>> values;
  };
  std::size_t points_;
  std::map<std::string, Series> by_channel_;
};

/// An embedded UI file.
struct Asset {
  const char* path;          ///< e.g. "/ui/app.js"
  const char* content_type;  ///< e.g. "text/javascript; charset=utf-8"
  const unsigned char* data;
  std::size_t size;
};
/// The embedded UI (generated from outputs/web/ui/ by cmake/EmbedAssets.cmake).
const std::vector<Asset>& embedded_assets();

/// What the server's own routes read. Pointers stay valid for the call; nothing is written except
/// through `events` (wait-free, multi-producer).
struct RouteView {
  const std::vector<prometheus::MetricFamily>* families = nullptr;  ///< for /metrics, overview
  const std::vector<outputs::ChannelInfo>* channels = nullptr;
  const TrendStore* trends = nullptr;
  const std::vector<Asset>* assets = nullptr;
  outputs::EventBus* events = nullptr;  ///< carries acknowledgements to the monitoring publisher
  std::string token;                    ///< bearer token of writes; "" = writes disabled
};

/// True for a route that needs the metric families collected (so the server collects only then).
bool needs_families(std::string_view path);

/// Answers one request of the server's own routes (404 for anything else).
Reply route(const RouteView& v, const Request& r);

/// GET /metrics: Prometheus text format of `families`.
Reply metrics_reply(const std::vector<prometheus::MetricFamily>& families);
/// GET /, /ui/...: an embedded file; 400 for a path that climbs ("..") and 404 for an unknown one.
Reply static_reply(const std::vector<Asset>& assets, std::string_view path);
/// POST /api/v1/alarms/ack[?channel=NAME]: checks the bearer token, then puts the command on the
/// bus (202).
Reply ack_reply(const RouteView& v, const Request& r);
/// The authenticated commands that go on the bus (202): kAcknowledge (/api/v1/alarms/ack),
/// kRelearn (POST /api/v1/baselines/relearn[?channel=NAME]) and kManual (POST
/// /api/v1/capture?channel=NAME, a capture from the recorder's next sample).
Reply command_reply(const RouteView& v, const Request& r, outputs::EventKind kind);
/// GET /api/v1/overview: every channel with its labels, indicators, alarm states, degraded and
/// sensor-health state and shaft speed, from the metric families.
Reply overview_reply(const std::vector<prometheus::MetricFamily>& families,
                     const std::vector<outputs::ChannelInfo>& channels);

/// Constant-time comparison of a presented token with the configured one.
bool token_matches(std::string_view presented, std::string_view expected);

}  // namespace vibfuse::web
