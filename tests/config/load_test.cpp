// Loading configuration text: keys repeated in one map are errors naming both positions (yaml-cpp
// would silently keep one), and paths that are not readable regular files of a sane size give one
// clear diagnostic instead of an exception from inside the YAML reader.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "vibfuse/config/schema.hpp"

namespace vibfuse::config {
namespace {

namespace fs = std::filesystem;

/// A scratch directory, traversable by every user (the unreadable-file test opens it as nobody).
class TempDir {
 public:
  TempDir() {
    std::string tmpl = (fs::temp_directory_path() / "vibfuse-load-test-XXXXXX").string();
    if (::mkdtemp(tmpl.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    path_ = tmpl;
    fs::permissions(path_, fs::perms::owner_all | fs::perms::group_exec | fs::perms::others_exec);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  [[nodiscard]] std::string file(const std::string& name) const { return (path_ / name).string(); }

 private:
  fs::path path_;
};

void write(const std::string& path, const std::string& text) {
  std::ofstream(path) << text;
}

/// The only diagnostic of `diag` (failing the test if there is not exactly one).
Diagnostic only(const Diagnostics& diag) {
  EXPECT_EQ(diag.items().size(), 1U) << diag.to_string();
  return diag.items().empty() ? Diagnostic{} : diag.items()[0];
}

// Repeated keys in block and flow maps, at the top and deep inside lists: one error each, at the
// second occurrence, naming the first.
TEST(Load, DuplicateKeysNameBothPositions) {
  struct Case {
    const char* text;
    const char* key_path;
    int line;
    int column;
    const char* first_at;
  };
  const Case cases[] = {
      {"channels: [a]\nname: x\nchannels: [b]\n", "channels", 3, 1, "first at t.yaml:1:1"},
      {"streams:\n  - {name: hi, rate_hz: 1}\n  - {name: lo, rate_hz: 2, rate_hz: 3}\n",
       "streams[1].rate_hz", 3, 28, "first at t.yaml:3:16"},
      {"a:\n  b:\n    - c: {d: 1}\n      e: 2\n      c: 3\n", "a.b[0].c", 5, 7,
       "first at t.yaml:3:7"},
  };
  for (const auto& c : cases) {
    Diagnostics diag("t.yaml");
    load_string(c.text, diag);
    const auto d = only(diag);
    EXPECT_EQ(d.key_path, c.key_path) << c.text;
    EXPECT_EQ(d.mark.line, c.line) << c.text;
    EXPECT_EQ(d.mark.column, c.column) << c.text;
    EXPECT_NE(d.message.find("duplicate key"), std::string::npos) << d.message;
    EXPECT_NE(d.message.find(c.first_at), std::string::npos) << d.message;
  }
}

TEST(Load, SameKeyInDifferentMapsIsFine) {
  Diagnostics diag("t.yaml");
  load_string("a: {x: 1}\nb: {x: 2}\nc:\n  - x: 1\n  - x: 2\n", diag);
  EXPECT_TRUE(diag.ok()) << diag.to_string();
}

TEST(Load, EveryDuplicateIsReported) {
  Diagnostics diag("t.yaml");
  load_string("a: 1\na: 2\nb: {c: 1, c: 2}\na: 3\n", diag);
  ASSERT_EQ(diag.items().size(), 3U) << diag.to_string();
}

/// Loads `path`, which must be refused with exactly one diagnostic, rendered as one line that
/// starts with the path; returns that line.
std::string refusal(const std::string& path) {
  Diagnostics diag(path);
  EXPECT_FALSE(load_file(path, diag).IsDefined()) << path;
  const std::string line = only(diag).to_string();
  EXPECT_EQ(line.rfind(path + ":", 0), 0U) << line;
  EXPECT_EQ(line.find('\n'), std::string::npos) << line;
  return line;
}

// libstdc++'s ifstream threw std::ios_failure out of yaml-cpp here (EISDIR on read).
TEST(LoadFile, DirectoryIsOneClearError) {
  TempDir dir;
  const std::string path = dir.file("conf.d");
  fs::create_directory(path);
  EXPECT_NE(refusal(path).find("is a directory"), std::string::npos);
}

TEST(LoadFile, FifoIsRefusedWithoutWaitingForAWriter) {
  TempDir dir;
  const std::string path = dir.file("fifo.yaml");
  ASSERT_EQ(::mkfifo(path.c_str(), 0600), 0);
  EXPECT_NE(refusal(path).find("is a FIFO, not a regular file"), std::string::npos);
}

TEST(LoadFile, FileOverSixteenMebibytesIsRefused) {
  TempDir dir;
  const std::string path = dir.file("big.yaml");
  write(path, "a: 1\n");
  fs::resize_file(path, (std::uintmax_t{16} << 20) + 1);  // sparse: costs no disk
  EXPECT_NE(refusal(path).find("16777217 bytes, over the limit of 16 MiB"), std::string::npos);
}

TEST(LoadFile, UnreadableFileNamesTheReason) {
  TempDir dir;
  const std::string path = dir.file("secret.yaml");
  write(path, "a: 1\n");
  fs::permissions(path, fs::perms::none);
  // root reads any file: open it as nobody then (this test is single-threaded, so seteuid
  // changes only this check's credentials).
  const bool root = ::geteuid() == 0;
  if (root) {
    ASSERT_EQ(::seteuid(65534), 0);
  }
  const std::string line = refusal(path);
  if (root) {
    ASSERT_EQ(::seteuid(0), 0);
  }
  EXPECT_NE(line.find("cannot open: Permission denied"), std::string::npos) << line;
}

TEST(LoadFile, RegularFileStillLoads) {
  TempDir dir;
  const std::string path = dir.file("ok.yaml");
  write(path, "name: a\nrate_hz: 1\n");
  Diagnostics diag(path);
  const YAML::Node n = load_file(path, diag);
  EXPECT_TRUE(diag.ok()) << diag.to_string();
  EXPECT_EQ(n["name"].as<std::string>(), "a");
}

}  // namespace
}  // namespace vibfuse::config
