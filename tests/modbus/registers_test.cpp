// The pure parts of the Modbus plugin: register decoding against encodings made by Python's
// struct module (register_vectors.inc, see gen_register_vectors.py) and hand-derived IEEE-754
// patterns, the block sample-counter bookkeeping, read splitting and the settings schema.
// Over 400 lines: one test per register encoding and per read-splitting rule, all table-driven
// from the same vectors.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "vibfuse/acquisition/modbus/registers.hpp"
#include "vibfuse/acquisition/modbus/settings.hpp"
#include "vibfuse/config/schema.hpp"

namespace mb = vibfuse::acquisition::modbus;
using vibfuse::config::Context;
using vibfuse::config::Diagnostics;

namespace {

struct Vector {
  const char* type;
  const char* order;
  std::vector<std::uint16_t> regs;
  double raw;
};

const std::vector<Vector> kVectors = {
#include "register_vectors.inc"
};

mb::RegisterFormat fmt(mb::DataType t, mb::WordOrder o = mb::WordOrder::ABCD) {
  mb::RegisterFormat f;
  f.type = t;
  f.order = o;
  return f;
}

}  // namespace

TEST(ModbusDecode, MatchesPythonStructForEveryTypeAndOrder) {
  ASSERT_GT(kVectors.size(), 300U);
  for (const auto& v : kVectors) {
    SCOPED_TRACE(std::string(v.type) + " " + v.order + " " + std::to_string(v.raw));
    const auto t = mb::parse_data_type(v.type);
    const auto o = mb::parse_word_order(v.order);
    ASSERT_TRUE(t && o);
    ASSERT_EQ(v.regs.size(), mb::register_count(*t));
    const auto got = mb::decode_raw(*t, *o, v.regs);
    ASSERT_TRUE(got.has_value());
    EXPECT_EQ(*got, v.raw);
    EXPECT_EQ(std::signbit(*got), std::signbit(v.raw));
  }
}

TEST(ModbusDecode, HandDerivedIeee754Patterns) {
  // pi as float32 is 0x40490FDB: exponent 128 -> 2^1, mantissa 1 + 0x490FDB / 2^23, so the value is
  // (2^23 + 0x490FDB) / 2^22 = 13176795 / 4194304.
  const double pi_f = 13176795.0 / 4194304.0;
  const std::vector<std::uint16_t> abcd{0x4049, 0x0FDB};
  const std::vector<std::uint16_t> cdab{0x0FDB, 0x4049};
  const std::vector<std::uint16_t> badc{0x4940, 0xDB0F};
  const std::vector<std::uint16_t> dcba{0xDB0F, 0x4940};
  EXPECT_EQ(*mb::decode_raw(mb::DataType::float32, mb::WordOrder::ABCD, abcd), pi_f);
  EXPECT_EQ(*mb::decode_raw(mb::DataType::float32, mb::WordOrder::CDAB, cdab), pi_f);
  EXPECT_EQ(*mb::decode_raw(mb::DataType::float32, mb::WordOrder::BADC, badc), pi_f);
  EXPECT_EQ(*mb::decode_raw(mb::DataType::float32, mb::WordOrder::DCBA, dcba), pi_f);
  // 0xC0200000: sign 1, exponent 128, mantissa 1.25 -> -2.5.
  const std::vector<std::uint16_t> m25{0xC020, 0x0000};
  EXPECT_EQ(*mb::decode_raw(mb::DataType::float32, mb::WordOrder::ABCD, m25), -2.5);
  // Smallest subnormal 0x00000001 = 2^-149.
  const std::vector<std::uint16_t> tiny{0x0000, 0x0001};
  EXPECT_EQ(*mb::decode_raw(mb::DataType::float32, mb::WordOrder::ABCD, tiny),
            std::ldexp(1.0, -149));
  // Two's complement: 0xFFFE = -2 as int16, 65534 as uint16; 0xFFFFFFFE = -2 / 4294967294.
  const std::vector<std::uint16_t> m2{0xFFFE};
  EXPECT_EQ(*mb::decode_raw(mb::DataType::int16, mb::WordOrder::ABCD, m2), -2.0);
  EXPECT_EQ(*mb::decode_raw(mb::DataType::uint16, mb::WordOrder::ABCD, m2), 65534.0);
  // BADC/DCBA swap the bytes of a 16-bit value: 0xFEFF read swapped is 0xFFFE.
  const std::vector<std::uint16_t> m2s{0xFEFF};
  EXPECT_EQ(*mb::decode_raw(mb::DataType::int16, mb::WordOrder::DCBA, m2s), -2.0);
  const std::vector<std::uint16_t> m2l{0xFFFF, 0xFFFE};
  EXPECT_EQ(*mb::decode_raw(mb::DataType::int32, mb::WordOrder::ABCD, m2l), -2.0);
  EXPECT_EQ(*mb::decode_raw(mb::DataType::uint32, mb::WordOrder::ABCD, m2l), 4294967294.0);
}

TEST(ModbusDecode, ScaleAndOffset) {
  auto f = fmt(mb::DataType::int16);
  f.scale = 0.01;
  f.offset = -5.0;
  const std::vector<std::uint16_t> r{0x04D2};  // 1234
  double v = 0;
  ASSERT_EQ(mb::decode(f, r, v), mb::DecodeStatus::ok);
  EXPECT_DOUBLE_EQ(v, 1234 * 0.01 - 5.0);
}

TEST(ModbusDecode, RejectsNanInfinityOverflowAndOutOfRange) {
  double v = 42.0;
  const auto f = fmt(mb::DataType::float32);
  const std::vector<std::uint16_t> qnan{0x7FC0, 0x0000}, snan{0x7F80, 0x0001}, pinf{0x7F80, 0x0000},
      ninf{0xFF80, 0x0000}, fmax{0x7F7F, 0xFFFF};
  EXPECT_EQ(mb::decode(f, qnan, v), mb::DecodeStatus::not_finite);
  EXPECT_EQ(mb::decode(f, snan, v), mb::DecodeStatus::not_finite);
  EXPECT_EQ(mb::decode(f, pinf, v), mb::DecodeStatus::not_finite);
  EXPECT_EQ(mb::decode(f, ninf, v), mb::DecodeStatus::not_finite);
  EXPECT_EQ(v, 42.0) << "a rejected value must not be written out";
  auto big = f;
  big.scale = 1e300;  // float32 max (3.4e38) * 1e300 overflows double
  EXPECT_EQ(mb::decode(big, fmax, v), mb::DecodeStatus::not_finite);
  auto ranged = fmt(mb::DataType::uint16);
  ranged.valid_min = 10;
  ranged.valid_max = 20;
  const std::vector<std::uint16_t> nine{9}, ten{10}, twenty{20}, twentyone{21};
  EXPECT_EQ(mb::decode(ranged, nine, v), mb::DecodeStatus::out_of_range);
  EXPECT_EQ(mb::decode(ranged, twentyone, v), mb::DecodeStatus::out_of_range);
  EXPECT_EQ(mb::decode(ranged, ten, v), mb::DecodeStatus::ok);
  EXPECT_EQ(mb::decode(ranged, twenty, v), mb::DecodeStatus::ok);
  auto nan_bound = ranged;  // found by fuzz_registers: a NaN bound must reject, not accept
  nan_bound.valid_min = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(mb::decode(nan_bound, ten, v), mb::DecodeStatus::out_of_range);
  const std::vector<std::uint16_t> one{0x3F80};
  EXPECT_EQ(mb::decode(f, one, v), mb::DecodeStatus::short_input);
  EXPECT_EQ(mb::decode(f, std::span<const std::uint16_t>(), v), mb::DecodeStatus::short_input);
}

TEST(ModbusDecode, ManyCountsRejectionsAndZeroesThem) {
  // 1.0, NaN, -2.5, +inf, then half a value.
  const std::vector<std::uint16_t> regs{0x3F80, 0x0000, 0x7FC0, 0x0000, 0xC020,
                                        0x0000, 0x7F80, 0x0000, 0x4000};
  std::vector<double> out(5, 99.0);
  bool valid[5] = {};
  mb::DecodeCounters c;
  const auto n = mb::decode_many(fmt(mb::DataType::float32), regs, out, valid, c);
  EXPECT_EQ(n, 2U);
  EXPECT_EQ(c.accepted, 2U);
  EXPECT_EQ(c.not_finite, 2U);
  EXPECT_EQ(c.short_input, 1U);
  EXPECT_EQ(c.rejected(), 3U);
  EXPECT_TRUE(valid[0]);
  EXPECT_FALSE(valid[1]);
  EXPECT_TRUE(valid[2]);
  EXPECT_FALSE(valid[3]);
  EXPECT_FALSE(valid[4]);
  EXPECT_EQ(out[0], 1.0);
  EXPECT_EQ(out[1], 0.0);
  EXPECT_EQ(out[2], -2.5);
  EXPECT_EQ(out[3], 0.0);
}

TEST(ModbusDecode, NamesRoundTrip) {
  for (const char* n : {"int16", "uint16", "int32", "uint32", "float32"}) {
    EXPECT_EQ(mb::to_string(*mb::parse_data_type(n)), n);
  }
  for (const char* n : {"ABCD", "CDAB", "BADC", "DCBA"}) {
    EXPECT_EQ(mb::to_string(*mb::parse_word_order(n)), n);
  }
  EXPECT_FALSE(mb::parse_data_type("float64"));
  EXPECT_FALSE(mb::parse_word_order("abcd"));
}

TEST(ModbusBlockCounter, FirstReadNewSamplesLossAndRepeat) {
  mb::BlockCounterTracker t(16, 64);
  auto u = t.update(1000);
  EXPECT_EQ(u.count, 64U);  // slots hold samples 936..999
  EXPECT_EQ(u.first_slot, 0U);
  EXPECT_EQ(u.first_index, 936);
  u = t.update(1010);  // 10 new: samples 1000..1009 in slots 54..63
  EXPECT_EQ(u.count, 10U);
  EXPECT_EQ(u.first_slot, 54U);
  EXPECT_EQ(u.first_index, 1000);
  EXPECT_EQ(u.lost, 0U);
  u = t.update(1010);
  EXPECT_TRUE(u.repeated);
  EXPECT_EQ(u.count, 0U);
  u = t.update(1200);  // 190 new, only the latest 64 (1136..1199) still in the window
  EXPECT_EQ(u.count, 64U);
  EXPECT_EQ(u.first_slot, 0U);
  EXPECT_EQ(u.lost, 126U);
  EXPECT_EQ(u.first_index, 1136);
  EXPECT_EQ(t.next_index(), 1200);
}

TEST(ModbusBlockCounter, YoungDeviceWithPartlyFilledWindow) {
  mb::BlockCounterTracker t(32, 64);
  const auto u = t.update(10);  // samples 0..9 in slots 54..63
  EXPECT_EQ(u.count, 10U);
  EXPECT_EQ(u.first_slot, 54U);
  EXPECT_EQ(u.first_index, 0);
}

TEST(ModbusBlockCounter, WrapsAt16Bits) {
  mb::BlockCounterTracker t(16, 64);
  t.update(65530);
  const auto u = t.update(6);  // 65530 -> 65536+6: 12 new samples
  EXPECT_FALSE(u.restart);
  EXPECT_EQ(u.count, 12U);
  EXPECT_EQ(u.first_index, 65530);
  EXPECT_EQ(t.next_index(), 65542);
}

TEST(ModbusBlockCounter, BackwardsIsARestart) {
  mb::BlockCounterTracker t(32, 64);
  t.update(5000);
  const auto u = t.update(10);
  EXPECT_TRUE(u.restart);
  EXPECT_EQ(u.count, 10U);
  EXPECT_EQ(u.first_slot, 54U);
  EXPECT_EQ(u.first_index, 5000);  // continues after the last delivered sample
  EXPECT_EQ(t.next_index(), 5010);
}

TEST(ModbusBlockCounter, ElapsedTimeResolvesLongOutageWrap) {
  mb::BlockCounterTracker t(16, 64);
  t.update(1000);
  // 65536 + 100 samples elapsed: the raw counter moved by only 100.
  const auto u = t.update(1100, 65636.0);
  EXPECT_FALSE(u.restart);
  EXPECT_EQ(u.lost, 65636U - 64U);
  EXPECT_EQ(u.first_index, 1000 + 65636 - 64);
}

TEST(ModbusPlan, SplitsAtLimitWithoutCuttingValues) {
  auto r = mb::split_reads(mb::RegisterFunction::holding, 0, 300, 125, 2);
  ASSERT_EQ(r.size(), 3U);
  EXPECT_EQ(r[0].count, 124);
  EXPECT_EQ(r[1].address, 124);
  EXPECT_EQ(r[1].count, 124);
  EXPECT_EQ(r[2].address, 248);
  EXPECT_EQ(r[2].count, 52);
  EXPECT_EQ(r[2].buffer_offset, 248U);
  r = mb::split_reads(mb::RegisterFunction::input, 10, 251, 125, 1);
  ASSERT_EQ(r.size(), 3U);
  EXPECT_EQ(r[0].count, 125);
  EXPECT_EQ(r[2].count, 1);
  EXPECT_EQ(r[2].function, mb::RegisterFunction::input);
  r = mb::split_reads(mb::RegisterFunction::holding, 0, 4, 1, 2);  // device takes 1 at a time
  EXPECT_EQ(r.size(), 4U);
}

namespace {

std::optional<mb::ModbusSettings> parse(const std::string& yaml, Diagnostics& d) {
  const auto node = vibfuse::config::load_string(yaml, d);
  return mb::ModbusSettings::schema().parse(node, Context{d, "settings"});
}

bool has_error(const Diagnostics& d, const std::string& key, const std::string& text) {
  for (const auto& i : d.items()) {
    if (i.key_path == key && i.message.find(text) != std::string::npos) return true;
  }
  return false;
}

}  // namespace

TEST(ModbusSettings, BlockPlanWithAdjacentCounterIsVerifiedWhenSplit) {
  Diagnostics d;
  const auto s = parse(R"(
transport: tcp
host: 127.0.0.1
streams:
  - {name: a, address: 1002, type: float32, order: CDAB,
     block: {counter_address: 1000, counter_type: uint32, samples: 64}}
  - {name: b, address: 2002, type: int16, block: {counter_address: 2066, samples: 64}}
)",
                       d);
  ASSERT_TRUE(s) << d.to_string();
  const auto plans = mb::compile_plans(*s);
  ASSERT_EQ(plans.size(), 2U);
  // a: 2 counter + 128 window registers from 1000: 125 + 5, counter first, re-read last.
  EXPECT_EQ(plans[0].buffer_registers, 130U);
  EXPECT_EQ(plans[0].counter_offset, 0U);
  EXPECT_EQ(plans[0].samples_offset, 2U);
  ASSERT_EQ(plans[0].requests.size(), 2U);
  EXPECT_EQ(plans[0].requests[0].address, 1000);
  EXPECT_TRUE(plans[0].verify_counter);
  EXPECT_EQ(plans[0].counter_request.address, 1000);
  EXPECT_EQ(plans[0].counter_request.count, 2);
  // b: window 2002..2065 then the uint16 counter: one request of 65 registers.
  ASSERT_EQ(plans[1].requests.size(), 1U);
  EXPECT_EQ(plans[1].requests[0].address, 2002);
  EXPECT_EQ(plans[1].requests[0].count, 65);
  EXPECT_EQ(plans[1].counter_offset, 64U);
  EXPECT_EQ(plans[1].samples_offset, 0U);
  EXPECT_FALSE(plans[1].verify_counter);
}

// A tacho pulse counter (docs/orders.md): counter and the sample index of its last increment in
// one read, flagged for the PulseCounter path; a window of more than one sample is refused.
TEST(ModbusSettings, PulseCounterBlockIsOneReadOfCounterAndIndex) {
  Diagnostics d;
  const auto s = parse(R"(
transport: tcp
host: 127.0.0.1
streams:
  - {name: kp, address: 5001, type: uint32,
     block: {counter_address: 5000, counter_type: uint16, samples: 1, counts: pulses}}
  - {name: kt, address: 5102, type: uint32, block: {counter_address: 5100, counter_type: uint32, samples: 8}}
)",
                       d);
  ASSERT_TRUE(s) << d.to_string();
  const auto plans = mb::compile_plans(*s);
  ASSERT_EQ(plans.size(), 2U);
  EXPECT_TRUE(plans[0].pulse_counter);
  EXPECT_TRUE(plans[0].block_mode);
  ASSERT_EQ(plans[0].requests.size(), 1U);
  EXPECT_EQ(plans[0].requests[0].address, 5000);
  EXPECT_EQ(plans[0].requests[0].count, 3);
  EXPECT_EQ(plans[0].counter_offset, 0U);
  EXPECT_EQ(plans[0].samples_offset, 1U);
  EXPECT_EQ(plans[0].counter_bits, 16U);
  EXPECT_FALSE(plans[1].pulse_counter);  // a pulse-time block counts samples (pulses) as usual

  Diagnostics d2;
  EXPECT_FALSE(parse(R"(
transport: tcp
host: 127.0.0.1
streams:
  - {name: kp, address: 5001, type: uint32,
     block: {counter_address: 5000, samples: 4, counts: pulses}}
)",
                     d2));
  EXPECT_TRUE(has_error(d2, "settings.streams[0].block.samples", "must be 1 with counts: pulses"))
      << d2.to_string();
}

TEST(ModbusSettings, RejectsUnknownKeysAndTransportMismatch) {
  Diagnostics d;
  EXPECT_FALSE(parse(R"(
transport: tcp
host: plc1
streams:
  - {name: a, address: 0, type: float32, scale_factor: 2}
)",
                     d));
  EXPECT_TRUE(has_error(d, "settings.streams[0].scale_factor", "unknown key")) << d.to_string();
  for (const auto& i : d.items()) EXPECT_EQ(i.mark.line, 5) << i.to_string();
  // Cross-field rules run once every key parsed.
  Diagnostics d2;
  EXPECT_FALSE(parse(R"(
transport: tcp
baud: 9600
streams:
  - {name: a, address: 0, type: float32}
)",
                     d2));
  EXPECT_TRUE(has_error(d2, "settings.host", "required for transport tcp")) << d2.to_string();
  EXPECT_TRUE(has_error(d2, "settings.baud", "only valid for transport rtu")) << d2.to_string();
}

TEST(ModbusSettings, RejectsBadRangesAndOverlaps) {
  Diagnostics d;
  EXPECT_FALSE(parse(R"(
transport: rtu
device: /dev/ttyUSB0
parity: X
unit_id: 0
max_registers_per_request: 126
streams:
  - {name: a, address: 65535, type: float32}
  - {name: a, address: 10, type: int16, block: {counter_address: 12, samples: 4}}
)",
                     d));
  EXPECT_TRUE(has_error(d, "settings.parity", "not one of")) << d.to_string();
  EXPECT_TRUE(has_error(d, "settings.max_registers_per_request", "<= 125")) << d.to_string();
  EXPECT_TRUE(has_error(d, "settings.streams[0].address", "past address 65535")) << d.to_string();
  EXPECT_TRUE(has_error(d, "settings.streams[1].block.counter_address", "overlaps"))
      << d.to_string();
  Diagnostics d2;
  EXPECT_FALSE(parse(R"(
transport: rtu
device: /dev/ttyUSB0
unit_id: 0
streams:
  - {name: a, address: 0}
  - {name: a, address: 2}
)",
                     d2));
  EXPECT_TRUE(has_error(d2, "settings.unit_id", "1..247")) << d2.to_string();
  EXPECT_TRUE(has_error(d2, "settings.streams[1].name", "duplicate")) << d2.to_string();
}

namespace {

std::vector<std::string> keys_of(const std::string& markdown) {
  std::vector<std::string> keys;
  for (std::size_t at = 0; (at = markdown.find("\n| `", at)) != std::string::npos;) {
    at += 4;
    keys.push_back(markdown.substr(at, markdown.find('`', at) - at));
  }
  return keys;
}

}  // namespace

TEST(ModbusDocs, DocumentEverySetting) {
  std::ifstream in(std::string(VIBFUSE_SOURCE_DIR) + "/docs/modbus.md");
  ASSERT_TRUE(in) << "docs/modbus.md missing";
  std::ostringstream text;
  text << in.rdbuf();
  const std::string doc = text.str();
  std::size_t n = 0;
  for (const auto& md :
       {mb::ModbusSettings::schema().markdown(), mb::StreamSettings::schema().markdown(),
        mb::BlockSettings::schema().markdown()}) {
    for (const auto& k : keys_of(md)) {
      ++n;
      EXPECT_NE(doc.find("| `" + k + "` |"), std::string::npos) << "undocumented key " << k;
    }
  }
  EXPECT_EQ(n, 17U + 11U + 5U);
}

TEST(ModbusExamples, ModbusSourcesInExampleConfigsValidate) {
  int sources = 0;
  for (const char* file : {"modbus-tcp.yaml", "modbus-rtu.yaml"}) {
    SCOPED_TRACE(file);
    Diagnostics d(file);
    const auto root =
        vibfuse::config::load_file(std::string(VIBFUSE_SOURCE_DIR) + "/config/examples/" + file, d);
    ASSERT_TRUE(d.ok()) << d.to_string();
    std::vector<std::string> declared;
    for (const auto& s : root["streams"]) declared.push_back(s["name"].as<std::string>());
    for (const auto& src : root["sources"]) {
      if (src["type"].as<std::string>() != "modbus") continue;
      ++sources;
      const auto s = mb::ModbusSettings::schema().parse(src["settings"], Context{d, "settings"});
      ASSERT_TRUE(s) << d.to_string();
      for (const auto& st : s->streams) {
        EXPECT_NE(std::find(declared.begin(), declared.end(), st.name), declared.end()) << st.name;
        if (!st.block) {
          // Plain mode: the stream's rate must be the poll rate (its indices count polls).
          for (const auto& decl : root["streams"]) {
            if (decl["name"].as<std::string>() == st.name) {
              EXPECT_NEAR(decl["rate_hz"].as<double>() * st.poll_period_s, 1.0, 1e-9) << st.name;
            }
          }
        }
      }
    }
  }
  EXPECT_EQ(sources, 3);
}
