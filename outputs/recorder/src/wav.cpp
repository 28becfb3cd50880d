#include "vibfuse/recorder/wav.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <bit>
#include <cerrno>
#include <cstdio>
#include <cstring>

namespace vibfuse::recorder {
namespace {

void put16(std::uint8_t* p, std::uint16_t v) {
  p[0] = static_cast<std::uint8_t>(v);
  p[1] = static_cast<std::uint8_t>(v >> 8);
}
void put32(std::uint8_t* p, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}
std::uint16_t get16(const std::uint8_t* p) {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}
std::uint32_t get32(const std::uint8_t* p) {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}

class PosixFileOps final : public FileOps {
 public:
  int open(const char* path, int flags, mode_t mode) override { return ::open(path, flags, mode); }
  ssize_t write(int fd, const void* p, std::size_t n) override { return ::write(fd, p, n); }
  ssize_t pwrite(int fd, const void* p, std::size_t n, off_t at) override {
    return ::pwrite(fd, p, n, at);
  }
  int ftruncate(int fd, off_t len) override { return ::ftruncate(fd, len); }
  int close(int fd) override { return ::close(fd); }
  int unlink(const char* path) override { return ::unlink(path); }
  int rename(const char* from, const char* to) override { return ::rename(from, to); }
};

bool pwrite_all(FileOps& ops, int fd, const void* p, std::size_t n, off_t at) {
  const auto* b = static_cast<const std::uint8_t*>(p);
  while (n > 0) {
    const ssize_t r = ops.pwrite(fd, b, n, at);
    if (r < 0 && errno == EINTR) continue;
    if (r == 0) errno = ENOSPC;  // no progress: what a full disk does
    if (r <= 0) return false;
    b += r;
    n -= static_cast<std::size_t>(r);
    at += r;
  }
  return true;
}

/// Writes the three size fields for `samples` float32 frames.
bool write_sizes(FileOps& ops, int fd, std::uint64_t data_offset,
                 std::optional<std::uint64_t> fact_offset, std::uint64_t samples) {
  std::uint8_t v[4];
  const auto data_bytes = static_cast<std::uint32_t>(samples * 4);
  put32(v, static_cast<std::uint32_t>(data_offset - 8 + data_bytes));
  if (!pwrite_all(ops, fd, v, 4, 4)) return false;
  if (fact_offset) {
    put32(v, static_cast<std::uint32_t>(samples));
    if (!pwrite_all(ops, fd, v, 4, static_cast<off_t>(*fact_offset))) return false;
  }
  put32(v, data_bytes);
  return pwrite_all(ops, fd, v, 4, static_cast<off_t>(data_offset - 4));
}

}  // namespace

FileOps& posix_file_ops() {
  static PosixFileOps ops;
  return ops;
}

std::optional<WavInfo> read_wav_info(const std::string& path, std::string& err) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    err = std::strerror(errno);
    return std::nullopt;
  }
  struct stat st {};
  ::fstat(fd, &st);
  std::uint8_t buf[512];
  const ssize_t got = ::pread(fd, buf, sizeof buf, 0);
  ::close(fd);
  if (got < 20 || std::memcmp(buf, "RIFF", 4) != 0 || std::memcmp(buf + 8, "WAVE", 4) != 0) {
    err = "not a RIFF/WAVE file";
    return std::nullopt;
  }
  WavInfo w;
  w.file_bytes = static_cast<std::uint64_t>(st.st_size);
  w.riff_bytes = get32(buf + 4);
  std::size_t pos = 12;
  bool have_fmt = false;
  while (pos + 8 <= static_cast<std::size_t>(got)) {
    const std::uint32_t len = get32(buf + pos + 4);
    if (std::memcmp(buf + pos, "fmt ", 4) == 0) {
      if (len < 16 || pos + 8 + 16 > static_cast<std::size_t>(got)) break;
      w.format = get16(buf + pos + 8);
      w.channels = get16(buf + pos + 10);
      w.rate_hz = get32(buf + pos + 12);
      w.bits = get16(buf + pos + 22);
      have_fmt = true;
    } else if (std::memcmp(buf + pos, "fact", 4) == 0) {
      w.fact_offset = pos + 8;
    } else if (std::memcmp(buf + pos, "data", 4) == 0) {
      w.data_offset = pos + 8;
      w.data_bytes = len;
      if (!have_fmt) break;
      return w;
    }
    pos += 8 + len + (len & 1U);
  }
  err = "no fmt and data chunks in the first 512 bytes";
  return std::nullopt;
}

RepairResult repair_wav(const std::string& path, std::string& err) {
  auto w = read_wav_info(path, err);
  if (!w) return RepairResult::kInvalid;
  if (w->format != 3 || w->channels != 1 || w->bits != 32) {
    err = "not a mono float32 WAV written by vibfuse";
    return RepairResult::kInvalid;
  }
  if (w->file_bytes < w->data_offset) {
    err = "file shorter than its header";
    return RepairResult::kInvalid;
  }
  const std::uint64_t samples = (w->file_bytes - w->data_offset) / 4;
  const std::uint64_t good_len = w->data_offset + samples * 4;
  bool fact_ok = true;
  const int fd = ::open(path.c_str(), O_RDWR | O_CLOEXEC);
  if (fd < 0) {
    err = std::strerror(errno);
    return RepairResult::kInvalid;
  }
  if (w->fact_offset) {
    std::uint8_t v[4];
    fact_ok = ::pread(fd, v, 4, static_cast<off_t>(*w->fact_offset)) == 4 && get32(v) == samples;
  }
  const bool intact = good_len == w->file_bytes && w->data_bytes == samples * 4 &&
                      w->riff_bytes == good_len - 8 && fact_ok;
  if (intact) {
    ::close(fd);
    return RepairResult::kIntact;
  }
  bool ok = true;
  // A crash can leave a torn last sample: cut it so the data is whole frames.
  if (good_len != w->file_bytes) ok = ::ftruncate(fd, static_cast<off_t>(good_len)) == 0;
  ok = ok && write_sizes(posix_file_ops(), fd, w->data_offset, w->fact_offset, samples);
  ok = ok && ::fsync(fd) == 0;
  ::close(fd);
  if (!ok) {
    err = std::string("repair failed: ") + std::strerror(errno);
    return RepairResult::kInvalid;
  }
  return RepairResult::kRepaired;
}

bool WavWriter::open(const std::string& path, std::uint32_t rate_hz, std::string& err) {
  close();
  fd_ = ops_->open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
  if (fd_ < 0) {
    errno_ = errno;
    err = path + ": " + std::strerror(errno_);
    return false;
  }
  path_ = path;
  samples_ = 0;
  std::uint8_t h[kWavHeaderBytes]{};
  std::memcpy(h, "RIFF", 4);
  put32(h + 4, kWavHeaderBytes - 8);  // placeholder: sizes of an empty file
  std::memcpy(h + 8, "WAVE", 4);
  std::memcpy(h + 12, "fmt ", 4);
  put32(h + 16, 18);
  put16(h + 20, 3);  // WAVE_FORMAT_IEEE_FLOAT
  put16(h + 22, 1);
  put32(h + 24, rate_hz);
  put32(h + 28, rate_hz * 4);
  put16(h + 32, 4);
  put16(h + 34, 32);
  put16(h + 36, 0);  // cbSize
  std::memcpy(h + 38, "fact", 4);
  put32(h + 42, 4);
  put32(h + 46, 0);
  std::memcpy(h + 50, "data", 4);
  put32(h + 54, 0);
  if (!write_all(*ops_, fd_, h, sizeof h)) {
    errno_ = errno;
    err = path + ": " + std::strerror(errno_);
    // The file exists but holds no whole header (a full disk): remove it rather than leave a
    // 0-byte or torn file behind for every retry.
    ops_->close(fd_);
    ops_->unlink(path.c_str());
    fd_ = -1;
    return false;
  }
  return true;
}

bool write_all(FileOps& ops, int fd, const void* p, std::size_t n) {
  const auto* b = static_cast<const std::uint8_t*>(p);
  while (n > 0) {
    const ssize_t r = ops.write(fd, b, n);
    if (r < 0 && errno == EINTR) continue;
    if (r == 0) errno = ENOSPC;  // no progress: what a full disk does
    if (r <= 0) return false;
    b += r;
    n -= static_cast<std::size_t>(r);
  }
  return true;
}

bool WavWriter::write(const double* x, std::size_t n) {
  if (fd_ < 0) return false;
  while (n > 0) {
    const std::size_t k = std::min<std::size_t>(n, std::size(chunk_));
    for (std::size_t i = 0; i < k; ++i) chunk_[i] = static_cast<float>(x[i]);
    if (!write(chunk_, k)) return false;
    x += k;
    n -= k;
  }
  return true;
}

bool WavWriter::write(const float* x, std::size_t n) {
  if (fd_ < 0) return false;
  static_assert(std::endian::native == std::endian::little, "WAV data is little-endian");
  if (!write_all(*ops_, fd_, x, n * 4)) {
    errno_ = errno;
    // Cut a partial write back to whole samples so the file stays consistent.
    (void)ops_->ftruncate(fd_, static_cast<off_t>(file_bytes()));
    (void)::lseek(fd_, 0, SEEK_END);
    return false;
  }
  samples_ += n;
  return true;
}

bool WavWriter::update_header() {
  if (fd_ < 0) return false;
  if (write_sizes(*ops_, fd_, kWavHeaderBytes, std::uint64_t{46}, samples_)) return true;
  errno_ = errno;
  return false;
}

void WavWriter::close() {
  if (fd_ < 0) return;
  update_header();
  ops_->close(fd_);
  fd_ = -1;
}

void WavWriter::discard() {
  if (fd_ < 0) return;
  ops_->close(fd_);
  ops_->unlink(path_.c_str());
  fd_ = -1;
}

}  // namespace vibfuse::recorder
