#pragma once
// The `simulated` source plugin: serves the scenario generator (vibfuse::scenarios) as live
// sensor streams, replays recorded CSV files, or loops precomputed blocks (daemon benchmarks).
// Settings and file format: docs/acquisition.md.

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "vibfuse/acquisition/source.hpp"

namespace vibfuse::acquisition {

/// The descriptor to register: type `simulated`.
const SourceDescriptor& simulated_source_descriptor();

/// The replay file format, `vibfuse-csv v1` (exposed for tests and for tools that write it).
/// Line 1: `# vibfuse-csv v1 rate_hz=<fs2> ratio=<r>`; line 2: comma-separated stream names;
/// then one row per high-rate sample index k2 = 0, 1, ...; a low-rate column holds a value only
/// on rows k2 = r*k1 and is empty elsewhere. Plain functions; thread-safe.
namespace csv {

/// The parsed first line.
struct Header {
  double rate_hz = 0.0;  ///< high-rate sample rate fs2, Hz
  int ratio = 1;         ///< r = fs2 / fs1
};

/// Parses line 1; nullopt (with a reason in `error`) when it is not a v1 magic line.
std::optional<Header> parse_magic(std::string_view line, std::string& error);
/// Splits a row at commas (no quoting: the format carries only numbers and names) into `out`
/// (cleared first; reuses its capacity). Trailing CR is dropped; fields are trimmed.
void split(std::string_view line, std::vector<std::string_view>& out);
/// Parses one numeric field; nullopt when empty, not a number, or not finite.
std::optional<double> parse_number(std::string_view field);

/// A column a replay reads: its position in line 2's names and whether it is a low-rate stream
/// (a value only on rows k2 = r*k1). Plain data.
struct ColumnRef {
  std::size_t index = 0;
  bool low_rate = false;
};
/// Decodes one data row (a line after the two header lines) for `columns`: values[i] is column
/// i's number, or nullopt where it is absent, malformed or not due. `low_due` says whether this
/// row is on the low-rate grid. Returns the number of bad entries: 1 for a row whose field count
/// differs from `n_names` (every value nullopt), else one per malformed cell and per low-rate
/// value off the grid. `fields` is scratch (reused). values.size() must be columns.size().
std::size_t decode_row(std::string_view line, std::size_t n_names,
                       std::span<const ColumnRef> columns, bool low_due,
                       std::vector<std::string_view>& fields,
                       std::span<std::optional<double>> values);

}  // namespace csv

}  // namespace vibfuse::acquisition
