#pragma once
// Mono IEEE-float (format tag 3) WAV files that stay readable after a crash: the header is written
// first with placeholder sizes, refreshed periodically by the writer, and repaired from the file
// length by repair_wav() on the next start. Layout (58-byte header, docs/recorder.md):
// RIFF/WAVE, fmt (18 bytes, cbSize 0), fact (sample frames), data.

#include <sys/types.h>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace vibfuse::recorder {

inline constexpr std::uint32_t kWavHeaderBytes = 58;

/// What a WAV header says. Plain data.
struct WavInfo {
  std::uint16_t format = 0;  ///< 3 = IEEE float
  std::uint16_t channels = 0;
  std::uint32_t rate_hz = 0;
  std::uint16_t bits = 0;
  std::uint64_t data_offset = 0;             ///< first sample byte
  std::uint32_t data_bytes = 0;              ///< as written in the data chunk header
  std::uint32_t riff_bytes = 0;              ///< as written in the RIFF header
  std::optional<std::uint64_t> fact_offset;  ///< offset of the fact sample count, if any
  std::uint64_t file_bytes = 0;              ///< actual file length
};

/// Reads and checks a WAV header; nullopt (and `err`) when it is not a WAV file we can repair.
std::optional<WavInfo> read_wav_info(const std::string& path, std::string& err);

/// Outcome of repair_wav.
enum class RepairResult { kIntact, kRepaired, kInvalid };

/// Makes the RIFF, fact and data sizes agree with the file length (dropping a torn final
/// sample). Only files whose data chunk is last are touched.
RepairResult repair_wav(const std::string& path, std::string& err);

/// The file system calls a WavWriter and a capture's sidecar (write_sidecar) make, so tests can
/// give the recorder a small disk that fills up (tests/recorder/disk_full_test.cpp). Calls follow
/// POSIX: -1 with errno set on failure.
/// Thread-safety: the POSIX one is stateless; a test's own must be safe for its writers.
class FileOps {
 public:
  virtual ~FileOps() = default;
  virtual int open(const char* path, int flags, mode_t mode) = 0;
  virtual ssize_t write(int fd, const void* p, std::size_t n) = 0;
  virtual ssize_t pwrite(int fd, const void* p, std::size_t n, off_t at) = 0;
  virtual int ftruncate(int fd, off_t len) = 0;
  virtual int close(int fd) = 0;
  virtual int unlink(const char* path) = 0;
  virtual int rename(const char* from, const char* to) = 0;
};

/// The real system calls (the default everywhere outside tests).
FileOps& posix_file_ops();

/// Writes p[0..n) at the file position of `fd` through `ops`, retrying on EINTR; a write that
/// makes no progress counts as ENOSPC (what a full disk does). False with errno set.
bool write_all(FileOps& ops, int fd, const void* p, std::size_t n);

/// Writes one mono float32 WAV file. Not thread-safe (one owner thread). Never allocates after
/// open(); write() converts doubles in fixed-size chunks.
class WavWriter {
 public:
  WavWriter() = default;
  explicit WavWriter(FileOps& ops) : ops_(&ops) {}
  /// The file operations of the next open() (tests' small disks).
  void use(FileOps& ops) { ops_ = &ops; }
  ~WavWriter() { close(); }
  WavWriter(const WavWriter&) = delete;
  WavWriter& operator=(const WavWriter&) = delete;

  /// Creates `path` (must not exist) with a placeholder header. False and `err` on failure; a
  /// file created but left without its whole header is removed again, so no partial file stays.
  bool open(const std::string& path, std::uint32_t rate_hz, std::string& err);
  /// Appends samples (m/s^2, stored as float32). False on a write error (file left consistent
  /// up to the last good sample).
  bool write(const double* x, std::size_t n);
  bool write(const float* x, std::size_t n);
  /// Writes the true sizes into the header (cheap: three pwrite calls).
  bool update_header();
  /// Updates the header and closes. Safe to call twice.
  void close();
  /// Closes and removes the file (a capture that could not be completed).
  void discard();
  /// errno of the last failed open/write/update_header (0 before any failure).
  [[nodiscard]] int last_errno() const { return errno_; }
  [[nodiscard]] bool is_open() const { return fd_ >= 0; }
  [[nodiscard]] std::uint64_t samples() const { return samples_; }
  [[nodiscard]] std::uint64_t file_bytes() const { return kWavHeaderBytes + samples_ * 4; }
  [[nodiscard]] const std::string& path() const { return path_; }

 private:
  FileOps* ops_ = &posix_file_ops();
  int fd_ = -1;
  int errno_ = 0;
  std::uint64_t samples_ = 0;
  std::string path_;
  float chunk_[512]{};
};

}  // namespace vibfuse::recorder
