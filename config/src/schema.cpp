#include "vibfuse/config/schema.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <optional>
#include <string>
#include <system_error>
#include <unordered_map>

namespace vibfuse::config {
namespace detail {

namespace {
std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0U : 1U)});
      diag = up;
    }
  }
  return row[b.size()];
}
}  // namespace

std::string nearest_key(std::string_view key, const std::vector<std::string>& known) {
  std::string best;
  std::size_t best_d = std::numeric_limits<std::size_t>::max();
  for (const auto& k : known) {
    const auto d = edit_distance(key, k);
    if (d < best_d) {
      best_d = d;
      best = k;
    }
  }
  // Only suggest when it is plausibly a typo: a couple of edits, or a third of a long word.
  const std::size_t limit = std::max<std::size_t>(2, key.size() / 3);
  return best_d <= limit && best_d < key.size() ? best : std::string();
}

std::string describe_kind(const YAML::Node& n) {
  if (!n.IsDefined() || n.IsNull()) return "nothing";
  if (n.IsMap()) return "a map";
  if (n.IsSequence()) return "a list";
  return "'" + n.Scalar() + "'";
}

}  // namespace detail

namespace {

/// Largest configuration file accepted. Real files are a few hundred KiB even with thousands of
/// channels; the cap keeps a mistaken path (a log, an image, /dev/zero's cousins) from being read
/// into memory whole before anything can complain.
constexpr std::size_t kMaxFileBytes = std::size_t{16} << 20;

std::string errno_text(int err) {
  return std::error_code(err, std::generic_category()).message();
}

/// Reads a whole regular file with POSIX calls. std::ifstream is not used: libstdc++ throws
/// std::ios_failure from inside yaml-cpp's reads when read(2) fails (EISDIR on a directory), and
/// opening a FIFO without O_NONBLOCK would block until a writer appears.
std::optional<std::string> read_config_file(const std::string& path, Diagnostics& diag) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK | O_NOCTTY);
  if (fd < 0) {
    diag.error(0, 0, "", "cannot open: " + errno_text(errno));
    return std::nullopt;
  }
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    diag.error(0, 0, "", "cannot stat: " + errno_text(errno));
    return std::nullopt;
  }
  if (S_ISDIR(st.st_mode)) {
    diag.error(0, 0, "", "is a directory, not a configuration file");
    return std::nullopt;
  }
  if (!S_ISREG(st.st_mode)) {
    const char* kind = S_ISFIFO(st.st_mode)   ? "a FIFO"
                       : S_ISSOCK(st.st_mode) ? "a socket"
                       : S_ISCHR(st.st_mode)  ? "a character device"
                       : S_ISBLK(st.st_mode)  ? "a block device"
                                              : "not a regular file";
    diag.error(0, 0, "", std::string("is ") + kind + ", not a regular file");
    return std::nullopt;
  }
  const auto too_big = [&](std::uintmax_t bytes) {
    diag.error(0, 0, "",
               "is " + std::to_string(bytes) + " bytes, over the limit of " +
                   std::to_string(kMaxFileBytes >> 20) + " MiB");
  };
  if (static_cast<std::uintmax_t>(st.st_size) > kMaxFileBytes) {
    too_big(static_cast<std::uintmax_t>(st.st_size));
    return std::nullopt;
  }
  // Sized from fstat plus room to see growth, never the whole limit up front: a 16 MiB buffer
  // zeroed on every load was most of --check-config's time and 16 MiB of the daemon's peak RSS.
  // The buffer grows (to one byte past the limit at most) if the file grew after fstat, so a
  // file that outgrew the limit is still caught.
  constexpr std::size_t kChunk = 64 * 1024;
  std::string text;
  text.resize(std::min(static_cast<std::size_t>(st.st_size) + kChunk, kMaxFileBytes + 1));
  std::size_t got = 0;
  while (true) {
    if (got == text.size()) {
      if (text.size() > kMaxFileBytes) break;
      text.resize(std::min(text.size() * 2, kMaxFileBytes + 1));
    }
    const ssize_t r = ::read(fd, text.data() + got, text.size() - got);
    if (r == 0) break;
    if (r < 0) {
      if (errno == EINTR) continue;
      diag.error(0, 0, "", "cannot read: " + errno_text(errno));
      return std::nullopt;
    }
    got += static_cast<std::size_t>(r);
  }
  if (got > kMaxFileBytes) {
    too_big(got);
    return std::nullopt;
  }
  text.resize(got);
  return text;
}

std::string position(const std::string& file, const YAML::Mark& m) {
  return (file.empty() ? std::string("<config>") : file) + ':' + std::to_string(m.line + 1) + ':' +
         std::to_string(m.column + 1);
}

/// yaml-cpp keeps every pair of a map with a repeated key but looks keys up by the first, so a
/// second `channels:` would silently vanish. Every map, at any depth and in either style, is
/// checked here; both positions are reported.
void check_duplicate_keys(const YAML::Node& node, const std::string& path, Diagnostics& diag) {
  if (node.IsSequence()) {
    for (std::size_t i = 0; i < node.size(); ++i) {
      check_duplicate_keys(node[i], path + "[" + std::to_string(i) + "]", diag);
    }
    return;
  }
  if (!node.IsMap()) return;
  std::unordered_map<std::string, YAML::Mark> first;
  first.reserve(node.size());
  for (const auto& kv : node) {
    if (!kv.first.IsScalar()) continue;  // complex keys: not used by any vibfuse schema
    const std::string& key = kv.first.Scalar();
    const std::string key_path = path.empty() ? key : path + "." + key;
    const auto [it, fresh] = first.emplace(key, kv.first.Mark());
    if (!fresh) {
      const auto m = kv.first.Mark();
      diag.error(m.line + 1, m.column + 1, key_path,
                 "duplicate key '" + key + "' (first at " + position(diag.file(), it->second) +
                     "); remove one of them");
    }
    check_duplicate_keys(kv.second, key_path, diag);
  }
}

YAML::Node load(const std::string& text, Diagnostics& diag) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    diag.error(e.mark.line >= 0 ? e.mark.line + 1 : 0, e.mark.column >= 0 ? e.mark.column + 1 : 0,
               "", "YAML syntax error: " + e.msg);
    return YAML::Node(YAML::NodeType::Undefined);
  }
  check_duplicate_keys(root, "", diag);
  return root;
}
}  // namespace

YAML::Node load_file(const std::string& path, Diagnostics& diag) {
  const auto text = read_config_file(path, diag);
  if (!text) return YAML::Node(YAML::NodeType::Undefined);
  return load(*text, diag);
}

YAML::Node load_string(const std::string& text, Diagnostics& diag) {
  return load(text, diag);
}

}  // namespace vibfuse::config
