// CAN tacho layouts into the tacho decoder: the pulse-counter layout (pulse_counter_byte: a
// counter and the sample index of its last increment) and the pulse-time layout docs/orders.md
// documents (int32 pulse time + index_byte pulse counter). Payloads are written out byte by byte
// (little endian) by the test, never by vibfuse code; the expected speeds come from the shaft
// the test itself simulates.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "vibfuse/can/decoder.hpp"
#include "vibfuse/orders/tacho.hpp"

using namespace vibfuse::can;

namespace {

void put_le(Frame& f, unsigned at, std::uint64_t v, unsigned bytes) {
  for (unsigned i = 0; i < bytes; ++i) f.data[at + i] = static_cast<std::uint8_t>(v >> (8 * i));
}

// Counter in bytes 0..(bits/8 - 1), the sample index of its last increment (int32) in 4..7.
Frame counter_frame(std::uint32_t id, std::uint64_t counter, unsigned bits, std::uint32_t index) {
  Frame f;
  f.id = id;
  f.length = 8;
  put_le(f, 0, counter, bits / 8);
  put_le(f, 4, index, 4);
  return f;
}

Layout counter_layout(unsigned bits) {
  Layout l;
  l.id = 0x302;
  l.type = SampleType::kInt32;
  l.start_byte = 4;
  l.length = 8;
  l.pulse_counter_byte = 0;
  l.pulse_counter_bits = bits;
  return l;
}

struct PulseOut {
  std::array<double, kMaxSamplesPerFrame> v{};
};

}  // namespace

TEST(CanPulseCounter, RepeatsWrapsSkipsAndReverseSteps) {
  FrameDecoder dec({counter_layout(16)});
  PulseOut o;
  const auto feed = [&](std::uint64_t c, std::uint32_t idx) {
    return dec.decode(counter_frame(0x302, c, 16, idx), o.v);
  };
  EXPECT_EQ(feed(65533, 1000).status, DecodeStatus::kNoPulse);  // the reference
  auto d = feed(65534, 2000);
  ASSERT_EQ(d.status, DecodeStatus::kOk);
  EXPECT_EQ(d.first_index, 1);
  EXPECT_EQ(d.count, 1U);
  EXPECT_DOUBLE_EQ(o.v[0], 2000.0);
  EXPECT_EQ(feed(65534, 2000).status, DecodeStatus::kNoPulse);  // no new pulse since
  d = feed(65535, 3000);
  EXPECT_EQ(d.first_index, 2);
  d = feed(0, 4000);  // wraps at 2^16
  ASSERT_EQ(d.status, DecodeStatus::kOk);
  EXPECT_EQ(d.first_index, 3);
  EXPECT_DOUBLE_EQ(o.v[0], 4000.0);
  d = feed(2, 6000);  // pulse 4 was not reported: a one-pulse gap
  ASSERT_EQ(d.status, DecodeStatus::kOk);
  EXPECT_EQ(d.first_index, 5);
  EXPECT_EQ(d.lost_samples, 1);
  EXPECT_EQ(feed(1, 7000).status, DecodeStatus::kReverse);  // counted backwards
  d = feed(2, 8000);  // forward again from the new reference: the stream keeps increasing
  ASSERT_EQ(d.status, DecodeStatus::kOk);
  EXPECT_EQ(d.first_index, 6);

  const auto& c = dec.counters();
  EXPECT_EQ(c.ok.load(), 5U);
  EXPECT_EQ(c.pulse_repeats.load(), 2U);
  EXPECT_EQ(c.pulse_reverse.load(), 1U);
  EXPECT_EQ(c.pulse_wraps.load(), 1U);
  EXPECT_EQ(c.lost_samples.load(), 1U);
  EXPECT_EQ(c.rejected(), 1U);  // the backward step; repeats are the normal report
}

TEST(CanPulseCounter, EightBitCounterWrapsManyTimes) {
  FrameDecoder dec({counter_layout(8)});
  PulseOut o;
  std::int64_t last = -1;
  for (std::uint64_t k = 0; k < 1000; ++k) {
    const auto d = dec.decode(counter_frame(0x302, k, 8, static_cast<std::uint32_t>(100 * k)), o.v);
    if (k == 0) continue;  // the reference
    ASSERT_EQ(d.status, DecodeStatus::kOk) << k;
    EXPECT_EQ(d.first_index, last < 0 ? 1 : last + 1) << k;
    last = d.first_index;
  }
  EXPECT_EQ(last, 999);
  EXPECT_EQ(dec.counters().pulse_wraps.load(), 3U);  // at k = 256, 512, 768
}

TEST(CanPulseCounter, ValidateRejectsInconsistentLayouts) {
  Layout l = counter_layout(16);
  l.index_byte = 2;
  EXPECT_TRUE(FrameDecoder::validate(l).has_value());
  l = counter_layout(16);
  l.samples_per_frame = 2;
  EXPECT_TRUE(FrameDecoder::validate(l).has_value());
  l = counter_layout(12);
  EXPECT_TRUE(FrameDecoder::validate(l).has_value());
  l = counter_layout(32);
  l.start_byte = 2;  // the int32 sample would overlap the 32-bit counter
  EXPECT_TRUE(FrameDecoder::validate(l).has_value());
  EXPECT_FALSE(FrameDecoder::validate(counter_layout(32)).has_value());
}

namespace {

// A shaft at `hz` on a 25.6 kHz sample clock, one pulse per revolution; the DAQ reports
// (counter, sample index of the last pulse) every `report_s`. Returns the decoder after all the
// frames went through the CAN decoder and then the tacho decoder (the daemon's path: the stream's
// values are positions).
struct Chain {
  vibfuse::orders::TachoDecoder tacho;
  std::uint64_t pulses_out = 0;
  std::uint64_t gaps = 0;  // pulses the counter stepped over (unreported)
};

void run_counter_chain(Chain& ch, double hz, double report_s, double seconds, unsigned bits) {
  const double fs = 25600.0;
  FrameDecoder dec({counter_layout(bits)});
  PulseOut o;
  std::vector<vibfuse::orders::Pulse> out(ch.tacho.max_emit());
  const double period = fs / hz;
  const auto reports = static_cast<int>(seconds / report_s);
  std::int64_t last_index = -1;
  for (int r = 0; r < reports; ++r) {
    const double now = r * report_s * fs;
    const auto count = static_cast<std::uint64_t>(std::floor(now / period));  // pulses so far
    const auto last = static_cast<std::uint32_t>(std::llround(static_cast<double>(count) * period));
    const auto d = dec.decode(counter_frame(0x302, count + 40000, bits, last), o.v);
    if (d.status == DecodeStatus::kOk) {
      ch.gaps += static_cast<std::uint64_t>(d.lost_samples);
      // The daemon's TachoLink passes the stream index step: the pulses the counter skipped.
      const std::uint64_t step =
          last_index >= 0 ? static_cast<std::uint64_t>(d.first_index - last_index) : 0;
      last_index = d.first_index;
      ch.pulses_out += ch.tacho.push(o.v[0], out, step);
    }
    ch.tacho.check(now);
  }
}

}  // namespace

TEST(CanPulseCounter, SlowShaftReportedOftenReadsItsSpeed) {
  // 12.5 Hz shaft, reports at 100 Hz: most reports repeat the count.
  Chain ch{vibfuse::orders::TachoDecoder({}, 25600.0)};
  run_counter_chain(ch, 12.5, 0.01, 10.0, 16);
  EXPECT_EQ(ch.tacho.state(), vibfuse::orders::TachoState::ok);
  EXPECT_NEAR(ch.tacho.speed_hz(), 12.5, 12.5 * 0.005);
  EXPECT_EQ(ch.gaps, 0U);
  EXPECT_EQ(ch.tacho.counters().interpolated, 0U);
}

TEST(CanPulseCounter, FastShaftReportedRarelyIsInterpolated) {
  // 150 Hz shaft, reports at 100 Hz: every report skips pulses, which the tacho decoder puts
  // back by interpolation; the 16-bit counter (from 40000, 30000 pulses) wraps on the way.
  Chain ch{vibfuse::orders::TachoDecoder({}, 25600.0)};
  run_counter_chain(ch, 150.0, 0.01, 200.0, 16);
  EXPECT_EQ(ch.tacho.state(), vibfuse::orders::TachoState::ok);
  EXPECT_NEAR(ch.tacho.speed_hz(), 150.0, 150.0 * 0.005);
  EXPECT_GT(ch.gaps, 0U);
  // Every skipped pulse is put back, the first ones too (the step is known, no interval needed).
  EXPECT_EQ(ch.tacho.counters().interpolated, ch.gaps);
  EXPECT_EQ(ch.pulses_out, ch.tacho.counters().accepted);
  EXPECT_EQ(ch.tacho.counters().restarts, 0U);
}

TEST(CanPulseTimes, Int32TimesWithIndexByteAcrossThe32BitWrap) {
  // docs/orders.md's pulse-time layout: pulse counter (uint32, index_byte 0), pulse time int32 in
  // bytes 4-7, which turns negative from 2^31 and wraps at 2^32: position_bits: 32 unwraps it.
  Layout l;
  l.id = 0x301;
  l.type = SampleType::kInt32;
  l.start_byte = 4;
  l.index_byte = 0;
  FrameDecoder dec({l});
  vibfuse::orders::TachoSettings ts;
  ts.position_bits = 32;
  vibfuse::orders::TachoDecoder tacho(ts, 25600.0);
  std::vector<vibfuse::orders::Pulse> out(tacho.max_emit());
  PulseOut o;
  const double period = 25600.0 / 20.0;          // 20 Hz shaft
  const double t0 = 4294967296.0 - 40 * period;  // two seconds before the wrap
  std::uint64_t emitted = 0;
  for (std::uint64_t k = 0; k < 200; ++k) {
    if (k == 100) continue;  // one lost frame: a gap, interpolated
    const double t = t0 + static_cast<double>(k) * period;
    Frame f;
    f.id = 0x301;
    f.length = 8;
    put_le(f, 0, 7000 + k, 4);
    put_le(f, 4, static_cast<std::uint64_t>(std::fmod(t, 4294967296.0)), 4);
    const auto d = dec.decode(f, o.v);
    ASSERT_EQ(d.status, DecodeStatus::kOk) << k;
    EXPECT_EQ(d.first_index, static_cast<std::int64_t>(7000 + k));
    const std::size_t n = tacho.push(o.v[0], out);
    for (std::size_t i = 0; i < n; ++i) {
      EXPECT_NEAR(out[i].position, t - static_cast<double>(n - 1 - i) * period, 1e-6) << k;
    }
    emitted += n;
    tacho.check(t);  // the channel's clock: the same (unwrapped) sample index
  }
  EXPECT_EQ(tacho.state(), vibfuse::orders::TachoState::ok);
  EXPECT_NEAR(tacho.speed_hz(), 20.0, 20.0 * 1e-3);
  EXPECT_EQ(tacho.counters().wraps, 1U);
  EXPECT_EQ(tacho.counters().interpolated, 1U);
  EXPECT_EQ(tacho.counters().backwards, 0U);
  EXPECT_EQ(emitted, 200U);
}
