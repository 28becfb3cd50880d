#pragma once
// What a reload compares to keep things running: whether a stream, source or publisher is
// unchanged, and the channel table of a configuration. Not installed.
#include <string>
#include <vector>

#include "vibfuse/daemon/config.hpp"
#include "vibfuse/outputs/publisher.hpp"

namespace vibfuse::daemon {

bool same_stream(const StreamConfig& a, const StreamConfig& b);
bool same_publisher(const PublisherConfig& a, const PublisherConfig& b);
/// Index of stream `name` in cfg.streams, -1 when there is none.
int index_of_stream(const DaemonConfig& cfg, const std::string& name);
/// A running source may go on untouched when its settings, its streams and their places in the
/// stream table are unchanged (its writers carry stream ids and queue pointers).
bool same_source(const DaemonConfig& a_cfg, const SourceConfig& a, const DaemonConfig& b_cfg,
                 const SourceConfig& b);
bool same_table(const std::vector<outputs::ChannelInfo>& a,
                const std::vector<outputs::ChannelInfo>& b);
/// The publishers' channel table of `cfg` (ids in channel order, rates of the high streams).
std::vector<outputs::ChannelInfo> channel_table(const DaemonConfig& cfg);

}  // namespace vibfuse::daemon
