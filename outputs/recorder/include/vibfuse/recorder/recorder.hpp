#pragma once
// The "recorder" publisher: per-channel rotating float32 WAV recordings with size-based
// retention, and event captures (pre-trigger ring + post-trigger samples) started by trigger()
// or by a threshold on |a|. docs/recorder.md describes files, settings and crash recovery.

#include <cstdint>
#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "vibfuse/config/schema.hpp"
#include "vibfuse/outputs/publisher.hpp"
#include "vibfuse/recorder/sidecar.hpp"
#include "vibfuse/recorder/trigger.hpp"
#include "vibfuse/recorder/wav.hpp"
#include "vibfuse/web/http.hpp"

namespace prometheus {
class Registry;
}

namespace vibfuse::recorder {

/// Settings of the recorder publisher. Plain data.
struct RecorderSettings {
  std::string dir = "/var/lib/vibfuse/recordings";
  std::vector<std::string> channels;  ///< empty = every channel
  bool continuous = true;
  double rotate_period_s = 3600.0;
  std::uint64_t rotate_bytes = 64ULL << 20;
  std::uint64_t retention_bytes = 1ULL << 30;
  double header_update_period_s = 1.0;
  double event_pre_s = 5.0;
  double event_post_s = 5.0;
  std::uint64_t event_retention_bytes = 256ULL << 20;
  double trigger_abs_threshold_m_s2 = 0.0;  ///< 0 disables the threshold trigger
  /// Vibration alarm rises that start a capture: "alert" (into alert or danger), "danger" (into
  /// danger only) or "off".
  std::string event_on_alarm = "alert";
  bool event_on_sensor_health = false;  ///< sensor-health alarm rises also start a capture
  /// How late an alarm event may reach the recorder (the two publishers drain their own rings)
  /// and still get its whole pre-trigger window: the ring holds event_pre_s + this, s.
  double event_max_delay_s = 1.0;
  /// After a failed write (disk full, quota, I/O error) recording pauses for retry_min_s, doubling
  /// on each failed retry up to retry_max_s, s.
  double retry_min_s = 1.0;
  double retry_max_s = 60.0;
  static const config::Schema<RecorderSettings>& schema();
};

/// Counters of one Recorder, plain integers: read them on the recorder's thread (tests) or via
/// the Prometheus families it registers.
struct RecorderStats {
  std::uint64_t samples_written = 0;
  std::uint64_t files_opened = 0;
  std::uint64_t files_deleted = 0;
  std::uint64_t files_repaired = 0;
  std::uint64_t files_invalid = 0;
  std::uint64_t events_started = 0;
  std::uint64_t events_written = 0;
  std::uint64_t triggers_accepted = 0;  ///< trigger events that will start (or started) a capture
  std::uint64_t triggers_absorbed = 0;  ///< arrived while a capture of that channel was running
  std::uint64_t triggers_ignored = 0;   ///< not configured to trigger, or unknown channel
  std::uint64_t triggers_lost = 0;      ///< overwritten on the event bus before they were read
  std::uint64_t triggers_failed = 0;    ///< the capture could not be written (disk errors)
  std::uint64_t write_errors = 0;
  std::uint64_t no_space_errors = 0;  ///< of write_errors: ENOSPC or EDQUOT
  std::uint64_t recoveries = 0;       ///< degraded -> writing again
  std::uint64_t samples_lost = 0;
  std::uint64_t sidecars_written = 0;
  /// Captures dropped because the shared history no longer held their pre-trigger samples.
  std::uint64_t history_lost = 0;
};

/// The recording engine, driven block by block and by events. Not thread-safe: one thread calls
/// everything (other threads reach it through the event bus, see trigger.hpp).
class Recorder {
 public:
  /// Creates the directories, repairs WAV files left by a crash and loads them for retention.
  /// `ops` (tests: a small disk) replaces the system calls of the WAV writers. `shared`: the
  /// daemon's sample history (written ahead of the blocks given to consume()), which the
  /// pre-trigger samples are then read from; null: the recorder keeps its own.
  Recorder(RecorderSettings s, std::vector<outputs::ChannelInfo> channels,
           prometheus::Registry* registry, FileOps* ops = nullptr,
           const outputs::SampleHistory* shared = nullptr);
  ~Recorder();
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  void consume(const outputs::FusedBlock& b);
  /// Samples of history the recorder looks back on `channel` (event_pre_s + event_max_delay_s;
  /// 0 for a channel it does not record).
  static std::size_t history_samples(const RecorderSettings& s, const outputs::ChannelInfo& ci);
  /// An event from the bus: an alarm rise (filtered by the settings) or a manual trigger asks for
  /// a capture of its channel around its sample index (-1: from the next sample on).
  void on_event(const outputs::Event& e);
  /// Bus events this recorder's reader lost (the publisher loop reports them here, counted).
  void add_lost_triggers(std::uint64_t n);
  /// Periodic work: header refresh every header_update_period_s, retention. Call often.
  void tick();
  /// Finishes every open file and capture.
  void close();
  /// Announces every finished event capture on `bus` (EventKind::kCaptureWritten), for the MQTT
  /// uplink; null (the default) announces nothing.
  void announce_captures_on(outputs::EventBus* bus) { events_ = bus; }
  [[nodiscard]] const RecorderStats& stats() const { return stats_; }
  /// True while writes fail and recording waits for its next retry.
  [[nodiscard]] bool degraded() const { return degraded_; }

 private:
  struct Channel;
  struct Metrics;
  void open_recording(Channel& c, const outputs::FusedBlock& b);
  void close_recording(Channel& c);
  /// The block's part in the continuous recording (rotation, a gap or the degraded state end
  /// the file).
  void record_block(Channel& c, const outputs::FusedBlock& b, bool gap);
  /// The block's part in event capture: a running capture continues, a pending trigger or the
  /// threshold starts one, the rest feeds the pre-trigger look-back.
  void capture_block(Channel& c, const outputs::FusedBlock& b, bool gap);
  /// Opens the capture and writes its pre-trigger part; false when the file cannot be created.
  bool start_event(Channel& c, std::int64_t trigger_index, std::int64_t position,
                   std::int64_t trigger_time_ns, TriggerReason why);
  void finish_event(Channel& c);
  void announce_capture(const Channel& c, const std::string& path);
  void enforce_retention();
  void scan_existing();
  /// A failed file operation: counted by reason; `degrade` pauses every channel's writes (they
  /// share the disk) until the backoff has passed.
  void count_error(int err, bool degrade);
  /// A successful data write: leaves the degraded state.
  void write_ok();
  /// Writes may be tried now (not degraded, or the backoff has passed).
  bool may_write() const;

  RecorderSettings s_;
  std::vector<outputs::ChannelInfo> info_;
  std::vector<std::unique_ptr<Channel>> ch_;
  std::unique_ptr<Metrics> m_;
  std::shared_ptr<prometheus::Registry> own_registry_;
  RecorderStats stats_;
  struct Closed {
    std::string path;
    std::uint64_t bytes;
  };
  std::deque<Closed> closed_recordings_;  ///< oldest first
  std::deque<Closed> closed_events_;      ///< oldest first
  // Bytes on disk, kept up to date at every write so retention can act per block.
  std::uint64_t closed_rec_bytes_ = 0;
  std::uint64_t closed_ev_bytes_ = 0;
  std::uint64_t open_rec_bytes_ = 0;
  std::uint64_t open_ev_bytes_ = 0;
  // The degraded state after a write error (steady clock, ns).
  bool degraded_ = false;
  std::int64_t retry_at_ns_ = 0;
  std::int64_t degraded_since_ns_ = 0;
  double backoff_s_ = 0.0;
  std::uint64_t lost_at_degrade_ = 0;
  FileOps* ops_ = nullptr;
  outputs::EventBus* events_ = nullptr;
  std::unique_ptr<outputs::SampleHistory> own_history_;  // written here; null with a shared one
  const outputs::SampleHistory* history_ = nullptr;      // own_history_ or the shared one
  std::int64_t realtime_offset_ns_ = 0;
  std::int64_t last_header_update_ns_ = 0;
};

/// The recorder publisher. Thread-safety: run() on the host's thread.
class RecorderPublisher final : public outputs::Publisher {
 public:
  explicit RecorderPublisher(RecorderSettings s) : settings_(std::move(s)) {}
  void run(outputs::PublisherContext& ctx) override;

 private:
  RecorderSettings settings_;
};

/// The descriptor the daemon registers (type "recorder").
outputs::PublisherDescriptor recorder_publisher_descriptor();

/// The recorder's routes on the daemon's HTTP server (PublisherDescriptor::http_prefixes).
const std::vector<std::string>& capture_prefixes();

/// GET /api/v1/captures: the event captures in `events_dir` (name, bytes, modified_s, url),
/// newest first. GET /api/v1/captures/NAME: that WAV file as an attachment; only names of the
/// listing are served (404 otherwise), so no path can reach outside the directory.
web::Reply captures_reply(const std::string& events_dir, const web::Request& r);

}  // namespace vibfuse::recorder
