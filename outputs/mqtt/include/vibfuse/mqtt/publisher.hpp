#pragma once
// The `mqtt` publisher: the fleet uplink (docs/mqtt.md). Its thread turns indicator values (read
// from the metrics registry, the same table /metrics serves), alarm transitions and finished
// event captures (both from the publishers' event bus) into messages with per-topic sequence
// numbers, appends each to the on-disk spool and hands it to the network thread (link.hpp),
// releasing it when the broker acknowledges it. Fusion and monitoring never wait for it.

#include "vibfuse/outputs/publisher.hpp"

namespace vibfuse::mqtt {

/// The descriptor the daemon registers (type "mqtt").
outputs::PublisherDescriptor mqtt_publisher_descriptor();

}  // namespace vibfuse::mqtt
