// The production instantiation of the channel's input side (channel_input.hpp), compiled here
// so that it gets fusion/'s optimisation flags like the rest of the per-sample path.

#include "vibfuse/fusion/channel_input.hpp"

namespace vibfuse::fusion {

template class BasicChannelInput<Channel>;

}  // namespace vibfuse::fusion
