// The spool (spool.hpp). A little over 400 lines: load, append, read, release and the limits all
// work on the one index and segment list, and read best together.
#include "vibfuse/mqtt/spool.hpp"

#include <fcntl.h>
#include <spdlog/spdlog.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <boost/crc.hpp>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <vector>

namespace vibfuse::mqtt {
namespace fs = std::filesystem;

namespace {

constexpr std::uint32_t kMagic = 0x50534656;  // "VFSP" little-endian
constexpr std::size_t kHeader = 40;
constexpr std::uint8_t kMessage = 1;
constexpr std::uint8_t kCheckpoint = 2;
constexpr std::uint32_t kMaxRecord = 1U << 30;

// Record header, little-endian on disk (x86-64, arm64; the spool never leaves its gateway).
struct Header {
  std::uint32_t magic;
  std::uint32_t bytes;  // whole record
  std::uint32_t crc;    // CRC-32 of everything after this field
  std::uint8_t type;
  std::uint8_t pad;
  std::uint16_t topic_len;
  std::uint64_t id;
  std::uint64_t seq;
  std::int64_t time_ns;
};
static_assert(sizeof(Header) == kHeader);

std::uint32_t crc_of(const char* p, std::size_t n) {
  boost::crc_32_type c;
  c.process_bytes(p, n);
  return c.checksum();
}

bool pread_all(int fd, char* p, std::size_t n, std::uint64_t off) {
  while (n > 0) {
    const ssize_t r = ::pread(fd, p, n, static_cast<off_t>(off));
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) return false;
    p += r;
    n -= static_cast<std::size_t>(r);
    off += static_cast<std::uint64_t>(r);
  }
  return true;
}

std::string seg_name(std::uint64_t first_id) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "seg-%016llx.spool", static_cast<unsigned long long>(first_id));
  return buf;
}

}  // namespace

FsyncPolicy parse_fsync(const std::string& s) {
  if (s == "always") return FsyncPolicy::kAlways;
  if (s == "never") return FsyncPolicy::kNever;
  return FsyncPolicy::kInterval;
}

Spool::Spool(std::string dir, SpoolLimits limits)
    : dir_(std::move(dir)),
      lim_(limits),
      segment_bytes_(std::clamp<std::uint64_t>(limits.max_bytes / 16, 64 << 10, 16 << 20)) {
  std::error_code ec;
  fs::create_directories(dir_, ec);
  if (ec) throw std::runtime_error("mqtt spool: cannot create " + dir_ + ": " + ec.message());
  const std::string mark = (fs::path(dir_) / "released").string();
  mark_fd_ = ::open(mark.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0600);
  if (mark_fd_ < 0) {
    throw std::runtime_error("mqtt spool: cannot open " + mark + ": " + std::strerror(errno));
  }
  // One writer per spool: a second publisher (or daemon) on the same directory would interleave
  // records. The lock goes with the descriptor, also on kill -9.
  if (::flock(mark_fd_, LOCK_EX | LOCK_NB) != 0) {
    ::close(mark_fd_);
    mark_fd_ = -1;
    throw std::runtime_error("mqtt spool: " + dir_ + " is in use by another mqtt publisher");
  }
  load();
  if (!open_segment()) throw std::runtime_error("mqtt spool: cannot create a segment in " + dir_);
}

Spool::~Spool() {
  flush();
  for (auto& s : segs_) {
    if (s.fd >= 0) ::close(s.fd);
  }
  if (mark_fd_ >= 0) ::close(mark_fd_);
}

void Spool::load() {
  std::uint64_t mark = 0;
  if (!pread_all(mark_fd_, reinterpret_cast<char*>(&mark), sizeof mark, 0)) mark = 0;
  // Everything below the mark was acknowledged (or dropped) before the restart: not indexed.
  next_id_ = first_entry_id_ = watermark_ = std::max<std::uint64_t>(1, mark);
  watermark_written_ = mark;
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(dir_)) {
    const auto n = e.path().filename().string();
    if (n.starts_with("seg-") && n.ends_with(".spool")) files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());  // fixed-width hex: name order is id order
  for (const auto& f : files) {
    Segment s;
    s.path = f.string();
    s.first_id = std::strtoull(f.filename().string().c_str() + 4, nullptr, 16);
    s.fd = ::open(s.path.c_str(), O_RDWR | O_APPEND | O_CLOEXEC);
    if (s.fd < 0) {
      spdlog::error("mqtt spool: cannot open {}: {}; left in place", s.path, std::strerror(errno));
      continue;
    }
    segs_.push_back(std::move(s));
    load_segment(segs_.back());
  }
  stats_.loaded = stats_.queued_messages;
  advance_watermark();
  delete_old_segments();
  if (stats_.loaded > 0) {
    spdlog::info("mqtt spool: {} unacknowledged messages ({} bytes) from the previous run in {}",
                 stats_.loaded, stats_.queued_bytes, dir_);
  }
}

void Spool::load_segment(Segment& s) {
  std::uint64_t off = 0;
  struct stat st {};
  const std::uint64_t size = ::fstat(s.fd, &st) == 0 ? static_cast<std::uint64_t>(st.st_size) : 0;
  std::vector<char> buf;
  while (off < size) {
    Header h{};
    bool ok = off + kHeader <= size && pread_all(s.fd, reinterpret_cast<char*>(&h), kHeader, off);
    ok = ok && h.magic == kMagic && h.bytes >= kHeader && h.bytes <= kMaxRecord &&
         off + h.bytes <= size && h.topic_len <= h.bytes - kHeader;
    if (ok) {
      buf.resize(h.bytes);
      ok = pread_all(s.fd, buf.data(), h.bytes, off) &&
           crc_of(buf.data() + 12, h.bytes - 12) == h.crc;
    }
    if (!ok) {
      ++stats_.torn_records;
      spdlog::warn("mqtt spool: {}: bad record at byte {} of {}; cut off there", s.path, off, size);
      if (::ftruncate(s.fd, static_cast<off_t>(off)) != 0) ++stats_.write_errors;
      break;
    }
    const std::string_view topic(buf.data() + kHeader, h.topic_len);
    if (h.type == kCheckpoint) {
      const std::string_view body(buf.data() + kHeader + h.topic_len,
                                  h.bytes - kHeader - h.topic_len);
      std::size_t p = 0;
      while (p < body.size()) {
        const auto nl = body.find('\n', p);
        const auto line = body.substr(p, nl == std::string_view::npos ? body.size() - p : nl - p);
        const auto tab = line.find('\t');
        if (tab != std::string_view::npos) {
          auto& v = last_seq_[std::string(line.substr(0, tab))];
          v = std::max<std::uint64_t>(
              v, std::strtoull(std::string(line.substr(tab + 1)).c_str(), nullptr, 10));
        }
        if (nl == std::string_view::npos) break;
        p = nl + 1;
      }
    } else if (h.type == kMessage && h.id < next_id_) {
      s.last_id = std::max(s.last_id, h.id);  // acknowledged before the restart
      auto& v = last_seq_[std::string(topic)];
      v = std::max(v, h.seq);
    } else if (h.type == kMessage) {
      // Ids are contiguous; a hole (a segment lost) is filled with released entries.
      while (next_id_ < h.id) {
        entries_.push_back(Entry{0, 0, 0, true});
        ++next_id_;
      }
      entries_.push_back(Entry{off, h.bytes, h.time_ns, false});
      ++next_id_;
      s.last_id = h.id;
      ++stats_.queued_messages;
      stats_.queued_bytes += h.bytes;
      auto& v = last_seq_[std::string(topic)];
      v = std::max(v, h.seq);
    }
    off += h.bytes;
  }
  s.bytes = off;
}

bool Spool::open_segment() {
  Segment s;
  s.first_id = next_id_;
  s.path = (fs::path(dir_) / seg_name(next_id_)).string();
  // A previous run may have made this very segment (no message appended since): reuse it.
  if (!segs_.empty() && segs_.back().path == s.path) return true;
  if (!segs_.empty() && lim_.fsync != FsyncPolicy::kNever) sync();  // the old one's tail
  s.fd = ::open(s.path.c_str(), O_RDWR | O_APPEND | O_CREAT | O_CLOEXEC, 0600);
  if (s.fd < 0) {
    spdlog::error("mqtt spool: cannot create {}: {}", s.path, std::strerror(errno));
    return false;
  }
  std::string cp;
  for (const auto& [t, q] : last_seq_) cp += t + "\t" + std::to_string(q) + "\n";
  segs_.push_back(std::move(s));
  if (!write_record(segs_.back(), kCheckpoint, "", 0, 0, cp, 0)) return false;
  // The new file's directory entry must survive a power cut too.
  if (lim_.fsync != FsyncPolicy::kNever) {
    const int d = ::open(dir_.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (d >= 0) {
      ::fsync(d);
      ::close(d);
    }
  }
  return true;
}

bool Spool::write_record(Segment& s, std::uint8_t type, std::string_view topic, std::uint64_t id,
                         std::uint64_t seq, std::string_view payload, std::int64_t time_ns) {
  const std::size_t total = kHeader + topic.size() + payload.size();
  if (total > kMaxRecord || topic.size() > 0xFFFF) return false;
  std::string buf(total, '\0');
  Header h{kMagic, static_cast<std::uint32_t>(total),        0,  type,
           0,      static_cast<std::uint16_t>(topic.size()), id, seq,
           time_ns};
  std::memcpy(buf.data(), &h, kHeader);
  std::memcpy(buf.data() + kHeader, topic.data(), topic.size());
  std::memcpy(buf.data() + kHeader + topic.size(), payload.data(), payload.size());
  h.crc = crc_of(buf.data() + 12, total - 12);
  std::memcpy(buf.data() + 8, &h.crc, 4);
  std::size_t done = 0;
  while (done < total) {
    const ssize_t w = ::write(s.fd, buf.data() + done, total - done);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) {
      // Cut a partial record so the segment stays parseable; the message is lost (counted).
      if (::ftruncate(s.fd, static_cast<off_t>(s.bytes)) != 0) ++stats_.write_errors;
      ++stats_.write_errors;
      spdlog::error("mqtt spool: write to {} failed: {}", s.path, std::strerror(errno));
      return false;
    }
    done += static_cast<std::size_t>(w);
  }
  s.bytes += total;
  dirty_ = true;
  if (lim_.fsync == FsyncPolicy::kAlways) sync();
  return true;
}

std::uint64_t Spool::append(std::string_view topic, std::uint64_t seq, std::string_view payload,
                            std::int64_t time_ns) {
  if (segs_.empty() || segs_.back().bytes >= segment_bytes_) {
    if (!open_segment()) {
      ++stats_.write_errors;
      return 0;
    }
  }
  auto& s = segs_.back();
  const std::uint64_t off = s.bytes;
  const std::uint64_t id = next_id_;
  if (!write_record(s, kMessage, topic, id, seq, payload, time_ns)) return 0;
  entries_.push_back(Entry{off, static_cast<std::uint32_t>(s.bytes - off), time_ns, false});
  ++next_id_;
  s.last_id = id;
  ++stats_.appended;
  ++stats_.queued_messages;
  stats_.queued_bytes += entries_.back().bytes;
  auto& v = last_seq_[std::string(topic)];
  v = std::max(v, seq);
  return id;
}

Spool::Segment* Spool::segment_of(std::uint64_t id) {
  auto it = std::upper_bound(segs_.begin(), segs_.end(), id,
                             [](std::uint64_t v, const Segment& s) { return v < s.first_id; });
  if (it == segs_.begin()) return nullptr;
  return &*std::prev(it);
}

bool Spool::read(std::uint64_t id, SpoolRecord& out) {
  if (id < first_entry_id_ || id >= next_id_) return false;
  const Entry& e = entries_[id - first_entry_id_];
  if (e.released) return false;
  Segment* s = segment_of(id);
  if (s == nullptr) return false;
  std::string buf(e.bytes, '\0');
  if (!pread_all(s->fd, buf.data(), e.bytes, e.offset)) return false;
  Header h{};
  std::memcpy(&h, buf.data(), kHeader);
  if (h.magic != kMagic || h.id != id || h.topic_len > e.bytes - kHeader) return false;
  out.id = id;
  out.seq = h.seq;
  out.time_ns = h.time_ns;
  out.topic.assign(buf.data() + kHeader, h.topic_len);
  out.payload.assign(buf.data() + kHeader + h.topic_len, e.bytes - kHeader - h.topic_len);
  return true;
}

void Spool::release(std::uint64_t id) {
  if (id < first_entry_id_ || id >= next_id_) return;
  Entry& e = entries_[id - first_entry_id_];
  if (e.released) return;
  e.released = true;
  ++stats_.released;
  --stats_.queued_messages;
  stats_.queued_bytes -= e.bytes;
  advance_watermark();
}

void Spool::drop_front(std::uint64_t& counter) {
  for (std::uint64_t id = watermark_; id < next_id_; ++id) {
    Entry& e = entries_[id - first_entry_id_];
    if (e.released) continue;
    e.released = true;
    ++counter;
    --stats_.queued_messages;
    stats_.queued_bytes -= e.bytes;
    break;
  }
  advance_watermark();
}

void Spool::enforce_limits(std::int64_t now_ns) {
  while (stats_.queued_bytes > lim_.max_bytes && stats_.queued_messages > 0) {
    drop_front(stats_.dropped_bytes);
  }
  const auto oldest_ok = now_ns - static_cast<std::int64_t>(lim_.max_age_s * 1e9);
  while (stats_.queued_messages > 0 && watermark_ < next_id_ &&
         entries_[watermark_ - first_entry_id_].time_ns < oldest_ok) {
    drop_front(stats_.dropped_age);
  }
}

void Spool::advance_watermark() {
  while (watermark_ < next_id_ && entries_[watermark_ - first_entry_id_].released) ++watermark_;
  // Forget the index of released ids at the front (keeps memory to the unreleased span).
  while (first_entry_id_ < watermark_ && !entries_.empty()) {
    entries_.pop_front();
    ++first_entry_id_;
  }
}

std::optional<std::uint64_t> Spool::next_unreleased(std::uint64_t id) const {
  for (std::uint64_t i = std::max(id, first_entry_id_); i < next_id_; ++i) {
    if (!entries_[i - first_entry_id_].released) return i;
  }
  return std::nullopt;
}

std::uint64_t Spool::last_seq(const std::string& topic) const {
  const auto it = last_seq_.find(topic);
  return it == last_seq_.end() ? 0 : it->second;
}

std::uint64_t Spool::disk_bytes() const {
  std::uint64_t n = 0;
  for (const auto& s : segs_) n += s.bytes;
  return n;
}

void Spool::write_watermark() {
  if (watermark_written_ == watermark_) return;
  const std::uint64_t v = watermark_;
  if (::pwrite(mark_fd_, &v, sizeof v, 0) != static_cast<ssize_t>(sizeof v)) {
    ++stats_.write_errors;
    return;
  }
  watermark_written_ = v;
  dirty_ = true;
}

void Spool::delete_old_segments() {
  while (segs_.size() > 1 && segs_.front().last_id < watermark_ &&
         segs_[1].first_id <= watermark_) {
    ::close(segs_.front().fd);
    std::error_code ec;
    fs::remove(segs_.front().path, ec);
    if (ec) ++stats_.write_errors;
    segs_.pop_front();
  }
}

void Spool::sync() {
  if (!dirty_) return;
  if (!segs_.empty() && ::fdatasync(segs_.back().fd) != 0) ++stats_.write_errors;
  if (::fdatasync(mark_fd_) != 0) ++stats_.write_errors;
  dirty_ = false;
}

void Spool::tick(std::int64_t steady_now_ns) {
  write_watermark();
  delete_old_segments();
  if (lim_.fsync == FsyncPolicy::kInterval &&
      steady_now_ns - last_sync_ns_ >= static_cast<std::int64_t>(lim_.fsync_interval_s * 1e9)) {
    last_sync_ns_ = steady_now_ns;
    sync();
  } else if (lim_.fsync == FsyncPolicy::kAlways) {
    sync();
  }
}

void Spool::flush() {
  write_watermark();
  if (lim_.fsync != FsyncPolicy::kNever) sync();
}

}  // namespace vibfuse::mqtt
