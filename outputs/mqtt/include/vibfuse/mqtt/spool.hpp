#pragma once
// The store-and-forward spool of the MQTT uplink: every message is appended to segment files in
// a directory before it is sent, and released only when the broker acknowledged it (QoS 1
// PUBACK), so a broker outage, a kill -9 or a reboot loses nothing (docs/mqtt.md, "Spool").
//
// Layout: seg-<first id, 16 hex>.spool files of records (40-byte header with a CRC-32, topic,
// payload), and `released`, the id below which everything was acknowledged or dropped (8 bytes,
// rewritten in place). A new segment starts with a checkpoint record of every topic's last
// sequence number, so numbering continues after the older segments are deleted. A torn record at
// the end of a segment (power cut mid-write) is cut off at load and counted.

#include <cstdint>
#include <deque>
#include <map>
#include <optional>
#include <string>
#include <string_view>

namespace vibfuse::mqtt {

/// When appended records reach the disk (the kernel's page cache survives kill -9 anyway).
enum class FsyncPolicy { kAlways, kInterval, kNever };
FsyncPolicy parse_fsync(const std::string& s);

/// Limits of a spool. Plain data.
struct SpoolLimits {
  std::uint64_t max_bytes = 256ULL << 20;  ///< unreleased records beyond this: oldest dropped
  double max_age_s = 7 * 86400.0;          ///< unreleased records older than this: dropped
  FsyncPolicy fsync = FsyncPolicy::kInterval;
  double fsync_interval_s = 1.0;
};

/// Counters of a spool, plain integers (read on the owner thread).
struct SpoolStats {
  std::uint64_t queued_messages = 0;  ///< unreleased
  std::uint64_t queued_bytes = 0;     ///< unreleased, record bytes on disk
  std::uint64_t appended = 0;
  std::uint64_t released = 0;       ///< acknowledged
  std::uint64_t dropped_bytes = 0;  ///< messages dropped by max_bytes
  std::uint64_t dropped_age = 0;    ///< messages dropped by max_age_s
  std::uint64_t write_errors = 0;   ///< failed appends (the message is lost, counted)
  std::uint64_t torn_records = 0;   ///< bad records cut off at load
  std::uint64_t loaded = 0;         ///< unreleased messages found at open (sent again)
};

/// One message read back from the spool. Plain data.
struct SpoolRecord {
  std::uint64_t id = 0;
  std::uint64_t seq = 0;
  std::int64_t time_ns = 0;  ///< CLOCK_REALTIME at append
  std::string topic;
  std::string payload;
};

/// A directory-backed FIFO of messages with ids 1, 2, ... in append order. Not thread-safe: one
/// owner thread (the mqtt publisher's). The constructor creates the directory, loads what a
/// previous run left and throws std::runtime_error when the directory is unusable.
class Spool {
 public:
  Spool(std::string dir, SpoolLimits limits);
  ~Spool();
  Spool(const Spool&) = delete;
  Spool& operator=(const Spool&) = delete;

  /// Appends a message with its topic's sequence number; its id, or 0 on a write error (counted).
  std::uint64_t append(std::string_view topic, std::uint64_t seq, std::string_view payload,
                       std::int64_t time_ns);
  /// Reads an unreleased message back from the disk; false if released, dropped or unreadable.
  bool read(std::uint64_t id, SpoolRecord& out);
  /// The broker acknowledged `id`. Unknown or already released ids are ignored.
  void release(std::uint64_t id);
  /// Drops the oldest unreleased messages beyond max_bytes and those older than max_age_s.
  void enforce_limits(std::int64_t now_ns);
  /// Periodic work: fsync by the interval policy, the `released` mark, old segment deletion.
  void tick(std::int64_t steady_now_ns);
  /// Flushes everything now (at stop).
  void flush();

  /// Every id below this was released or dropped (the network thread discards those it holds).
  [[nodiscard]] std::uint64_t released_below() const { return watermark_; }
  /// The first unreleased id at or after `id`, if any.
  [[nodiscard]] std::optional<std::uint64_t> next_unreleased(std::uint64_t id) const;
  /// Id the next append gets.
  [[nodiscard]] std::uint64_t next_id() const { return next_id_; }
  /// Last sequence number appended on `topic` (0: none yet), kept across restarts.
  [[nodiscard]] std::uint64_t last_seq(const std::string& topic) const;
  [[nodiscard]] const SpoolStats& stats() const { return stats_; }
  [[nodiscard]] std::uint64_t disk_bytes() const;

 private:
  struct Entry {
    std::uint64_t offset = 0;  // in its segment
    std::uint32_t bytes = 0;   // whole record
    std::int64_t time_ns = 0;
    bool released = false;
  };
  struct Segment {
    std::uint64_t first_id = 0;  // ids in it are >= this
    std::uint64_t last_id = 0;   // 0: no message yet
    std::string path;
    int fd = -1;
    std::uint64_t bytes = 0;
  };

  void load();
  void load_segment(Segment& s);
  bool open_segment();
  bool write_record(Segment& s, std::uint8_t type, std::string_view topic, std::uint64_t id,
                    std::uint64_t seq, std::string_view payload, std::int64_t time_ns);
  void drop_front(std::uint64_t& counter);
  void advance_watermark();
  void write_watermark();
  void delete_old_segments();
  void sync();
  Segment* segment_of(std::uint64_t id);

  std::string dir_;
  SpoolLimits lim_;
  std::uint64_t segment_bytes_;
  std::deque<Segment> segs_;
  std::deque<Entry> entries_;  // ids first_entry_id_ .. next_id_-1
  std::uint64_t first_entry_id_ = 1;
  std::uint64_t next_id_ = 1;
  std::uint64_t watermark_ = 1;
  std::uint64_t watermark_written_ = 0;
  std::map<std::string, std::uint64_t, std::less<>> last_seq_;
  int mark_fd_ = -1;
  bool dirty_ = false;
  std::int64_t last_sync_ns_ = 0;
  SpoolStats stats_;
};

}  // namespace vibfuse::mqtt
