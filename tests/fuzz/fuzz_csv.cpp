// libFuzzer target for the vibfuse-csv v1 replay reader's parsing (the functions ReplayFeed runs
// on every line): any file must parse without crashing; an accepted magic line has a positive
// rate and an integer ratio >= 1; every decoded cell is finite; a row's bad count is 1 exactly
// when its field count is wrong (and then no value comes out); a row of re-printed values
// decodes back to the same numbers.
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "vibfuse/acquisition/simulated.hpp"

namespace csv = vibfuse::acquisition::csv;

namespace {
void check(bool ok) {
  if (!ok) __builtin_trap();
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  std::vector<std::string_view> lines;
  for (std::size_t start = 0; start <= text.size();) {
    const auto nl = text.find('\n', start);
    lines.push_back(
        text.substr(start, nl == std::string_view::npos ? std::string_view::npos : nl - start));
    if (nl == std::string_view::npos) break;
    start = nl + 1;
  }
  if (lines.size() < 2) return 0;

  std::string error;
  const auto h = csv::parse_magic(lines[0], error);
  if (h) check(h->rate_hz > 0 && std::isfinite(h->rate_hz) && h->ratio >= 1);
  if (!h) check(!error.empty());
  const int ratio = h ? h->ratio : 1;

  std::vector<std::string_view> names;
  csv::split(lines[1], names);
  check(!names.empty());
  // Every column is read, alternately as high- and low-rate.
  std::vector<csv::ColumnRef> cols;
  for (std::size_t i = 0; i < names.size(); ++i) cols.push_back({i, i % 2 == 1});
  std::vector<std::optional<double>> values(cols.size());
  std::vector<std::string_view> fields;
  for (std::size_t k = 2; k < lines.size(); ++k) {
    const bool low_due = (k - 2) % static_cast<std::size_t>(ratio) == 0;
    const auto bad = csv::decode_row(lines[k], names.size(), cols, low_due, fields, values);
    std::vector<std::string_view> split_again;
    csv::split(lines[k], split_again);
    const bool count_ok = split_again.size() == names.size();
    if (!count_ok) check(bad == 1);
    std::size_t present = 0;
    for (const auto& v : values) {
      if (v) {
        check(std::isfinite(*v));
        ++present;
      }
    }
    if (!count_ok) check(present == 0);
    if (count_ok) check(present + bad <= cols.size());
    // Round trip: the decoded numbers printed shortest and decoded again are the same numbers.
    if (count_ok && present > 0) {
      std::string row;
      for (std::size_t i = 0; i < cols.size(); ++i) {
        if (i > 0) row += ',';
        if (!values[i]) continue;
        char buf[64];
        const auto r = std::to_chars(buf, buf + sizeof buf, *values[i]);
        row.append(buf, r.ptr);
      }
      std::vector<std::optional<double>> again(cols.size());
      csv::decode_row(row, names.size(), cols, low_due, fields, again);
      for (std::size_t i = 0; i < cols.size(); ++i) {
        if (values[i]) check(again[i] && *again[i] == *values[i]);
      }
    }
  }
  return 0;
}
