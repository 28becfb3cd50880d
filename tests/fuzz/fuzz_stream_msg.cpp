// libFuzzer target for the waveform stream server's client-message parser: the 12-byte header
// and the subscribe payload, the only things a TCP client can send. Any bytes must decode
// without crashing; a header that decodes re-encodes to itself; an accepted subscribe re-encodes to
// a message that decodes to the same names.
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "vibfuse/stream/protocol.hpp"

namespace st = vibfuse::stream;

namespace {
void check(bool ok) {
  if (!ok) __builtin_trap();
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::span<const std::uint8_t> in(data, size);
  if (const auto h = st::decode_header(in)) {
    check(size >= st::kHeaderBytes);
    check(h->version == st::kProtocolVersion);
    // The header's own fields survive an encode/decode round trip.
    std::uint8_t again[st::kHeaderBytes];
    st::encode_header(again, h->type, h->payload_bytes);
    const auto h2 = st::decode_header(again);
    check(h2 && h2->type == h->type && h2->payload_bytes == h->payload_bytes);
  }
  // The payload after a (possibly invalid) header, as the server would read it.
  const auto payload = size > st::kHeaderBytes ? in.subspan(st::kHeaderBytes) : in;
  if (const auto names = st::decode_subscribe(payload)) {
    const auto msg = st::encode_subscribe(*names);
    check(msg.size() >= st::kHeaderBytes);
    const auto h2 = st::decode_header(std::span<const std::uint8_t>(msg).first(st::kHeaderBytes));
    check(h2 && h2->type == st::MsgType::kSubscribe &&
          h2->payload_bytes == msg.size() - st::kHeaderBytes);
    const auto again =
        st::decode_subscribe(std::span<const std::uint8_t>(msg).subspan(st::kHeaderBytes));
    check(again && *again == *names);
  }
  return 0;
}
