// Continuous recording: one rotating WAV file per channel, appended to block by block.
#include <spdlog/spdlog.h>

#include <filesystem>

#include "recorder_internal.hpp"

namespace vibfuse::recorder {
namespace fs = std::filesystem;

void Recorder::open_recording(Channel& c, const outputs::FusedBlock& b) {
  const std::string path =
      (fs::path(s_.dir) / (c.name + "-" + utc_stamp(b.mono_time_ns + realtime_offset_ns_) + "-" +
                           std::to_string(b.first_index) + ".wav"))
          .string();
  std::string err;
  if (!c.rec.open(path, c.rate_hz, err)) {
    if (!degraded_) spdlog::error("recorder: cannot create {}", err);
    count_error(c.rec.last_errno(), true);
    return;
  }
  open_rec_bytes_ += c.rec.file_bytes();
  ++stats_.files_opened;
  m_->opened->Increment();
}

void Recorder::close_recording(Channel& c) {
  if (!c.rec.is_open()) return;
  const std::string path = c.rec.path();
  const auto bytes = c.rec.file_bytes();
  open_rec_bytes_ -= bytes;
  if (c.rec.samples() == 0) {
    c.rec.discard();  // a header alone (its first write failed) is no recording
    return;
  }
  c.rec.close();
  closed_recordings_.push_back({path, bytes});
  closed_rec_bytes_ += bytes;
  enforce_retention();
}

void Recorder::record_block(Channel& c, const outputs::FusedBlock& b, bool gap) {
  // A WAV file has no timestamps, so a gap starts a new file.
  if (c.rec.is_open() && (gap || c.rec.samples() + b.count > c.max_samples ||
                          c.rec.file_bytes() + 4ULL * b.count > s_.rotate_bytes)) {
    close_recording(c);
  }
  // While degraded, nothing is tried before the backoff has passed: one failure per retry,
  // not one per block and channel.
  bool wrote = false;
  if (!may_write()) {
    // These samples will be missing, and a WAV file has no timestamps: the file ends here.
    close_recording(c);
  } else {
    if (!c.rec.is_open()) open_recording(c, b);
    if (c.rec.is_open()) {
      if (c.rec.write(b.samples.data(), b.count)) {
        wrote = true;
        stats_.samples_written += b.count;
        m_->samples->Increment(b.count);
        open_rec_bytes_ += 4ULL * b.count;
        write_ok();
        if (closed_rec_bytes_ + open_rec_bytes_ > s_.retention_bytes) enforce_retention();
      } else {
        if (!degraded_) spdlog::error("recorder: write to {} failed", c.rec.path());
        count_error(c.rec.last_errno(), true);
        close_recording(c);  // keeps the samples written so far (a header alone is removed)
      }
    }
  }
  if (!wrote) {
    stats_.samples_lost += b.count;
    m_->lost->Increment(b.count);
  }
}

}  // namespace vibfuse::recorder
