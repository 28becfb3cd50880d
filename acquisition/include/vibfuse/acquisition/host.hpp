#pragma once
// SourceHost: owns one source plugin's thread. It builds the plugin from its descriptor and
// settings, hands it StreamWriters for its streams, runs it, and restarts it with backoff when it
// throws or returns early (see supervise.hpp). The daemon creates one host per configured source.

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "vibfuse/acquisition/block.hpp"
#include "vibfuse/acquisition/source.hpp"
#include "vibfuse/acquisition/supervise.hpp"
#include "vibfuse/config/schema.hpp"

namespace vibfuse::acquisition {

/// One stream a source feeds: its id in the daemon's stream table, its binding, and its queue
/// (owned by the daemon; must outlive the host). Plain data.
struct StreamSetup {
  std::uint32_t stream_id = 0;
  StreamBinding binding;
  StreamQueue* queue = nullptr;
};

/// Everything a SourceHost needs. `streams` must contain every name the plugin's stream_names()
/// returns (extra entries are unused); the descriptor must outlive the host. Plain data.
struct SourceSpec {
  std::string name;  ///< source name from the config (logs, metrics)
  const SourceDescriptor* descriptor = nullptr;
  config::RawNode settings;  ///< the plugin's `settings:` map
  std::vector<StreamSetup> streams;
  Backoff backoff;
  std::chrono::milliseconds stop_timeout{2000};  ///< how long stop() waits for the thread
};

/// Runs one source plugin on its own std::jthread with restart and backoff. Thread-safety:
/// start()/stop()/destructor from one controlling thread; counters(), metrics(), restarts(),
/// running() and writer statistics from any thread.
class SourceHost {
 public:
  explicit SourceHost(SourceSpec spec);
  SourceHost(const SourceHost&) = delete;
  SourceHost& operator=(const SourceHost&) = delete;
  ~SourceHost();  ///< stops and joins

  /// Starts the plugin thread (no-op when already started).
  void start();
  /// Requests stop and waits up to spec.stop_timeout for the thread to end. Returns true when it
  /// ended (and was joined); false when the plugin ignores its stop token (logged; the destructor
  /// joins it later).
  bool stop();

  [[nodiscard]] const std::string& name() const { return spec_.name; }
  [[nodiscard]] const SourceCounters& counters() const { return counters_; }
  /// The labelled series the plugin declared (kept across plugin restarts; read from any thread).
  [[nodiscard]] const SourceMetrics& metrics() const { return metrics_; }
  [[nodiscard]] const SupervisorCounters& supervisor() const { return supervisor_; }
  [[nodiscard]] std::uint64_t restarts() const { return supervisor_.restarts.load(); }
  /// True while a plugin instance is inside run().
  [[nodiscard]] bool running() const { return supervisor_.running.load() != 0; }
  /// The writers, one per spec stream in spec order (read their counters from any thread).
  [[nodiscard]] const std::vector<std::unique_ptr<StreamWriter>>& writers() const {
    return writers_;
  }

 private:
  void thread_main(std::stop_token stop);
  bool attempt(std::stop_token stop);

  SourceSpec spec_;
  std::vector<std::unique_ptr<StreamWriter>> writers_;
  SourceCounters counters_;
  SourceMetrics metrics_;
  SupervisorCounters supervisor_;
  std::atomic<bool> exited_{false};
  std::jthread thread_;
};

/// Series a source host declares besides its plugin's (docs/metrics.md, "Sources"): restarts,
/// errors, malformed input and the connected flag; the exporter binding adds the label `source`.
/// `h` must outlive the table's binding.
inline constexpr std::size_t kSourceHostSeries = 4;
void declare_series(metrics::SeriesTable& t, const SourceHost& h);

/// Config-check entry point: validates `settings` against the plugin type (every error goes to
/// ctx.diag) and returns the stream names the instance would produce, or nullopt on error.
/// Builds (and destroys) an instance, which opens no device: plugins connect in run().
std::optional<std::vector<std::string>> validate_source(const SourceDescriptor& descriptor,
                                                        const config::RawNode& settings,
                                                        const config::Context& ctx);

}  // namespace vibfuse::acquisition
