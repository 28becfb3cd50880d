#pragma once
// The JSON sidecar beside every event capture (docs/recorder.md, "Sidecar"): what the WAV file
// cannot say (unit, first sample index and time, labels, the trigger, the operating state, the
// speed and the indicator values at the trigger). Written atomically (tmp + rename) when the
// capture is complete, through the recorder's file operations (FileOps, wav.hpp) like its WAV
// files. Thread-safety: plain data and free functions.

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "vibfuse/outputs/events.hpp"
#include "vibfuse/recorder/wav.hpp"

namespace vibfuse::recorder {

/// Facts the monitoring publisher sent for a channel (EventKind::kCaptureInfo). Plain data.
struct CaptureFacts {
  std::int64_t index = -1;  ///< sample index they hold at (-1: none received)
  std::string state;        ///< operating state ("" = none sent)
  double speed_hz = 0.0;
  bool has_speed = false;
  std::vector<std::pair<std::string, double>> indicators;
  /// Takes one kCaptureInfo event; facts of a newer index replace the older ones.
  void apply(const outputs::Event& e);
};

/// Everything the sidecar holds. Plain data.
struct SidecarData {
  std::string channel;
  std::map<std::string, std::string> labels;
  double sample_rate_hz = 0.0;
  std::int64_t first_index = 0;
  std::int64_t first_time_ns = 0;  ///< CLOCK_REALTIME ns of the first sample
  std::uint64_t samples = 0;
  std::string trigger;  ///< reason_name()
  std::int64_t trigger_index = 0;
  std::int64_t trigger_time_ns = 0;  ///< CLOCK_REALTIME ns
  double pre_s = 0.0;
  double post_s = 0.0;
  std::string wav;  ///< file name of the capture
  CaptureFacts facts;
};

/// The sidecar's path for a capture: the WAV path with ".json" instead of ".wav".
std::string sidecar_path(const std::string& wav_path);
/// The sidecar document (format "vibfuse-capture", version 1).
std::string sidecar_json(const SidecarData& d);
/// Writes it beside the WAV through `ops` (a temporary file, then rename). False with the reason
/// in `error` and errno that of the failed call; the temporary file is then removed, so no
/// partial sidecar is left (a full disk).
bool write_sidecar(const std::string& wav_path, const SidecarData& d, std::string& error,
                   FileOps& ops = posix_file_ops());

}  // namespace vibfuse::recorder
