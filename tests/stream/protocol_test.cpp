// Framing tests against byte sequences written by hand from docs/streaming.md (not produced by
// the encoder), so a mistake shared by encoder and decoder cannot pass.
#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

#include "vibfuse/stream/protocol.hpp"

using namespace vibfuse::stream;

namespace {

// A DATA message for channel 2, flags 0x101, 25600 Hz, first index 1000, time 0x0102030405060708
// ns, 2 samples {1.5, -2.0}, dropped 7 -- spelled out byte by byte from the documented layout.
const std::vector<std::uint8_t> kDataBytes = {
    'V',  'F',  'W',  'S',  1, 3, 0,    0,     // magic, version 1, type 3 (DATA), reserved
    48,   0,    0,    0,                       // payload length 40 + 2*4
    2,    0,    0,    0,                       // channel 2
    0x01, 0x01, 0,    0,                       // flags 0x101
    0,    0,    0,    0,    0, 0, 0xD9, 0x40,  // 25600.0 = 0x40D9000000000000
    0xE8, 0x03, 0,    0,    0, 0, 0,    0,     // first index 1000
    8,    7,    6,    5,    4, 3, 2,    1,     // time_ns 0x0102030405060708
    2,    0,    0,    0,                       // count 2
    7,    0,    0,    0,                       // dropped 7
    0,    0,    0xC0, 0x3F,                    // 1.5f = 0x3FC00000
    0,    0,    0,    0xC0,                    // -2.0f = 0xC0000000
};

}  // namespace

TEST(Protocol, EncodesDataExactlyAsDocumented) {
  DataHeader h;
  h.channel = 2;
  h.flags = 0x101;
  h.fs_hz = 25600.0;
  h.first_index = 1000;
  h.time_ns = 0x0102030405060708;
  h.dropped = 7;
  const std::vector<double> samples = {1.5, -2.0};
  h.count = 2;
  std::vector<std::uint8_t> out(data_message_bytes(2));
  encode_data(out, h, samples);
  EXPECT_EQ(out, kDataBytes);
}

TEST(Protocol, DecodesDocumentedDataBytes) {
  const auto hdr = decode_header(kDataBytes);
  ASSERT_TRUE(hdr);
  EXPECT_EQ(hdr->type, MsgType::kData);
  EXPECT_EQ(hdr->payload_bytes, 48U);
  std::vector<float> s;
  const auto d = decode_data(std::span(kDataBytes).subspan(kHeaderBytes), s);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->channel, 2U);
  EXPECT_EQ(d->flags, 0x101U);
  EXPECT_EQ(d->fs_hz, 25600.0);
  EXPECT_EQ(d->first_index, 1000);
  EXPECT_EQ(d->time_ns, 0x0102030405060708);
  EXPECT_EQ(d->count, 2U);
  EXPECT_EQ(d->dropped, 7U);
  ASSERT_EQ(s.size(), 2U);
  EXPECT_EQ(s[0], 1.5F);
  EXPECT_EQ(s[1], -2.0F);
}

TEST(Protocol, RejectsBadMagicVersionAndSizes) {
  auto bad = kDataBytes;
  bad[0] = 'X';
  EXPECT_FALSE(decode_header(bad));
  bad = kDataBytes;
  bad[4] = 2;  // unknown version
  EXPECT_FALSE(decode_header(bad));
  EXPECT_FALSE(decode_header(std::span(kDataBytes).first(11)));
  std::vector<float> s;
  // Payload one byte short of what `count` announces.
  EXPECT_FALSE(decode_data(std::span(kDataBytes).subspan(kHeaderBytes, 47), s));
  EXPECT_FALSE(decode_data(std::span(kDataBytes).subspan(kHeaderBytes, 20), s));
}

TEST(Protocol, SubscribeBytesAsDocumented) {
  // Two names "x" and "yz": u32 count, then u16 length + bytes each.
  const std::vector<std::uint8_t> expected = {'V', 'F', 'W', 'S', 1, 2, 0,   0, 11, 0,   0,  0,
                                              2,   0,   0,   0,   1, 0, 'x', 2, 0,  'y', 'z'};
  EXPECT_EQ(encode_subscribe({"x", "yz"}), expected);
  const auto names = decode_subscribe(std::span(expected).subspan(kHeaderBytes));
  ASSERT_TRUE(names);
  EXPECT_EQ(*names, (std::vector<std::string>{"x", "yz"}));
  // A name length running past the end is rejected, and so is trailing garbage.
  std::vector<std::uint8_t> bad(expected.begin() + kHeaderBytes, expected.end());
  bad[8] = 9;
  EXPECT_FALSE(decode_subscribe(bad));
  std::vector<std::uint8_t> trailing(expected.begin() + kHeaderBytes, expected.end());
  trailing.push_back(0);
  EXPECT_FALSE(decode_subscribe(trailing));
  // A huge count with no entries must not be believed (no giant allocation).
  const std::vector<std::uint8_t> huge = {0xFF, 0xFF, 0xFF, 0xFF};
  EXPECT_FALSE(decode_subscribe(huge));
}

TEST(Protocol, HelloRoundTripAndLayout) {
  Hello h;
  h.max_block_samples = 512;
  h.channels = {{4, 1000.0, "ab"}};
  const auto bytes = encode_hello(h);
  const std::vector<std::uint8_t> expected = {
      'V', 'F', 'W', 'S', 1, 1,    0,    0,    24, 0, 0, 0,  // header, payload 4+4+4+8+2+2
      0,   2,   0,   0,                                      // max block samples 512
      1,   0,   0,   0,                                      // one channel
      4,   0,   0,   0,                                      // id 4
      0,   0,   0,   0,   0, 0x40, 0x8F, 0x40,               // 1000.0 = 0x408F400000000000
      2,   0,   'a', 'b'};
  EXPECT_EQ(bytes, expected);
  const auto back = decode_hello(std::span(bytes).subspan(kHeaderBytes));
  ASSERT_TRUE(back);
  ASSERT_EQ(back->channels.size(), 1U);
  EXPECT_EQ(back->channels[0].name, "ab");
  EXPECT_EQ(back->channels[0].fs_hz, 1000.0);
  EXPECT_EQ(back->max_block_samples, 512U);
}

TEST(Protocol, ErrorAndSubscribedRoundTrip) {
  const auto e = encode_error(ErrorCode::kServerFull, "full");
  ASSERT_EQ(e.size(), kHeaderBytes + 4 + 2 + 4);
  EXPECT_EQ(e[5], 4);   // type ERROR
  EXPECT_EQ(e[12], 1);  // code 1 = server full
  const auto d = decode_error(std::span(e).subspan(kHeaderBytes));
  ASSERT_TRUE(d);
  EXPECT_EQ(d->code, ErrorCode::kServerFull);
  EXPECT_EQ(d->text, "full");
  const auto s = encode_subscribed({3, 9});
  const auto ids = decode_subscribed(std::span(s).subspan(kHeaderBytes));
  ASSERT_TRUE(ids);
  EXPECT_EQ(*ids, (std::vector<std::uint32_t>{3, 9}));
}
