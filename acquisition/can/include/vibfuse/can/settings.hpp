#pragma once
// Settings of the `socketcan` and `candump` sources, declared once with config::Schema (parsing,
// validation with file:line:column, and the generated docs tables).

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "vibfuse/can/decoder.hpp"
#include "vibfuse/can/socket.hpp"
#include "vibfuse/config/schema.hpp"

namespace vibfuse::can {

/// One `layouts:` entry: how the frames of one CAN id carry samples of one stream. Plain data.
struct LayoutSettings {
  std::uint32_t id = 0;
  bool extended = false;
  bool fd = false;
  std::string stream;
  std::uint32_t samples_per_frame = 1;
  std::uint32_t start_byte = 0;
  std::string type = "int16";
  std::string endian = "little";
  double scale = 1.0;
  std::uint32_t length = 0;
  std::optional<std::uint32_t> sequence_byte;
  std::optional<std::uint32_t> index_byte;
  std::uint32_t index_bits = 32;
  std::optional<std::uint32_t> pulse_counter_byte;
  std::uint32_t pulse_counter_bits = 16;
  static const config::Schema<LayoutSettings>& schema();
};

/// Settings of a `socketcan` source. Plain data.
struct SocketcanSettings {
  std::string interface;
  std::vector<LayoutSettings> layouts;
  bool error_frames = true;
  bool reopen_on_bus_off = true;
  double reconnect_min_s = 0.1;
  double reconnect_max_s = 5.0;
  double flush_period_s = 0.02;
  double rate_check_period_s = 1.0;
  double behind_tolerance = 0.05;
  std::int32_t receive_buffer_bytes = 0;
  static const config::Schema<SocketcanSettings>& schema();
};

/// Settings of a `candump` replay source. Plain data.
struct CandumpSettings {
  std::string file;
  double speed = 1.0;
  bool loop = false;
  std::string interface;  ///< replay only lines of this interface; empty: all
  std::vector<LayoutSettings> layouts;
  double flush_period_s = 0.02;
  static const config::Schema<CandumpSettings>& schema();
};

/// Layouts for the decoder, with streams numbered in order of first appearance (`names`
/// receives the stream names in that order).
std::vector<Layout> to_layouts(const std::vector<LayoutSettings>& s,
                               std::vector<std::string>& names);

}  // namespace vibfuse::can
