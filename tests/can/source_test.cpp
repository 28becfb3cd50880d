// The receive loops and plugins on a host without CAN: replay of hand-written candump logs into a
// recording sink and through the `candump` plugin's StreamWriters, settings validation, kernel
// frame conversion against hand-filled structs, error classification, and the socketcan loop's
// behaviour when the socket cannot be opened (no AF_CAN here, or no such interface).
// Over 400 lines: the replay, conversion and error-classification tests share the hand-written
// candump fixtures and recording sink.
#include <gtest/gtest.h>
#include <linux/can.h>
#include <linux/can/error.h>

#include <chrono>
#include <cstring>
#include <fstream>
#include <thread>

#include "vibfuse/acquisition/source.hpp"
#include "vibfuse/can/plugin.hpp"
#include "vibfuse/can/replay.hpp"
#include "vibfuse/can/settings.hpp"
#include "vibfuse/can/socket.hpp"
#include "vibfuse/config/schema.hpp"

using namespace vibfuse::can;
namespace acq = vibfuse::acquisition;
namespace cfg = vibfuse::config;

namespace {

struct Rec {
  std::uint32_t stream;
  std::int64_t first_index;
  std::vector<double> v;
  std::int64_t t_ns;
  std::uint32_t flags;
};

/// Records everything it is given. Single-threaded (test thread or the reader's).
class RecordingSink final : public SampleSink {
 public:
  void samples(std::uint32_t stream, std::int64_t first_index, std::span<const double> v,
               std::int64_t t, std::uint32_t flags) override {
    recs.push_back({stream, first_index, {v.begin(), v.end()}, t, flags});
  }
  void flush() override { ++flushes; }
  std::vector<Rec> recs;
  int flushes = 0;
};

// Polls `done` until it holds or 20 s pass (a bound against hangs on a loaded machine, not a
// speed requirement).
template <class Pred>
bool eventually(Pred done) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (!done()) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return true;
}

std::string write_file(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + "/" + name;
  std::ofstream(path) << text;
  return path;
}

Layout seq_layout() {
  Layout l;
  l.id = 0x100;
  l.samples_per_frame = 2;
  l.sequence_byte = 4;
  return l;
}

// 3 good frames (seq 0, 1, 3: seq 2 lost), a malformed line, an error frame, an unknown id and a
// frame on another interface.
const char* kLog =
    "(100.000000) vcan0 100#0100020000\n"
    "(100.010000) vcan0 100#0300040001\n"
    "(100.015000) vcan0 100#05000\n"
    "(100.020000) vcan0 20000040#0000000000000000\n"
    "(100.025000) vcan0 101#0000\n"
    "(100.030000) vcan0 100#0700080003\n"
    "(100.040000) vcan1 100#0900100004\n";

}  // namespace

TEST(CanReplay, DecodesLogWithGapsAndCountsBadLines) {
  const std::string path = write_file("replay1.log", kLog);
  FrameDecoder dec({seq_layout()});
  RecordingSink sink;
  ReplayCounters c;
  ReplayConfig rc{.file = path, .speed = 0, .interface = "vcan0", .nominal_rate_hz = {100.0}};
  CandumpReplay replay(rc, dec, sink, c);
  std::stop_source stop;
  replay.run(stop.get_token(), /*return_at_end=*/true);
  ASSERT_EQ(sink.recs.size(), 3U);
  EXPECT_EQ(sink.recs[0].first_index, 0);
  EXPECT_EQ(sink.recs[0].v, (std::vector<double>{1, 2}));
  EXPECT_EQ(sink.recs[1].first_index, 2);
  EXPECT_EQ(sink.recs[1].v, (std::vector<double>{3, 4}));
  EXPECT_EQ(sink.recs[2].first_index, 6);  // seq 2 lost: samples 4, 5 missing
  EXPECT_EQ(sink.recs[2].v, (std::vector<double>{7, 8}));
  EXPECT_TRUE(sink.recs[2].flags & acq::kBlockGapBefore);
  EXPECT_TRUE(sink.recs[0].flags & acq::kBlockRestart);
  EXPECT_EQ(c.lines.load(), 7U);
  EXPECT_EQ(c.malformed.load(), 1U);
  EXPECT_EQ(c.other_interface.load(), 1U);
  EXPECT_EQ(c.errors.bus_off.load(), 1U);
  EXPECT_EQ(dec.counters().unknown_id.load(), 1U);
  EXPECT_EQ(dec.counters().lost_samples.load(), 2U);
}

TEST(CanReplay, PacedTimestampsFollowTheLogOverTheSpeed) {
  const std::string path = write_file("replay2.log", kLog);
  FrameDecoder dec({seq_layout()});
  RecordingSink sink;
  ReplayCounters c;
  // 100x: the log's 10 ms and 30 ms become 100 us and 300 us. At 100 Hz a 2-sample frame's
  // first sample is dated 10 ms before its arrival.
  ReplayConfig rc{.file = path, .speed = 100, .nominal_rate_hz = {100.0}};
  CandumpReplay replay(rc, dec, sink, c);
  std::stop_source stop;
  replay.run(stop.get_token(), true);
  ASSERT_GE(sink.recs.size(), 3U);
  EXPECT_EQ(sink.recs[1].t_ns - sink.recs[0].t_ns, 100'000);
  EXPECT_EQ(sink.recs[2].t_ns - sink.recs[0].t_ns, 300'000);
}

TEST(CanReplay, LoopKeepsIndicesIncreasing) {
  const std::string path =
      write_file("replay3.log", "(1.0) vcan0 100#0100020000\n(1.1) vcan0 100#0300040001\n");
  FrameDecoder dec({seq_layout()});
  RecordingSink sink;
  ReplayCounters c;
  ReplayConfig rc{.file = path, .speed = 0, .loop = true, .nominal_rate_hz = {0.0}};
  CandumpReplay replay(rc, dec, sink, c);
  std::stop_source stop;
  std::jthread t([&] {
    // Stop from the sink's thread would race the vector; stop after enough passes instead.
    eventually([&] { return c.passes.load() >= 3; });
    stop.request_stop();
  });
  replay.run(stop.get_token());
  t.join();
  ASSERT_GE(sink.recs.size(), 6U);
  for (std::size_t i = 1; i < sink.recs.size(); ++i) {
    EXPECT_GT(sink.recs[i].first_index, sink.recs[i - 1].first_index) << i;
  }
  EXPECT_TRUE(sink.recs[2].flags & acq::kBlockGapBefore);  // loop boundary is marked
  EXPECT_EQ(dec.counters().backward.load(), 0U);
}

TEST(CanReplay, MissingFileThrowsForTheHostToRetry) {
  FrameDecoder dec({seq_layout()});
  RecordingSink sink;
  ReplayCounters c;
  CandumpReplay replay({.file = "/nonexistent/x.log"}, dec, sink, c);
  std::stop_source stop;
  EXPECT_THROW(replay.run(stop.get_token(), true), std::runtime_error);
}

TEST(CanKernel, FrameConversionMatchesStructLayout) {
  can_frame k{};
  k.can_id = 0x1234567 | CAN_EFF_FLAG;
  k.len = 3;
  k.data[0] = 0xAB;
  k.data[2] = 0xCD;
  Frame f;
  ASSERT_TRUE(frame_from_kernel(reinterpret_cast<const std::uint8_t*>(&k), CAN_MTU, f));
  EXPECT_TRUE(f.extended);
  EXPECT_FALSE(f.fd);
  EXPECT_EQ(f.id, 0x1234567U);
  EXPECT_EQ(f.length, 3);
  EXPECT_EQ(f.data[0], 0xAB);
  EXPECT_EQ(f.data[2], 0xCD);

  canfd_frame kf{};
  kf.can_id = 0x7FF;
  kf.len = 64;
  kf.flags = CANFD_BRS;
  kf.data[63] = 0x5A;
  ASSERT_TRUE(frame_from_kernel(reinterpret_cast<const std::uint8_t*>(&kf), CANFD_MTU, f));
  EXPECT_TRUE(f.fd);
  EXPECT_EQ(f.fd_flags, CANFD_BRS);
  EXPECT_EQ(f.length, 64);
  EXPECT_EQ(f.data[63], 0x5A);
  std::uint8_t back[CANFD_MTU];
  ASSERT_EQ(frame_to_kernel(f, back), CANFD_MTU);
  EXPECT_EQ(std::memcmp(back, &kf, CANFD_MTU), 0);

  kf.len = 65;  // impossible length: rejected, not copied
  EXPECT_FALSE(frame_from_kernel(reinterpret_cast<const std::uint8_t*>(&kf), CANFD_MTU, f));
  EXPECT_FALSE(frame_from_kernel(reinterpret_cast<const std::uint8_t*>(&kf), 10, f));
  k.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
  ASSERT_TRUE(frame_from_kernel(reinterpret_cast<const std::uint8_t*>(&k), CAN_MTU, f));
  EXPECT_TRUE(f.error);
  EXPECT_EQ(f.id, static_cast<std::uint32_t>(CAN_ERR_BUSOFF));
}

TEST(CanKernel, ErrorFramesCountedByClass) {
  Frame f;
  f.error = true;
  f.id = CAN_ERR_CRTL | CAN_ERR_PROT | CAN_ERR_ACK;
  f.length = 8;
  f.data[1] = CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_RX_OVERFLOW;
  ErrorClassCounters c;
  EXPECT_EQ(count_error_frame(f, c),
            static_cast<std::uint32_t>(CAN_ERR_CRTL | CAN_ERR_PROT | CAN_ERR_ACK));
  f.id = CAN_ERR_BUSOFF;
  count_error_frame(f, c);
  EXPECT_EQ(c.controller.load(), 1U);
  EXPECT_EQ(c.protocol.load(), 1U);
  EXPECT_EQ(c.no_ack.load(), 1U);
  EXPECT_EQ(c.error_passive.load(), 1U);
  EXPECT_EQ(c.rx_overflow.load(), 1U);
  EXPECT_EQ(c.bus_off.load(), 1U);
  EXPECT_EQ(c.error_warning.load(), 0U);
}

TEST(CanSocket, UnopenableInterfaceRetriesWithBackoffAndStopsPromptly) {
  FrameDecoder dec({seq_layout()});
  RecordingSink sink;
  ReaderCounters c;
  ReaderConfig rc;
  rc.socket.interface = "vfnone0";  // no such interface (and no AF_CAN on most CI hosts)
  rc.nominal_rate_hz = {100};
  rc.reconnect_min_s = 0.001;
  rc.reconnect_max_s = 0.002;
  std::vector<std::string> logs;
  SocketCanReader reader(rc, dec, sink, c, [&](std::string_view m) { logs.emplace_back(m); });
  std::jthread t([&](std::stop_token st) { reader.run(st); });
  eventually([&] { return c.open_failures.load() >= 3; });
  t.request_stop();
  t.join();
  EXPECT_GE(c.open_failures.load(), 3U);
  EXPECT_EQ(c.connected.load(), 0);
  ASSERT_FALSE(logs.empty());
  EXPECT_NE(logs.front().find("vfnone0"), std::string::npos) << logs.front();
}

TEST(CanSocket, OpenReportsAClearError) {
  std::string err;
  EXPECT_EQ(open_can_socket({.interface = "vfnone0"}, err), -1);
  EXPECT_FALSE(err.empty());
  EXPECT_EQ(open_can_socket({.interface = std::string(40, 'x')}, err), -1);
  EXPECT_NE(err.find("invalid interface"), std::string::npos);
}

namespace {

std::optional<CandumpSettings> parse_candump(const std::string& yaml, cfg::Diagnostics& diag) {
  const YAML::Node n = cfg::load_string(yaml, diag);
  return CandumpSettings::schema().parse(n, cfg::Context{diag, "settings"});
}

}  // namespace

TEST(CanSettings, ValidLayoutsParse) {
  cfg::Diagnostics diag("t.yaml");
  const auto s = parse_candump(
      "file: x.log\nspeed: 2\nlayouts:\n"
      "  - {id: 0x123, stream: piezo, samples_per_frame: 3, sequence_byte: 6}\n"
      "  - {id: 0x18FF0001, extended: true, fd: true, stream: quartz, type: float32,\n"
      "     samples_per_frame: 15, index_byte: 60, endian: big}\n",
      diag);
  ASSERT_TRUE(s) << diag.to_string();
  ASSERT_EQ(s->layouts.size(), 2U);
  EXPECT_EQ(s->layouts[0].id, 0x123U);
  EXPECT_EQ(s->layouts[1].id, 0x18FF0001U);
  std::vector<std::string> names;
  const auto layouts = to_layouts(s->layouts, names);
  EXPECT_EQ(names, (std::vector<std::string>{"piezo", "quartz"}));
  EXPECT_EQ(layouts[1].stream, 1U);
  EXPECT_EQ(layouts[1].type, SampleType::kFloat32);
  EXPECT_EQ(layouts[1].endian, Endian::kBig);
}

TEST(CanSettings, BadLayoutsReportWhereAndWhy) {
  cfg::Diagnostics diag("t.yaml");
  const auto s = parse_candump(
      "file: x.log\nlayouts:\n"
      "  - {id: 0x123, stream: a, samples_per_frame: 5}\n"   // 10 bytes on classic CAN
      "  - {id: 0x124, stream: a}\n"                         // stream fed twice
      "  - {id: 0x125, stream: b, type: int12}\n"            // not a type
      "  - {id: 0x126, stream: c, sampels_per_frame: 1}\n",  // typo
      diag);
  EXPECT_FALSE(s);
  const std::string all = diag.to_string();
  EXPECT_NE(all.find("int12"), std::string::npos) << all;
  EXPECT_NE(all.find("sampels_per_frame"), std::string::npos) << all;
  // Cross-field checks run only when every field parsed, so check them on a second file.
  cfg::Diagnostics d2("t.yaml");
  EXPECT_FALSE(
      parse_candump("file: x.log\nlayouts:\n"
                    "  - {id: 0x123, stream: a, samples_per_frame: 5}\n"
                    "  - {id: 0x124, stream: a}\n",
                    d2));
  const std::string all2 = d2.to_string();
  EXPECT_NE(all2.find("layouts[0]"), std::string::npos) << all2;
  EXPECT_NE(all2.find("beyond the 8-byte classic payload"), std::string::npos) << all2;
  EXPECT_NE(all2.find("layouts[1].stream"), std::string::npos) << all2;
  EXPECT_NE(all2.find("t.yaml:4:"), std::string::npos) << all2;
}

TEST(CanPlugin, CandumpSourceWritesBlocksThroughStreamWriters) {
  const std::string path = write_file("plugin.log", kLog);
  cfg::Diagnostics diag("t.yaml");
  const YAML::Node n = cfg::load_string(
      "file: " + path +
          "\nspeed: 0\ninterface: vcan0\nlayouts:\n"
          "  - {id: 0x100, stream: piezo, samples_per_frame: 2, sequence_byte: 4, scale: 0.5}\n",
      diag);
  const auto& d = candump_source_descriptor();
  EXPECT_EQ(d.type, "candump");
  EXPECT_NE(d.settings_markdown().find("`speed`"), std::string::npos);
  auto plugin = d.create(cfg::RawNode{n, "settings"}, cfg::Context{diag, "settings"});
  ASSERT_TRUE(plugin) << diag.to_string();
  EXPECT_EQ(plugin->stream_names(), (std::vector<std::string>{"piezo"}));

  acq::StreamQueue q(8);
  acq::StreamWriter w(7, acq::StreamBinding{.name = "piezo", .nominal_rate_hz = 100}, q);
  acq::SourceCounters counters;
  acq::SourceMetrics metrics;
  std::stop_source stop;
  acq::SourceContext ctx{.writers = {&w},
                         .stop = stop.get_token(),
                         .counters = &counters,
                         .source_name = "replay",
                         .metrics = &metrics};
  std::jthread t([&] { plugin->run(ctx); });
  std::vector<std::pair<std::int64_t, std::vector<double>>> got;
  std::size_t samples = 0;
  eventually([&] {
    while (auto* b = q.pop()) {
      got.emplace_back(b->first_index,
                       std::vector<double>(b->samples.begin(), b->samples.begin() + b->count));
      samples += b->count;
      q.recycle(b);
    }
    return samples >= 6;
  });
  stop.request_stop();
  t.join();
  // Samples 0..3 (one block: consecutive), then the gap, then 6..7; scale 0.5 applied.
  ASSERT_EQ(got.size(), 2U);
  EXPECT_EQ(got[0].first, 0);
  EXPECT_EQ(got[0].second, (std::vector<double>{0.5, 1.0, 1.5, 2.0}));
  EXPECT_EQ(got[1].first, 6);
  EXPECT_EQ(got[1].second, (std::vector<double>{3.5, 4.0}));
  EXPECT_EQ(counters.gaps.load(), 2U);
  EXPECT_EQ(counters.bad_input.load(), 2U);  // the truncated line and the unknown id
  EXPECT_EQ(counters.errors.load(), 1U);     // the bus-off error frame
  // The labelled series: the one bus-off frame counts under class="bus_off" and nowhere else.
  const auto value = [&](const char* name, acq::MetricLabels l) {
    l.emplace_back("file", path);
    const acq::MetricSeries* s = metrics.find(name, l);
    return s != nullptr ? s->cell.value() : -1.0;
  };
  const char* const kErr = "vibfuse_source_can_error_frames_total";
  EXPECT_EQ(value(kErr, {{"class", "bus_off"}}), 1.0);
  for (const char* cls :
       {"tx_timeout", "lost_arbitration", "controller", "protocol", "transceiver", "no_ack",
        "bus_error", "restarted", "rx_overflow", "error_warning", "error_passive"}) {
    EXPECT_EQ(value(kErr, {{"class", cls}}), 0.0) << cls;
  }
  const char* const kRej = "vibfuse_source_can_rejected_frames_total";
  EXPECT_EQ(value(kRej, {{"reason", "unknown_id"}}), 1.0);
  EXPECT_EQ(value(kRej, {{"reason", "wrong_length"}}), 0.0);
  EXPECT_EQ(value("vibfuse_source_can_decoded_frames_total", {}), 3.0);
  EXPECT_EQ(value("vibfuse_source_can_lost_frames_total", {}), 1.0);  // seq 2
  EXPECT_EQ(value("vibfuse_source_candump_malformed_lines_total", {}), 1.0);
  EXPECT_EQ(value("vibfuse_source_candump_lines_total", {}), 7.0);
  // The file was replayed to its end: not "connected" any more.
  EXPECT_EQ(value("vibfuse_source_connection_state", {}),
            static_cast<double>(acq::ConnectionState::disconnected));
}

TEST(CanPlugin, SocketcanDescriptorValidatesSettings) {
  const auto& d = socketcan_source_descriptor();
  EXPECT_EQ(d.type, "socketcan");
  cfg::Diagnostics diag("t.yaml");
  const YAML::Node n = cfg::load_string("layouts: [{id: 1, stream: s}]\n", diag);
  EXPECT_FALSE(d.create(cfg::RawNode{n, "settings"}, cfg::Context{diag, "settings"}));
  EXPECT_NE(diag.to_string().find("interface"), std::string::npos) << diag.to_string();
}

TEST(CanPlugin, SocketcanRunSurvivesMissingInterfaceAndStops) {
  cfg::Diagnostics diag("t.yaml");
  const YAML::Node n = cfg::load_string(
      "interface: vfnone0\nreconnect_min_s: 0.001\nreconnect_max_s: 0.002\n"
      "layouts: [{id: 0x100, stream: s, samples_per_frame: 4}]\n",
      diag);
  auto plugin = socketcan_source_descriptor().create(cfg::RawNode{n, "settings"},
                                                     cfg::Context{diag, "settings"});
  ASSERT_TRUE(plugin) << diag.to_string();
  acq::StreamQueue q(4);
  acq::StreamWriter w(0, acq::StreamBinding{.name = "s", .nominal_rate_hz = 100}, q);
  acq::SourceCounters counters;
  counters.connected = 1;  // must be cleared by the plugin while it cannot open the socket
  acq::SourceMetrics metrics;
  std::stop_source stop;
  acq::SourceContext ctx{.writers = {&w},
                         .stop = stop.get_token(),
                         .counters = &counters,
                         .source_name = "can-test",
                         .metrics = &metrics};
  std::jthread t([&] { plugin->run(ctx); });
  eventually([&] { return counters.errors.load() >= 3; });
  stop.request_stop();
  t.join();  // returns on stop: a hang here is the failure (ctest timeout)
  EXPECT_GE(counters.errors.load(), 3U);  // failed opens are counted as errors
  EXPECT_EQ(counters.connected.load(), 0);
  EXPECT_EQ(q.pop(), nullptr);
  const auto value = [&](const char* name) {
    const acq::MetricSeries* s = metrics.find(name, {{"interface", "vfnone0"}});
    return s != nullptr ? s->cell.value() : -1.0;
  };
  EXPECT_EQ(value("vibfuse_source_can_interface_up"), 0.0);  // no such interface
  EXPECT_GE(value("vibfuse_source_can_open_failures_total"), 3.0);
  EXPECT_EQ(value("vibfuse_source_connection_state"),
            static_cast<double>(acq::ConnectionState::disconnected));
  EXPECT_EQ(value("vibfuse_source_behind_nominal_rate"), 0.0);  // never opened: no rate window
  EXPECT_EQ(value("vibfuse_source_can_bus_state"), 0.0);        // error_active: nothing reported
}

namespace {
Frame error_frame(std::uint32_t cls, std::uint8_t controller_byte = 0) {
  Frame f;
  f.error = true;
  f.id = cls;
  f.length = 8;
  f.data[1] = controller_byte;
  return f;
}
}  // namespace

// The bus-state machine against linux/can/error.h's constants (not the code's own).
TEST(CanBusState, ErrorFramesMoveTheStateAndRecoveryBringsItBack) {
  using enum BusState;
  EXPECT_EQ(next_bus_state(error_active, error_frame(CAN_ERR_BUSOFF)), bus_off);
  EXPECT_EQ(next_bus_state(error_active, error_frame(CAN_ERR_CRTL, CAN_ERR_CRTL_RX_WARNING)),
            error_warning);
  EXPECT_EQ(next_bus_state(error_warning, error_frame(CAN_ERR_CRTL, CAN_ERR_CRTL_TX_PASSIVE)),
            error_passive);
  // Passive and warning in one byte: the more severe wins.
  EXPECT_EQ(next_bus_state(error_active, error_frame(CAN_ERR_CRTL, CAN_ERR_CRTL_RX_WARNING |
                                                                       CAN_ERR_CRTL_RX_PASSIVE)),
            error_passive);
  EXPECT_EQ(next_bus_state(error_passive, error_frame(CAN_ERR_CRTL, CAN_ERR_CRTL_ACTIVE)),
            error_active);
  EXPECT_EQ(next_bus_state(bus_off, error_frame(CAN_ERR_RESTARTED)), error_active);
  // Bus-off in the same frame as a restart report: bus-off.
  EXPECT_EQ(next_bus_state(error_active, error_frame(CAN_ERR_RESTARTED | CAN_ERR_BUSOFF)), bus_off);
  // Error classes that say nothing about confinement keep the state.
  EXPECT_EQ(next_bus_state(error_passive, error_frame(CAN_ERR_PROT | CAN_ERR_ACK)), error_passive);
  EXPECT_EQ(next_bus_state(error_warning, error_frame(CAN_ERR_CRTL, CAN_ERR_CRTL_RX_OVERFLOW)),
            error_warning);
  // A data frame ends bus-off (the controller is receiving again), not error passive.
  Frame data;
  data.id = 0x100;
  EXPECT_EQ(next_bus_state(bus_off, data), error_active);
  EXPECT_EQ(next_bus_state(error_passive, data), error_passive);
}

// The shipped examples' CAN settings validate (the daemon's own test validates whole files when
// the daemon is built; this one needs only the CAN library).
TEST(CanSettings, ShippedExamplesValidate) {
  for (const char* name : {"can.yaml", "candump-replay.yaml"}) {
    const std::string path = std::string(VIBFUSE_SOURCE_DIR "/config/examples/") + name;
    cfg::Diagnostics diag(path);
    const YAML::Node root = cfg::load_file(path, diag);
    ASSERT_TRUE(diag.ok()) << diag.to_string();
    const YAML::Node src = root["sources"][0];
    const std::string type = src["type"].Scalar();
    const auto* d =
        type == "socketcan" ? &socketcan_source_descriptor() : &candump_source_descriptor();
    EXPECT_EQ(d->type, type) << name;
    auto plugin = d->create(cfg::RawNode{src["settings"], "sources[0].settings"},
                            cfg::Context{diag, "sources[0].settings"});
    ASSERT_TRUE(plugin) << diag.to_string();
    EXPECT_EQ(plugin->stream_names(), (std::vector<std::string>{"de-x-piezo", "de-x-quartz"}));
  }
}
