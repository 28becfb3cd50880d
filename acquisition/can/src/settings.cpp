#include "vibfuse/can/settings.hpp"

#include <algorithm>

namespace vibfuse::can {
namespace {

Layout to_layout(const LayoutSettings& s, std::uint32_t stream) {
  Layout l;
  l.id = s.id;
  l.extended = s.extended;
  l.fd = s.fd;
  l.stream = stream;
  l.samples_per_frame = s.samples_per_frame;
  l.start_byte = s.start_byte;
  l.type = s.type == "int24"     ? SampleType::kInt24
           : s.type == "int32"   ? SampleType::kInt32
           : s.type == "float32" ? SampleType::kFloat32
                                 : SampleType::kInt16;
  l.endian = s.endian == "big" ? Endian::kBig : Endian::kLittle;
  l.scale = s.scale;
  l.length = s.length;
  l.sequence_byte = s.sequence_byte;
  l.index_byte = s.index_byte;
  l.index_bits = s.index_bits;
  l.pulse_counter_byte = s.pulse_counter_byte;
  l.pulse_counter_bits = s.pulse_counter_bits;
  return l;
}

// Layout rules that need more than one field, and ids/streams unique across the list.
void check_layouts(const std::vector<LayoutSettings>& layouts, const YAML::Node& map,
                   const config::Context& c) {
  const YAML::Node list = map["layouts"];
  std::vector<std::string> names;
  for (std::size_t i = 0; i < layouts.size(); ++i) {
    const auto& s = layouts[i];
    const YAML::Node at = list && list.IsSequence() && i < list.size() ? list[i] : map;
    const auto ci = c.child("layouts").index(i);
    if (auto err = FrameDecoder::validate(to_layout(s, 0))) ci.error(at, *err);
    for (std::size_t j = 0; j < i; ++j) {
      if (layouts[j].id == s.id && layouts[j].extended == s.extended) {
        ci.child("id").error(at,
                             "CAN id already has a layout (layouts[" + std::to_string(j) + "])");
      }
      if (layouts[j].stream == s.stream) {
        ci.child("stream").error(at, "stream '" + s.stream + "' is already fed by layouts[" +
                                         std::to_string(j) + "] (one CAN id per stream)");
      }
    }
  }
  if (layouts.empty()) c.child("layouts").error(map, "at least one layout is required");
}

}  // namespace

const config::Schema<LayoutSettings>& LayoutSettings::schema() {
  static const auto s = [] {
    config::Schema<LayoutSettings> sc("CAN frame layout");
    sc.field("id", &LayoutSettings::id,
             {.doc = "CAN identifier (0x123 hex accepted).", .required = true})
        .field("extended", &LayoutSettings::extended, {.doc = "29-bit identifier."})
        .field("fd", &LayoutSettings::fd, {.doc = "Frames are CAN FD (payload up to 64 bytes)."})
        .field("stream", &LayoutSettings::stream,
               {.doc = "Name of the stream the samples feed.", .required = true})
        .field("samples_per_frame", &LayoutSettings::samples_per_frame,
               {.doc = "Samples in each frame.", .min = 1, .max = kMaxSamplesPerFrame})
        .field("start_byte", &LayoutSettings::start_byte,
               {.doc = "Offset of the first sample in the payload, bytes.", .max = 63})
        .field("type", &LayoutSettings::type,
               {.doc = "Sample encoding.", .choices = {"int16", "int24", "int32", "float32"}})
        .field("endian", &LayoutSettings::endian,
               {.doc = "Byte order of samples and index field.", .choices = {"little", "big"}})
        .field("scale", &LayoutSettings::scale,
               {.doc = "Raw units (the stream calibration's input, e.g. V or g) per LSB."})
        .field("length", &LayoutSettings::length,
               {.doc = "Exact payload length of a valid frame, bytes; 0: the smallest that holds "
                       "the fields.",
                .max = 64})
        .field(
            "sequence_byte", &LayoutSettings::sequence_byte,
            {.doc = "Byte holding a frame counter (mod 256); lost frames become gaps.", .max = 63})
        .field("index_byte", &LayoutSettings::index_byte,
               {.doc = "Offset of an unsigned field holding the first sample's index.", .max = 62})
        .field("index_bits", &LayoutSettings::index_bits,
               {.doc = "Width of the index field: 16 or 32 bits."})
        .field(
            "pulse_counter_byte", &LayoutSettings::pulse_counter_byte,
            {.doc = "Tacho pulse counter (unsigned) at this offset: the one sample is the sample "
                    "index of its last increment (docs/orders.md).",
             .max = 63})
        .field("pulse_counter_bits", &LayoutSettings::pulse_counter_bits,
               {.doc = "Width of the pulse counter: 8, 16 or 32 bits."});
    return sc;
  }();
  return s;
}

const config::Schema<SocketcanSettings>& SocketcanSettings::schema() {
  static const auto s = [] {
    config::Schema<SocketcanSettings> sc("socketcan settings");
    sc.field("interface", &SocketcanSettings::interface,
             {.doc = "SocketCAN interface name (can0, vcan0).", .required = true})
        .field("layouts", &SocketcanSettings::layouts,
               {.doc = "Frame layouts, one per CAN id.", .required = true})
        .field("error_frames", &SocketcanSettings::error_frames,
               {.doc = "Receive and count controller error frames."})
        .field("reopen_on_bus_off", &SocketcanSettings::reopen_on_bus_off,
               {.doc = "Close and reopen the socket (with backoff) when the controller reports "
                       "bus-off."})
        .field("reconnect_min_s", &SocketcanSettings::reconnect_min_s,
               {.doc = "First reopen delay, s.", .positive = true})
        .field("reconnect_max_s", &SocketcanSettings::reconnect_max_s,
               {.doc = "Largest reopen delay (doubling backoff), s.", .positive = true})
        .field("flush_period_s", &SocketcanSettings::flush_period_s,
               {.doc = "Partial blocks are published at least this often, s.",
                .min = 0.001,
                .max = 1.0})
        .field("rate_check_period_s", &SocketcanSettings::rate_check_period_s,
               {.doc = "Window of the falling-behind check, s.", .min = 0.1})
        .field("behind_tolerance", &SocketcanSettings::behind_tolerance,
               {.doc = "Input is behind when it delivers less than (1 - this) x the nominal rate.",
                .min = 0.0,
                .max = 0.9})
        .field("receive_buffer_bytes", &SocketcanSettings::receive_buffer_bytes,
               {.doc = "SO_RCVBUF of the socket, bytes; 0 keeps the system default.", .min = 0})
        .check([](const SocketcanSettings& v, const YAML::Node& map, const config::Context& c) {
          check_layouts(v.layouts, map, c);
          if (v.reconnect_max_s < v.reconnect_min_s) {
            c.child("reconnect_max_s").error(map, "must be >= reconnect_min_s");
          }
        });
    return sc;
  }();
  return s;
}

const config::Schema<CandumpSettings>& CandumpSettings::schema() {
  static const auto s = [] {
    config::Schema<CandumpSettings> sc("candump settings");
    sc.field("file", &CandumpSettings::file,
             {.doc = "`candump -l` log file to replay.", .required = true})
        .field("speed", &CandumpSettings::speed,
               {.doc = "Replay speed factor (1 = real time, 10 = ten times faster); 0 replays as "
                       "fast as the queues take it.",
                .min = 0.0})
        .field("loop", &CandumpSettings::loop, {.doc = "Start again at the end of the file."})
        .field("interface", &CandumpSettings::interface,
               {.doc = "Replay only lines of this interface; empty: all lines."})
        .field("layouts", &CandumpSettings::layouts,
               {.doc = "Frame layouts, one per CAN id (as for socketcan).", .required = true})
        .field("flush_period_s", &CandumpSettings::flush_period_s,
               {.doc = "Partial blocks are published at least this often, s.",
                .min = 0.001,
                .max = 1.0})
        .check([](const CandumpSettings& v, const YAML::Node& map, const config::Context& c) {
          check_layouts(v.layouts, map, c);
        });
    return sc;
  }();
  return s;
}

std::vector<Layout> to_layouts(const std::vector<LayoutSettings>& s,
                               std::vector<std::string>& names) {
  std::vector<Layout> out;
  names.clear();
  for (const auto& ls : s) {
    auto it = std::find(names.begin(), names.end(), ls.stream);
    if (it == names.end()) {
      names.push_back(ls.stream);
      it = names.end() - 1;
    }
    out.push_back(to_layout(ls, static_cast<std::uint32_t>(it - names.begin())));
  }
  return out;
}

}  // namespace vibfuse::can
