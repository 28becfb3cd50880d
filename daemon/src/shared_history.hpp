#pragma once
// Sizing of the daemon's shared sample history (outputs/history.hpp): per channel, the largest
// past any configured publisher reads (PublisherDescriptor::history_samples) plus what that
// publisher's ring of fused blocks may lag behind the fusion thread, which writes the history
// first. Private to daemon/src.

#include <algorithm>
#include <cstddef>
#include <memory>
#include <vector>

#include "vibfuse/daemon/config.hpp"
#include "vibfuse/outputs/history.hpp"

namespace vibfuse::daemon {

/// Samples of each channel a full ring of `pc` holds that the history already has: the ring
/// interleaves the channels' blocks, about queue_blocks / channels of each (and one more for the
/// block being read).
inline std::size_t ring_lag_samples(const PublisherConfig& pc, std::size_t channels) {
  return (pc.queue_blocks / std::max<std::size_t>(1, channels) + 2) * acquisition::kBlockCapacity;
}

/// Samples of history per channel (index = ChannelInfo::id) that `pubs` need; all 0: none.
inline std::vector<std::size_t> shared_history_capacity(
    const std::vector<PublisherConfig>& pubs, const PluginRegistries& registries,
    const std::vector<outputs::ChannelInfo>& infos) {
  std::vector<std::size_t> cap(infos.size(), 0);
  for (const auto& pc : pubs) {
    const auto* desc = registries.find_publisher(pc.type);
    if (desc == nullptr || !desc->history_samples || !desc->takes_blocks) continue;
    config::RawNode settings = pc.settings;
    if (!settings.node.IsDefined()) settings.node = YAML::Node(YAML::NodeType::Map);
    const std::size_t lag = ring_lag_samples(pc, infos.size());
    for (std::size_t c = 0; c < infos.size(); ++c) {
      const std::size_t need = desc->history_samples(settings, infos[c]);
      if (need > 0) cap[c] = std::max(cap[c], need + lag);
    }
  }
  // A float32_samples type (publisher.hpp) reads its blocks' samples from the history when there
  // is one, which must then hold what that type's ring may lag. None is made for it alone:
  // without one its ring keeps whole blocks.
  const bool any = std::any_of(cap.begin(), cap.end(), [](std::size_t n) { return n > 0; });
  for (const auto& pc : pubs) {
    const auto* desc = registries.find_publisher(pc.type);
    if (!any || desc == nullptr || !desc->takes_blocks || !desc->float32_samples) continue;
    for (auto& n : cap) n = std::max(n, ring_lag_samples(pc, infos.size()));
  }
  return cap;
}

/// The history for `cap`, or null when no channel needs one.
inline std::shared_ptr<outputs::SampleHistory> make_shared_history(
    const std::vector<std::size_t>& cap) {
  if (std::all_of(cap.begin(), cap.end(), [](std::size_t n) { return n == 0; })) return nullptr;
  return std::make_shared<outputs::SampleHistory>(cap);
}

}  // namespace vibfuse::daemon
