// vibfuse-csv v1 parsing helpers. Hand-written rather than a CSV library because the format has
// no quoting or escapes (numbers and stream names only) and the replay loop must reuse buffers.
#include <charconv>
#include <cmath>

#include "vibfuse/acquisition/simulated.hpp"

namespace vibfuse::acquisition::csv {

namespace {
std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r'))
    s.remove_suffix(1);
  return s;
}
}  // namespace

std::optional<double> parse_number(std::string_view field) {
  field = trim(field);
  if (field.empty()) return std::nullopt;
  if (field.front() == '+') field.remove_prefix(1);
  double v = 0.0;
  const auto [ptr, ec] = std::from_chars(field.data(), field.data() + field.size(), v);
  if (ec != std::errc() || ptr != field.data() + field.size() || !std::isfinite(v)) {
    return std::nullopt;
  }
  return v;
}

void split(std::string_view line, std::vector<std::string_view>& out) {
  out.clear();
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  std::size_t start = 0;
  while (true) {
    const auto comma = line.find(',', start);
    if (comma == std::string_view::npos) {
      out.push_back(trim(line.substr(start)));
      return;
    }
    out.push_back(trim(line.substr(start, comma - start)));
    start = comma + 1;
  }
}

std::optional<Header> parse_magic(std::string_view line, std::string& error) {
  line = trim(line);
  constexpr std::string_view kMagic = "# vibfuse-csv v1";
  if (line.substr(0, kMagic.size()) != kMagic) {
    error = "first line is not '# vibfuse-csv v1 rate_hz=<fs2> ratio=<r>'";
    return std::nullopt;
  }
  Header h;
  bool have_rate = false;
  bool have_ratio = false;
  std::string_view rest = line.substr(kMagic.size());
  while (!rest.empty()) {
    rest = trim(rest);
    const auto sp = rest.find(' ');
    const std::string_view tok = rest.substr(0, sp);
    rest = sp == std::string_view::npos ? std::string_view() : rest.substr(sp + 1);
    if (tok.empty()) continue;
    const auto eq = tok.find('=');
    if (eq == std::string_view::npos) {
      error = "bad token '" + std::string(tok) + "' in the first line";
      return std::nullopt;
    }
    const auto key = tok.substr(0, eq);
    const auto value = parse_number(tok.substr(eq + 1));
    if (key == "rate_hz") {
      if (!value || *value <= 0) {
        error = "rate_hz must be a positive number";
        return std::nullopt;
      }
      h.rate_hz = *value;
      have_rate = true;
    } else if (key == "ratio") {
      if (!value || *value < 1 || *value != std::floor(*value) || *value > 1e6) {
        error = "ratio must be an integer >= 1";
        return std::nullopt;
      }
      h.ratio = static_cast<int>(*value);
      have_ratio = true;
    } else {
      error = "unknown key '" + std::string(key) + "' in the first line";
      return std::nullopt;
    }
  }
  if (!have_rate || !have_ratio) {
    error = "the first line needs rate_hz=<fs2> and ratio=<r>";
    return std::nullopt;
  }
  return h;
}

std::size_t decode_row(std::string_view line, std::size_t n_names,
                       std::span<const ColumnRef> columns, bool low_due,
                       std::vector<std::string_view>& fields,
                       std::span<std::optional<double>> values) {
  for (auto& v : values) v.reset();
  split(line, fields);
  if (fields.size() != n_names) return 1;
  std::size_t bad = 0;
  for (std::size_t i = 0; i < columns.size() && i < values.size(); ++i) {
    const auto field = fields[columns[i].index];
    if (columns[i].low_rate && !low_due) {
      if (!field.empty()) ++bad;  // a low-rate value off the r*k1 grid
      continue;
    }
    values[i] = parse_number(field);
    if (!values[i]) ++bad;
  }
  return bad;
}

}  // namespace vibfuse::acquisition::csv
