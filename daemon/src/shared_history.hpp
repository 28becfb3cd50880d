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
    // The ring interleaves the channels' blocks: a full one holds about queue_blocks / channels
    // blocks of each that the history already has (one more for the block being read).
    const std::size_t lag = (pc.queue_blocks / std::max<std::size_t>(1, infos.size()) + 2) *
                            acquisition::kBlockCapacity;
    for (std::size_t c = 0; c < infos.size(); ++c) {
      const std::size_t need = desc->history_samples(settings, infos[c]);
      if (need > 0) cap[c] = std::max(cap[c], need + lag);
    }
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
