#pragma once
// Event-capture triggers of the recorder. Alarms reach the recorder as outputs::Event on the
// publishers' event bus (outputs/events.hpp): the monitoring publisher publishes every alarm
// transition with its sample position, and each recorder takes the rises it is configured for.
// trigger() lets anything else (a tool, a test, a future acknowledge command) ask for a capture.

#include <cstdint>
#include <string_view>

#include "vibfuse/outputs/events.hpp"

namespace vibfuse::recorder {

/// Why an event capture started; used in the capture's file name.
enum class TriggerReason : std::uint32_t {
  kAlarm = 1,
  kManual = 2,
  kThreshold = 3,
  kInterval = 4,         ///< captures.interval_s of the monitoring publisher
  kStateChange = 5,      ///< the operating state changed
  kIndicatorChange = 6,  ///< a watched indicator moved by more than indicator_change_pct
};
/// The reason of a kCaptureRequest event (its name), kManual for an unknown one.
TriggerReason reason_from_name(std::string_view name);

const char* reason_name(TriggerReason r);

/// Requests an event capture of `channel` (ChannelInfo::id) starting at the recorder's current
/// position. Thread-safe, lock-free, never blocks (outputs::EventBus::publish).
inline void trigger(std::uint32_t channel,
                    outputs::EventBus& bus = outputs::EventBus::process()) noexcept {
  outputs::Event e;
  e.kind = outputs::EventKind::kManual;
  e.channel = channel;
  bus.publish(e);
}

}  // namespace vibfuse::recorder
