#pragma once
// The `orders` publisher: computed order tracking of every channel that has a tacho (its fused
// blocks carry the decoded pulses), the tracked orders' amplitude and phase as metrics, and
// run-up / coast-down captures written as Bode tables (CSV + JSON) and announced on the event bus
// (EventKind::kTransient). Settings and files: docs/orders.md.

#include <optional>
#include <string>
#include <vector>

#include "vibfuse/orders/tracker.hpp"
#include "vibfuse/orders/transient.hpp"
#include "vibfuse/outputs/publisher.hpp"

namespace vibfuse::orders {

/// The publisher's settings. Plain data.
struct OrdersSettings {
  /// Where transient tables go; beside the recorder's captures by default.
  std::string dir = "/var/lib/vibfuse/recordings/transients";
  std::vector<std::string> channels;  ///< channel names; empty = every channel with a tacho
  TrackerSettings tracking;
  std::optional<TransientSettings> transient;  ///< absent: no run-up / coast-down capture
  static const config::Schema<OrdersSettings>& schema();
};

/// Descriptor of the `orders` publisher type.
const outputs::PublisherDescriptor& orders_publisher_descriptor();

}  // namespace vibfuse::orders
