// What the daemon's publishers hold per ring slot and per channel (issue 14), measured with a
// counting operator new: a publisher ring of a float32_samples type keeps block headers only when
// the daemon has a shared history (the samples are read back from it), and the stream publisher
// keeps no waveform history of its own when it gets the daemon's. Before: 4.7 KiB per ring slot
// (19 MiB for four 1024-block rings) and 16 384 doubles per channel (8 MiB at 64 channels). And
// the history's own bytes a sample (16-bit block floating point, about half of float32's 4).
#include <gtest/gtest.h>
#include <prometheus/registry.h>

#include <cmath>
#include <cstdint>
#include <memory>
#include <stop_token>
#include <vector>

#include "vibfuse/daemon/engine.hpp"
#include "vibfuse/outputs/history.hpp"
#include "vibfuse/stream/stream_publisher.hpp"

#include "../support/counting_new.hpp"

namespace vibfuse::daemon {
namespace {

constexpr std::size_t kSlots = 1024;

// Heap bytes a ring of kSlots allocates, with or without a history to read samples from (all of
// them become resident: the fusion thread cycles through every slot).
std::int64_t ring_bytes(const outputs::SampleHistory* history) {
  const std::int64_t before = g_live_bytes.load();
  auto ring = std::make_unique<FusedRing>(kSlots, history);
  return g_live_bytes.load() - before;
}

TEST(PublisherRingFootprint, AHeaderRingHoldsNoSamples) {
  outputs::SampleHistory h(std::vector<std::size_t>{1});
  const std::int64_t whole = ring_bytes(nullptr);
  const std::int64_t headers = ring_bytes(&h);
  RecordProperty("bytes_per_slot_whole", std::to_string(whole / kSlots));
  RecordProperty("bytes_per_slot_headers", std::to_string(headers / kSlots));
  // The whole-block ring carries 512 doubles per slot: the measurement sees the slots.
  EXPECT_GE(whole, static_cast<std::int64_t>(kSlots * acquisition::kBlockCapacity * 8));
  // A header slot: the block's fields and its tacho pulses, no samples (1 KiB at most; the one
  // block handed out and its float32 copy are per ring, not per slot).
  EXPECT_LE(headers, static_cast<std::int64_t>(kSlots * 1024 + 16 * 1024))
      << headers / kSlots << " bytes per slot";
}

// Most heap bytes the stream publisher holds while set up with `channels` channels of 51.2 kHz
// (run() with the stop already requested: setup, then straight out), with the daemon's history
// or without one.
std::int64_t stream_bytes(std::size_t channels, bool shared) {
  stream::StreamSettings s;
  s.listen = "127.0.0.1:0";
  auto registry = std::make_unique<prometheus::Registry>();
  auto history = std::make_unique<outputs::SampleHistory>(
      std::vector<std::size_t>(channels, s.history_samples + 9216));
  auto ctx = std::make_unique<outputs::PublisherContext>();
  for (std::size_t c = 0; c < channels; ++c) {
    ctx->channels.push_back(
        outputs::ChannelInfo{static_cast<std::uint32_t>(c), "ch" + std::to_string(c), 51200.0, {}});
  }
  ctx->registry = registry.get();
  ctx->history = shared ? history.get() : nullptr;
  std::stop_source stop;
  stop.request_stop();
  ctx->stop = stop.get_token();
  ctx->next = [] { return static_cast<const outputs::FusedBlock*>(nullptr); };
  stream::StreamPublisher pub(s);
  const std::int64_t before = g_live_bytes.load();
  reset_peak_bytes();
  pub.run(*ctx);
  return g_peak_bytes.load() - before;
}

TEST(StreamFootprint, WithTheSharedHistoryTheStreamKeepsNoWaveformsOfItsOwn) {
  const std::int64_t own = (stream_bytes(17, false) - stream_bytes(1, false)) / 16;
  const std::int64_t shared = (stream_bytes(17, true) - stream_bytes(1, true)) / 16;
  RecordProperty("bytes_per_channel_own", std::to_string(own));
  RecordProperty("bytes_per_channel_shared", std::to_string(shared));
  // Its own history is 16-bit block floating point now: 16 384 x 2 bytes per channel plus an
  // exponent per 64 and a 64-float tail (it was float32, 64 KiB, and before that doubles).
  EXPECT_GE(own, 16384 * 2);
  EXPECT_LE(own, 16384 * 2 + 4096);
  // With the daemon's: the channel's bookkeeping only.
  EXPECT_LE(shared, 4096) << shared << " bytes per channel";
}

// The shared history itself, per channel, at the daemon's 64 x 51.2 kHz size (3 s and the rings'
// lag, issue 14): 16-bit block floating point, about half of the 4 bytes a sample of float32.
TEST(SampleHistoryFootprint, AChannelCostsAboutTwoBytesASample) {
  constexpr std::size_t kChannels = 64;
  constexpr std::size_t kSamples = 3 * 51200 + 9216;
  const std::int64_t before = g_live_bytes.load();
  auto h = std::make_unique<outputs::SampleHistory>(std::vector<std::size_t>(kChannels, kSamples));
  const double per_sample =
      static_cast<double>(g_live_bytes.load() - before) / static_cast<double>(kChannels * kSamples);
  RecordProperty("bytes_per_sample_x1000", std::to_string(std::lround(per_sample * 1000)));
  EXPECT_GE(per_sample, 2.0);   // the measurement sees the int16 samples
  EXPECT_LE(per_sample, 2.05);  // float32 was 4.0: int16 + 1/64 exponent + the tail
}

}  // namespace
}  // namespace vibfuse::daemon
