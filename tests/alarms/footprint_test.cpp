// The monitoring publisher's memory per channel (issue 14): the global operator new is replaced
// by one that keeps the live heap bytes, and the publisher is set up with 1 and with 9 channels
// of 51.2 kHz (envelope analysis on, metrics registered); what the 8 extra channels hold, each,
// must stay within the budget. A channel's own state is its two sample rings (1 s short window in
// float32, 60 s of the decimated displacement signal in 16-bit block floating point): ~320 KiB;
// FFT plans, work buffers and tables are shared (indicators::Workspace). Before the workspace it
// was 5.6 MiB; with a float32 displacement ring 421 630 bytes.
#include <gtest/gtest.h>
#include <prometheus/registry.h>

#include <memory>
#include <stop_token>
#include <string>

#include "vibfuse/alarms/publisher.hpp"
#include "vibfuse/config/schema.hpp"
#include "vibfuse/outputs/events.hpp"

#include "../support/counting_new.hpp"

namespace vibfuse::alarms {
namespace {

constexpr double kFs = 51200.0;
// Bytes at 51.2 kHz. Measured 326 798 (branch disp, 2026-12-25): the budget leaves ~10 %.
constexpr std::int64_t kBudgetPerChannel = 352 * 1024;

// Heap bytes the publisher holds after its setup with `channels` channels of kFs (run() with the
// stop already requested: setup, then straight out; the monitors stay with the publisher).
std::int64_t setup_bytes(std::size_t channels) {
  config::Diagnostics d;
  const auto node = config::load_string("indicators: {envelope: {enabled: true}}\n", d);
  auto pub = monitoring_publisher_descriptor().create(config::RawNode{node, "settings"},
                                                      config::Context{d, "settings"});
  EXPECT_NE(pub, nullptr) << d.to_string();
  if (!pub) return 0;
  auto registry = std::make_unique<prometheus::Registry>();
  auto bus = std::make_unique<outputs::EventBus>();
  auto ctx = std::make_unique<outputs::PublisherContext>();
  for (std::size_t c = 0; c < channels; ++c) {
    ctx->channels.push_back(
        outputs::ChannelInfo{static_cast<std::uint32_t>(c), "ch" + std::to_string(c), kFs, {}});
  }
  ctx->registry = registry.get();
  ctx->events = bus.get();
  std::stop_source stop;
  stop.request_stop();
  ctx->stop = stop.get_token();
  ctx->next = [] { return static_cast<const outputs::FusedBlock*>(nullptr); };
  const std::int64_t before = g_live_bytes.load();
  pub->run(*ctx);
  return g_live_bytes.load() - before;
}

TEST(MonitoringFootprint, PerChannelAllocationAtSetupStaysWithinBudget) {
  const std::int64_t one = setup_bytes(1);
  const std::int64_t nine = setup_bytes(9);
  ASSERT_GT(one, 0);
  const std::int64_t per_channel = (nine - one) / 8;
  RecordProperty("bytes_per_channel", std::to_string(per_channel));
  RecordProperty("bytes_first_channel", std::to_string(one));
  // Lower bound: the two rings themselves (51 200 float32, 48 000 int16) are per channel; a
  // figure below them would mean the measurement missed the monitors.
  EXPECT_GE(per_channel, 51200 * 4 + 48000 * 2);
  EXPECT_LE(per_channel, kBudgetPerChannel)
      << "each channel's monitor holds " << per_channel / 1024 << " KiB at 51.2 kHz (budget "
      << kBudgetPerChannel / 1024 << " KiB)";
}

}  // namespace
}  // namespace vibfuse::alarms
