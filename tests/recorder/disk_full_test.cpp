// The recorder on a disk that fills up, and its retention budgets. The small disk is a FileOps
// seam over the real system calls: files are real (read back with sox), only the capacity is
// simulated, since a tmpfs or loop device needs root. One test uses the kernel's own limit
// (RLIMIT_FSIZE with SIGXFSZ ignored) to prove the POSIX path the same way.
// Over 400 lines: one test per full-disk behaviour (WAV, capture, sidecar, retention, ENOSPC
// backoff), all on the same SmallDisk seam and capture helpers.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <prometheus/registry.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <filesystem>
#include <map>
#include <thread>

#include "vibfuse/recorder/recorder.hpp"
#include "wav_read.hpp"

using namespace vibfuse;
using namespace vibfuse::recorder;
namespace fs = std::filesystem;
using namespace vibfuse::recorder::test;  // NOLINT: value, sox_read, soxi_samples

namespace {

/// A file system of `capacity` bytes over `dir`: writes that would grow the files under it past
/// the capacity write what fits, then fail with `err` (ENOSPC by default), as a full disk does.
/// Creating a file always succeeds (inodes are not the limit). Single-threaded, like its writer.
class SmallDisk final : public FileOps {
 public:
  SmallDisk(fs::path dir, std::uint64_t capacity) : dir_(std::move(dir)), capacity_(capacity) {}
  void set_capacity(std::uint64_t c) { capacity_ = c; }
  void set_error(int e) { err_ = e; }
  [[nodiscard]] std::uint64_t used() const {
    std::uint64_t u = 0;
    std::error_code ec;
    for (const auto& e : fs::recursive_directory_iterator(dir_, ec)) {
      if (e.is_regular_file()) u += e.file_size();
    }
    return u;
  }
  int open(const char* p, int flags, mode_t mode) override { return ::open(p, flags, mode); }
  ssize_t write(int fd, const void* p, std::size_t n) override {
    const off_t at = ::lseek(fd, 0, SEEK_CUR);
    const std::size_t k = room(fd, at, n);
    if (k == 0) return fail();
    return ::write(fd, p, k);
  }
  ssize_t pwrite(int fd, const void* p, std::size_t n, off_t at) override {
    const std::size_t k = room(fd, at, n);
    if (k == 0) return fail();
    return ::pwrite(fd, p, k, at);
  }
  int ftruncate(int fd, off_t len) override { return ::ftruncate(fd, len); }
  int close(int fd) override { return ::close(fd); }
  int unlink(const char* p) override { return ::unlink(p); }
  int rename(const char* from, const char* to) override { return ::rename(from, to); }

 private:
  /// Bytes of [at, at + n) that fit: rewriting inside the file is free, growth needs space.
  std::size_t room(int fd, off_t at, std::size_t n) const {
    struct stat st {};
    ::fstat(fd, &st);
    const auto end = static_cast<std::uint64_t>(at) + n;
    const auto size = static_cast<std::uint64_t>(st.st_size);
    if (end <= size) return n;
    const std::uint64_t u = used();
    const std::uint64_t free = capacity_ > u ? capacity_ - u : 0;
    const std::uint64_t inside = size > static_cast<std::uint64_t>(at) ? size - at : 0;
    return static_cast<std::size_t>(std::min<std::uint64_t>(n, inside + free));
  }
  ssize_t fail() const {
    errno = err_;
    return -1;
  }
  fs::path dir_;
  std::uint64_t capacity_;
  int err_ = ENOSPC;
};

/// A block of 256 samples of the test signal at 1 kHz.
outputs::FusedBlock block(std::uint32_t ch, std::int64_t first, std::uint32_t n = 256) {
  outputs::FusedBlock b;
  b.channel = ch;
  b.first_index = first;
  b.count = n;
  b.mono_time_ns = first * 1'000'000;
  for (std::uint32_t i = 0; i < n; ++i) b.samples[i] = value(first + i);
  return b;
}

double metric(prometheus::Registry& r, const std::string& family, const std::string& label = "",
              const std::string& value = "") {
  double v = 0.0;
  for (const auto& f : r.Collect()) {
    if (f.name != family) continue;
    for (const auto& m : f.metric) {
      bool match = label.empty();
      for (const auto& l : m.label) match = match || (l.name == label && l.value == value);
      if (match) v += m.counter.value + m.gauge.value;
    }
  }
  return v;
}

class DiskFull : public testing::Test {
 protected:
  void SetUp() override { dir_ = fresh_test_dir("vibfuse-disk-"); }
  void TearDown() override { fs::remove_all(dir_); }

  /// Event captures only, 0.1 s before and 0.5 s after the trigger at 1 kHz: longer than a
  /// block, so a capture spans several writes.
  RecorderSettings capture_settings() const {
    auto s = settings();
    s.continuous = false;
    s.event_post_s = 0.5;
    return s;
  }
  RecorderSettings settings() const {
    RecorderSettings s;
    s.dir = dir_.string();
    s.event_pre_s = 0.1;
    s.event_post_s = 0.1;
    s.rotate_bytes = kWavHeaderBytes + 8 * 256 * 4;  // 8 blocks per file
    s.retry_min_s = 0.02;
    s.retry_max_s = 0.08;
    return s;
  }
  /// Every .wav under the directory (recordings and captures).
  std::vector<fs::path> wavs() const {
    std::vector<fs::path> out;
    for (const auto& e : fs::recursive_directory_iterator(dir_)) {
      if (e.is_regular_file() && e.path().extension() == ".wav") out.push_back(e.path());
    }
    return out;
  }
  /// Every WAV is whole: more than a header, a whole number of samples, its header's sample
  /// count (read by soxi, not by our parser) equal to its length, and each sample the signal at
  /// its index (the index is in the file name). Returns the samples on disk.
  std::uint64_t check_whole_files() const {
    std::uint64_t total = 0;
    for (const auto& f : wavs()) {
      const auto size = fs::file_size(f);
      EXPECT_GT(size, kWavHeaderBytes) << f;
      EXPECT_EQ((size - kWavHeaderBytes) % 4, 0U) << f;
      const long n = soxi_samples(f);
      EXPECT_EQ(static_cast<std::uint64_t>(n), (size - kWavHeaderBytes) / 4) << f;
      const auto name = f.stem().string();
      const auto first = std::stoll(name.substr(name.rfind('-') + 1));
      const auto x = sox_read(f);
      for (std::size_t i = 0; i < x.size(); ++i) {
        EXPECT_EQ(x[i], static_cast<float>(value(first + static_cast<std::int64_t>(i)))) << f;
        if (x[i] != static_cast<float>(value(first + static_cast<std::int64_t>(i)))) break;
      }
      total += static_cast<std::uint64_t>(n);
    }
    return total;
  }

  fs::path dir_;
  const std::vector<outputs::ChannelInfo> chans_{{0, "a", 1000.0, {}}, {1, "b", 1000.0, {}}};
};

/// Feeds both channels `blocks` blocks from `*next`, `pause` apart.
void feed(Recorder& r, std::int64_t* next, int blocks, std::chrono::microseconds pause) {
  for (int k = 0; k < blocks; ++k) {
    for (std::uint32_t ch = 0; ch < 2; ++ch) r.consume(block(ch, next[ch]));
    next[0] += 256;
    next[1] += 256;
    r.tick();
    std::this_thread::sleep_for(pause);
  }
}

/// A manual trigger of channel `ch` at its next sample.
outputs::Event manual_trigger(std::uint32_t ch) {
  outputs::Event e;
  e.kind = outputs::EventKind::kManual;
  e.channel = ch;
  e.sample_index = -1;
  return e;
}

/// Fills the 0.1 s pre-trigger ring, triggers channel 0 and feeds the block the capture starts
/// in (its pre-trigger part and first post-trigger samples are written).
void start_capture(Recorder& r, std::int64_t* next) {
  feed(r, next, 4, std::chrono::microseconds(0));
  r.on_event(manual_trigger(0));
  feed(r, next, 1, std::chrono::microseconds(0));
}

}  // namespace

// The disk fills while both channels record, stays full a while, then space returns: no file is
// ever partial or header-only, errors are counted by reason once per retry (not per block and
// channel), the degraded gauge follows, and every sample fed is either on disk or counted lost.
TEST_F(DiskFull, FillsUpCountsTheStateAndRecoversWhenSpaceReturns) {
  auto s = settings();
  // Room for about 2.5 files: the disk fills in the middle of a file.
  SmallDisk disk(dir_, 5 * s.rotate_bytes / 2);
  prometheus::Registry reg;
  std::int64_t next[2] = {0, 0};
  std::uint64_t written = 0;
  std::uint64_t lost = 0;
  {
    Recorder r(s, chans_, &reg, &disk);
    feed(r, next, 40, std::chrono::microseconds(0));
    EXPECT_TRUE(r.degraded());
    EXPECT_EQ(metric(reg, "vibfuse_recorder_degraded"), 1.0);
    // Full for 0.4 s = 20 x retry_min_s: feed 200 blocks per channel meanwhile.
    const auto t0 = std::chrono::steady_clock::now();
    const auto errors_before = r.stats().write_errors;
    feed(r, next, 200, std::chrono::microseconds(2000));
    const double full_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const auto retries = r.stats().write_errors - errors_before;
    EXPECT_GE(retries, 1U);
    // At most one failure per backoff interval (which never is below retry_min_s), far fewer
    // than the 400 blocks that arrived.
    EXPECT_LE(static_cast<double>(retries), full_s / s.retry_min_s + 1.0);
    EXPECT_TRUE(r.degraded());
    EXPECT_EQ(check_whole_files(), r.stats().samples_written);

    // Space returns: recording resumes after the next retry.
    disk.set_capacity(1ULL << 30);
    feed(r, next, 60, std::chrono::microseconds(2000));
    EXPECT_FALSE(r.degraded());
    EXPECT_EQ(metric(reg, "vibfuse_recorder_degraded"), 0.0);
    EXPECT_EQ(r.stats().recoveries, 1U);
    r.close();
    written = r.stats().samples_written;
    lost = r.stats().samples_lost;
    const double no_space =
        metric(reg, "vibfuse_recorder_write_errors_total", "reason", "no_space");
    EXPECT_EQ(no_space, static_cast<double>(r.stats().write_errors));
    EXPECT_EQ(no_space, static_cast<double>(r.stats().no_space_errors));
    EXPECT_EQ(metric(reg, "vibfuse_recorder_lost_samples_total"), static_cast<double>(lost));
  }
  EXPECT_GT(lost, 0U);
  EXPECT_EQ(written + lost, static_cast<std::uint64_t>(next[0] + next[1]));
  EXPECT_EQ(check_whole_files(), written);
  // The newest file of each channel starts after the outage and runs to the last sample fed.
  for (const char* ch : {"a", "b"}) {
    std::int64_t last_first = -1;
    fs::path last;
    for (const auto& f : wavs()) {
      const auto name = f.stem().string();
      if (name.rfind(std::string(ch) + "-", 0) != 0) continue;
      const auto first = std::stoll(name.substr(name.rfind('-') + 1));
      if (first > last_first) {
        last_first = first;
        last = f;
      }
    }
    ASSERT_FALSE(last.empty()) << ch;
    EXPECT_EQ(last_first + soxi_samples(last), next[0]) << ch;
  }
}

// Full from the start: not one file is left behind, neither a 0-byte nor a header-only one.
TEST_F(DiskFull, AFullDiskLeavesNoFileBehind) {
  auto s = settings();
  SmallDisk disk(dir_, 0);
  prometheus::Registry reg;
  std::int64_t next[2] = {0, 0};
  Recorder r(s, chans_, &reg, &disk);
  feed(r, next, 100, std::chrono::microseconds(1000));
  r.on_event(manual_trigger(1));  // a manual trigger is tried too
  feed(r, next, 100, std::chrono::microseconds(1000));
  r.close();
  EXPECT_TRUE(wavs().empty());
  EXPECT_GE(r.stats().no_space_errors, 1U);
  EXPECT_EQ(r.stats().samples_written, 0U);
  EXPECT_EQ(r.stats().samples_lost, static_cast<std::uint64_t>(next[0] + next[1]));
  EXPECT_EQ(r.stats().triggers_failed, 1U);
  EXPECT_EQ(metric(reg, "vibfuse_recorder_triggers_total", "outcome", "failed"), 1.0);
}

// A capture that runs into the full disk is removed, not left short; one that starts after the
// disk has room again is whole, with its sidecar.
TEST_F(DiskFull, ACaptureThatCannotBeCompletedIsRemoved) {
  SmallDisk disk(dir_, 1ULL << 30);
  prometheus::Registry reg;
  std::int64_t next[2] = {0, 0};
  Recorder r(capture_settings(), chans_, &reg, &disk);
  start_capture(r, next);
  ASSERT_EQ(wavs().size(), 1U);
  disk.set_capacity(disk.used());  // full before the post-trigger part
  feed(r, next, 1, std::chrono::microseconds(0));
  EXPECT_TRUE(wavs().empty());
  EXPECT_EQ(r.stats().triggers_failed, 1U);
  EXPECT_TRUE(r.degraded());

  disk.set_capacity(1ULL << 30);
  std::this_thread::sleep_for(std::chrono::milliseconds(30));  // past retry_min_s
  r.on_event(manual_trigger(0));
  feed(r, next, 4, std::chrono::microseconds(0));
  r.close();
  const auto files = wavs();
  ASSERT_EQ(files.size(), 1U);
  EXPECT_EQ(soxi_samples(files[0]), 600);  // 0.1 s before and 0.5 s after at 1 kHz
  EXPECT_TRUE(fs::exists(sidecar_path(files[0].string())));
  EXPECT_FALSE(r.degraded());
}

// The disk fills while a finished capture's sidecar is written: the sidecar goes through the
// same file operations as the WAV files, so the error is counted by reason and recording pauses
// as after a failed WAV write; what the disk let through of the sidecar (its temporary file) is
// removed, the whole capture stays. Once space returns, the next capture has its sidecar.
TEST_F(DiskFull, AFullDiskDuringASidecarIsCountedAndLeavesNoPartialFile) {
  SmallDisk disk(dir_, 1ULL << 30);
  prometheus::Registry reg;
  std::int64_t next[2] = {0, 0};
  Recorder r(capture_settings(), chans_, &reg, &disk);
  start_capture(r, next);
  const auto first = wavs();
  ASSERT_EQ(first.size(), 1U);
  // Room for the rest of the capture's 600 samples and 10 bytes of its sidecar.
  const std::uint64_t rest = kWavHeaderBytes + 600 * 4 - fs::file_size(first[0]);
  disk.set_capacity(disk.used() + rest + 10);
  feed(r, next, 1, std::chrono::microseconds(0));  // completes the capture, then its sidecar
  EXPECT_EQ(r.stats().events_written, 1U);
  EXPECT_EQ(r.stats().sidecars_written, 0U);
  EXPECT_EQ(r.stats().write_errors, 1U);
  EXPECT_EQ(r.stats().no_space_errors, 1U);
  EXPECT_EQ(metric(reg, "vibfuse_recorder_write_errors_total", "reason", "no_space"), 1.0);
  EXPECT_TRUE(r.degraded());
  EXPECT_EQ(metric(reg, "vibfuse_recorder_degraded"), 1.0);
  // Neither a sidecar nor its temporary file: the whole capture is the only file left.
  std::vector<fs::path> left;
  for (const auto& f : fs::directory_iterator(dir_ / "events")) left.push_back(f.path());
  ASSERT_EQ(left.size(), 1U);
  EXPECT_EQ(left[0], first[0]);
  EXPECT_EQ(soxi_samples(first[0]), 600);

  disk.set_capacity(1ULL << 30);
  std::this_thread::sleep_for(std::chrono::milliseconds(30));  // past retry_min_s
  r.on_event(manual_trigger(0));
  feed(r, next, 4, std::chrono::microseconds(0));
  r.close();
  EXPECT_FALSE(r.degraded());
  EXPECT_EQ(r.stats().recoveries, 1U);
  EXPECT_EQ(r.stats().events_written, 2U);
  EXPECT_EQ(r.stats().sidecars_written, 1U);
  EXPECT_EQ(r.stats().write_errors, 1U);
  const auto files = wavs();
  ASSERT_EQ(files.size(), 2U);
  const fs::path second = files[0] == first[0] ? files[1] : files[0];
  EXPECT_EQ(soxi_samples(second), 600);
  EXPECT_TRUE(fs::exists(sidecar_path(second.string())));
  EXPECT_FALSE(fs::exists(sidecar_path(first[0].string())));
  EXPECT_FALSE(fs::exists(sidecar_path(second.string()) + ".tmp"));
}

// Each errno of a failing disk is its own reason.
TEST_F(DiskFull, TheReasonLabelNamesTheErrno) {
  const std::pair<int, const char*> cases[] = {
      {ENOSPC, "no_space"}, {EDQUOT, "quota"}, {EIO, "io"}};
  for (const auto& [err, reason] : cases) {
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    SmallDisk disk(dir_, 3 * 1024);
    disk.set_error(err);
    prometheus::Registry reg;
    std::int64_t next[2] = {0, 0};
    Recorder r(settings(), chans_, &reg, &disk);
    feed(r, next, 10, std::chrono::microseconds(0));
    r.close();
    EXPECT_GE(r.stats().write_errors, 1U) << reason;
    EXPECT_EQ(metric(reg, "vibfuse_recorder_write_errors_total", "reason", reason),
              static_cast<double>(r.stats().write_errors))
        << reason;
    EXPECT_EQ(check_whole_files(), r.stats().samples_written) << reason;
  }
}

// The kernel's own limit, through the real system calls: RLIMIT_FSIZE makes every write past
// the limit fail with EFBIG (SIGXFSZ ignored). Files stop at whole samples below the limit.
TEST_F(DiskFull, TheRealSystemCallsStopAtTheFileSizeLimit) {
  auto s = settings();
  s.rotate_bytes = 1 << 20;  // the rlimit, not rotation, ends each file
  const rlim_t limit = kWavHeaderBytes + 3 * 256 * 4 + 100;
  rlimit old{};
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &old), 0);
  auto* old_handler = ::signal(SIGXFSZ, SIG_IGN);
  rlimit lim = old;
  lim.rlim_cur = limit;
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &lim), 0);
  prometheus::Registry reg;
  std::int64_t next[2] = {0, 0};
  RecorderStats st;
  {
    Recorder r(s, chans_, &reg);
    feed(r, next, 100, std::chrono::microseconds(1000));
    r.close();
    st = r.stats();
  }
  ::setrlimit(RLIMIT_FSIZE, &old);  // before sox runs as a child
  ::signal(SIGXFSZ, old_handler);
  EXPECT_GE(st.write_errors, 2U);
  EXPECT_EQ(metric(reg, "vibfuse_recorder_write_errors_total", "reason", "file_too_large"),
            static_cast<double>(st.write_errors));
  EXPECT_GE(st.recoveries, 1U);  // each new file writes again until it reaches the limit
  for (const auto& f : wavs()) EXPECT_LE(fs::file_size(f), limit) << f;
  EXPECT_EQ(check_whole_files(), st.samples_written);
  EXPECT_EQ(st.samples_written + st.samples_lost, static_cast<std::uint64_t>(next[0] + next[1]));
}

// Retention is applied at every write, so the bytes on disk never exceed each budget by more
// than one file, with four channels rotating at once.
TEST_F(DiskFull, RetentionHoldsBothBudgetsWithinOneFile) {
  auto s = settings();
  const std::vector<outputs::ChannelInfo> four{
      {0, "a", 1000.0, {}}, {1, "b", 1000.0, {}}, {2, "c", 1000.0, {}}, {3, "d", 1000.0, {}}};
  const std::uint64_t file = s.rotate_bytes;
  s.retention_bytes = 10 * file;
  s.trigger_abs_threshold_m_s2 = 0.45;  // |value| crosses it twice per 8192 samples
  s.event_pre_s = 0.2;
  s.event_post_s = 0.3;
  s.event_retention_bytes = 4 * (kWavHeaderBytes + 500 * 4 + 1024);
  std::uint64_t max_rec = 0;
  std::uint64_t max_ev = 0;
  std::uint64_t capture = 0;  // the largest capture with its sidecar
  {
    Recorder r(s, four, nullptr);
    for (std::int64_t k = 0; k < 400; ++k) {
      for (std::uint32_t ch = 0; ch < 4; ++ch) r.consume(block(ch, k * 256));
      std::uint64_t rec = 0;
      std::uint64_t ev = 0;
      for (const auto& e : fs::directory_iterator(dir_)) {
        if (e.is_regular_file()) rec += e.file_size();
      }
      for (const auto& e : fs::directory_iterator(dir_ / "events")) {
        if (e.path().extension() == ".wav") {
          std::error_code ec;
          const auto side = fs::file_size(sidecar_path(e.path().string()), ec);
          capture = std::max(capture, e.file_size() + (ec ? 0 : side));
        }
        ev += e.file_size();
      }
      max_rec = std::max(max_rec, rec);
      max_ev = std::max(max_ev, ev);
    }
    r.close();
    EXPECT_GT(r.stats().files_deleted, 20U);  // retention had work to do
    EXPECT_GT(r.stats().events_written, 8U);
  }
  EXPECT_LE(max_rec, s.retention_bytes + file);
  EXPECT_LE(max_ev, s.event_retention_bytes + capture);
  RecordProperty("continuous_peak_percent", std::to_string(100 * max_rec / s.retention_bytes));
  RecordProperty("events_peak_percent", std::to_string(100 * max_ev / s.event_retention_bytes));
  std::printf("peak on disk: continuous %.1f %% of its budget, events %.1f %%\n",
              100.0 * static_cast<double>(max_rec) / static_cast<double>(s.retention_bytes),
              100.0 * static_cast<double>(max_ev) / static_cast<double>(s.event_retention_bytes));
}
