#pragma once
// Topics and payloads of the MQTT uplink (docs/mqtt.md): JSON for indicators and alarm
// transitions; captures as binary chunks, a 4-byte big-endian header length, a JSON header and
// little-endian float32 samples. Pure functions: no I/O, no threads.

#include <cstdint>
#include <map>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace vibfuse::mqtt {

/// A topic level from a free name: characters outside [A-Za-z0-9._-] become '_' (MQTT forbids
/// '+' and '#' in topics, and '/' would split the level).
std::string topic_level(std::string_view name);

/// <prefix>/<site>/<gateway>/<channel>/<kind>
std::string channel_topic(const std::string& base, std::string_view channel, std::string_view kind);

/// Unit of an indicator from its name's suffix (_m_s2 -> m/s^2, _mm_s -> mm/s, _um -> um,
/// _hz -> Hz); empty when it has none.
std::string indicator_unit(std::string_view name);

/// ISO 8601 UTC with milliseconds from CLOCK_REALTIME ns.
std::string utc_iso(std::int64_t realtime_ns);

/// One channel's indicators at one time. Plain data.
struct IndicatorSnapshot {
  std::string channel;
  std::map<std::string, std::string> labels;
  std::vector<std::pair<std::string, double>> values;  ///< name, value (NaN: not computed yet)
  double machine_running = -1.0;                       ///< -1: unknown
};
std::string indicators_json(std::uint64_t seq, std::int64_t time_ns, const IndicatorSnapshot& s);

/// One alarm transition. Plain data.
struct AlarmMessage {
  std::string channel;
  std::map<std::string, std::string> labels;
  std::string alarm;
  bool sensor_health = false;
  int from = 0;  ///< 0 normal, 1 alert, 2 danger
  int to = 0;
  std::int64_t sample_index = -1;
};
std::string alarm_json(std::uint64_t seq, std::int64_t time_ns, const AlarmMessage& a);

/// A capture (the recorder's event file) to be chunked. Plain data.
struct CaptureMessage {
  std::string channel;
  std::map<std::string, std::string> labels;
  std::string file;    ///< file name on the gateway
  std::string reason;  ///< alarm, manual, threshold
  double rate_hz = 0.0;
  std::int64_t first_index = 0;
  std::int64_t first_time_ns = 0;  ///< CLOCK_REALTIME of the first sample
  std::int64_t trigger_index = 0;
  std::int64_t trigger_time_ns = 0;
  std::string capture_id;  ///< stable across chunks: <channel>-<trigger index>
};

/// Splits `samples` into payloads of at most `max_bytes`; `first_seq` is the first chunk's
/// sequence number (one per chunk). An empty capture gives one chunk with no samples.
std::vector<std::string> capture_chunks(std::uint64_t first_seq, const CaptureMessage& c,
                                        std::span<const float> samples, std::size_t max_bytes);

}  // namespace vibfuse::mqtt
