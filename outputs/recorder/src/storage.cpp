// The recorder's bookkeeping of its disk: files found at start (repaired, counted for
// retention), retention at every write, and the degraded state after failed writes with its
// backoff (docs/recorder.md, "A full disk").
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>

#include "recorder_internal.hpp"

namespace vibfuse::recorder {
namespace fs = std::filesystem;

/// The `reason` label of a failed file operation.
const char* error_reason(int err) {
  switch (err) {
    case ENOSPC:
      return "no_space";
    case EDQUOT:
      return "quota";
    case EIO:
      return "io";
    case EFBIG:
      return "file_too_large";
    case EACCES:
    case EPERM:
    case EROFS:
      return "permission";
    default:
      return "other";
  }
}

void Recorder::scan_existing() {
  for (const bool events : {false, true}) {
    const fs::path dir = events ? fs::path(s_.dir) / "events" : fs::path(s_.dir);
    std::vector<std::pair<fs::file_time_type, Closed>> found;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(dir, ec)) {
      if (!e.is_regular_file() || e.path().extension() != ".wav") continue;
      std::string err;
      const auto r = repair_wav(e.path().string(), err);
      if (r == RepairResult::kInvalid) {
        ++stats_.files_invalid;
        m_->invalid->Increment();
        spdlog::warn("recorder: {}: {}; left alone, not counted for retention", e.path().string(),
                     err);
        continue;
      }
      if (r == RepairResult::kRepaired) {
        ++stats_.files_repaired;
        m_->repaired->Increment();
        spdlog::warn("recorder: repaired header of {} (left by a crash)", e.path().string());
      }
      std::error_code ec2;
      auto size = fs::file_size(e.path(), ec2);
      if (events) {
        std::error_code none;  // a capture's sidecar counts with it
        const auto side = fs::file_size(sidecar_path(e.path().string()), none);
        if (!none) size += side;
      }
      found.push_back({fs::last_write_time(e.path(), ec2), Closed{e.path().string(), size}});
    }
    std::sort(found.begin(), found.end(), [](const auto& a, const auto& b) {
      return a.first != b.first ? a.first < b.first : a.second.path < b.second.path;
    });
    for (auto& f : found) {
      (events ? closed_events_ : closed_recordings_).push_back(f.second);
      (events ? closed_ev_bytes_ : closed_rec_bytes_) += f.second.bytes;
    }
  }
}

void Recorder::count_error(int err, bool degrade) {
  ++stats_.write_errors;
  if (err == ENOSPC || err == EDQUOT) ++stats_.no_space_errors;
  m_->errors.at(error_reason(err))->Increment();
  if (!degrade) return;
  const auto now = clock_ns(CLOCK_MONOTONIC);
  if (!degraded_) {
    degraded_ = true;
    degraded_since_ns_ = now;
    lost_at_degrade_ = stats_.samples_lost;
    backoff_s_ = s_.retry_min_s;
    m_->degraded->Set(1.0);
    spdlog::error("recorder: writes to {} fail ({}); recording paused, retrying in {} s", s_.dir,
                  std::strerror(err), backoff_s_);
  } else {
    backoff_s_ = std::min(backoff_s_ * 2.0, s_.retry_max_s);
    spdlog::warn("recorder: retry failed ({}); next in {} s", std::strerror(err), backoff_s_);
  }
  retry_at_ns_ = now + static_cast<std::int64_t>(backoff_s_ * 1e9);
}

void Recorder::write_ok() {
  if (!degraded_) return;
  degraded_ = false;
  ++stats_.recoveries;
  m_->degraded->Set(0.0);
  spdlog::info("recorder: writing again after {:.1f} s; {} samples were not recorded meanwhile",
               static_cast<double>(clock_ns(CLOCK_MONOTONIC) - degraded_since_ns_) * 1e-9,
               stats_.samples_lost - lost_at_degrade_);
}

bool Recorder::may_write() const {
  return !degraded_ || clock_ns(CLOCK_MONOTONIC) >= retry_at_ns_;
}

void Recorder::enforce_retention() {
  auto trim = [this](std::deque<Closed>& files, std::uint64_t& closed, std::uint64_t open_bytes,
                     std::uint64_t limit) {
    while (!files.empty() && closed + open_bytes > limit) {
      std::error_code ec;
      fs::remove(files.front().path, ec);
      std::error_code ignored;  // a capture's sidecar goes with it (continuous files have none)
      fs::remove(sidecar_path(files.front().path), ignored);
      if (ec) {
        spdlog::warn("recorder: cannot delete {}: {}", files.front().path, ec.message());
        count_error(ec.value(), false);
      } else {
        ++stats_.files_deleted;
        m_->deleted->Increment();
      }
      closed -= files.front().bytes;
      files.pop_front();
    }
    return closed + open_bytes;
  };
  m_->bytes->Set(static_cast<double>(
      trim(closed_recordings_, closed_rec_bytes_, open_rec_bytes_, s_.retention_bytes)));
  m_->event_bytes->Set(static_cast<double>(
      trim(closed_events_, closed_ev_bytes_, open_ev_bytes_, s_.event_retention_bytes)));
}

}  // namespace vibfuse::recorder
