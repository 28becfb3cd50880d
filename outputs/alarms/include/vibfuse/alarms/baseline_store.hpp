#pragma once
// The learned baselines' file (docs/alarms.md, "Learned baselines"): versioned JSON, replaced
// atomically (write a temporary file, fsync, rename), so a crash leaves the old or the new set,
// never half of one. Reading never throws: a corrupt, foreign or future-version file is refused
// with a reason, and the caller relearns. Thread-safety: free functions without shared state.

#include <map>
#include <string>
#include <vector>

#include "vibfuse/alarms/baseline.hpp"

namespace vibfuse::alarms {

/// The format version this build writes and the newest it reads.
inline constexpr int kBaselineFileVersion = 1;

/// Everything in one file. Plain data.
struct StoredBaselines {
  std::string relearn_id;  ///< BaselineSettings::relearn_id when they were written
  std::map<std::string, std::vector<BaselineRecord>> channels;  ///< by channel name
};

/// Outcome of reading the file.
struct BaselineLoad {
  enum Status { kLoaded, kMissing, kRefused } status = kMissing;
  std::string error;  ///< kRefused: why (names the file)
  StoredBaselines data;
};

/// Reads `path`; kMissing when it does not exist, kRefused (with the reason) when it cannot be
/// used: unreadable, not JSON, not a baselines file, a newer version, malformed entries.
BaselineLoad load_baselines(const std::string& path);
/// Writes `path` atomically; false with the reason in `error`.
bool save_baselines(const std::string& path, const StoredBaselines& b, std::string& error);

}  // namespace vibfuse::alarms
