#pragma once
// The Prometheus series of the mqtt publisher (docs/mqtt.md, "Metrics"), registered in the
// daemon's registry. Internal to outputs/mqtt. Thread-safety: built and updated on the
// publisher's thread; prometheus-cpp's metrics are atomics, so scrapes read them concurrently.

#include <prometheus/counter.h>
#include <prometheus/family.h>
#include <prometheus/gauge.h>
#include <prometheus/registry.h>

#include <cstdint>
#include <vector>

namespace vibfuse::mqtt {

// The series this publisher exports (docs/metrics.md, "MQTT uplink").
struct Metrics {
  prometheus::Gauge* connected = nullptr;
  prometheus::Gauge* queued_bytes = nullptr;
  prometheus::Gauge* queued_messages = nullptr;
  prometheus::Gauge* spool_disk_bytes = nullptr;
  prometheus::Counter* dropped_bytes = nullptr;
  prometheus::Counter* dropped_age = nullptr;
  prometheus::Counter* dropped_error = nullptr;
  prometheus::Counter* sent = nullptr;
  prometheus::Counter* acked = nullptr;
  prometheus::Counter* rejected = nullptr;
  prometheus::Counter* reconnects = nullptr;
  prometheus::Counter* connect_failures = nullptr;
  prometheus::Counter* disconnects = nullptr;
  prometheus::Counter* msg_indicators = nullptr;
  prometheus::Counter* msg_alarm = nullptr;
  prometheus::Counter* msg_capture = nullptr;
  prometheus::Counter* capture_errors = nullptr;
  prometheus::Counter* bus_lost = nullptr;
  std::vector<std::uint64_t> last;  // previous totals, to Increment by the growth

  explicit Metrics(prometheus::Registry& r) {
    auto gauge = [&r](const char* n, const char* h) {
      return &prometheus::BuildGauge().Name(n).Help(h).Register(r).Add({});
    };
    auto counter = [&r](const char* n, const char* h) {
      return &prometheus::BuildCounter().Name(n).Help(h).Register(r).Add({});
    };
    connected = gauge("vibfuse_mqtt_connected", "1 while the broker session is up");
    queued_bytes = gauge("vibfuse_mqtt_queued_bytes",
                         "Spooled messages not yet acknowledged by the broker, bytes");
    queued_messages =
        gauge("vibfuse_mqtt_queued_messages", "Spooled messages not yet acknowledged");
    spool_disk_bytes = gauge("vibfuse_mqtt_spool_disk_bytes", "Size of the spool files, bytes");
    auto& dropped = prometheus::BuildCounter()
                        .Name("vibfuse_mqtt_dropped_messages_total")
                        .Help("Messages dropped unsent, by reason")
                        .Register(r);
    dropped_bytes = &dropped.Add({{"reason", "spool_full"}});
    dropped_age = &dropped.Add({{"reason", "too_old"}});
    dropped_error = &dropped.Add({{"reason", "spool_error"}});
    sent = counter("vibfuse_mqtt_sent_messages_total",
                   "PUBLISH packets sent (again after a reconnect)");
    acked = counter("vibfuse_mqtt_acknowledged_messages_total",
                    "Messages acknowledged by the broker (QoS 1 PUBACK) and released");
    rejected = counter("vibfuse_mqtt_rejected_messages_total",
                       "Messages the broker refused in its PUBACK (released, logged)");
    reconnects =
        counter("vibfuse_mqtt_reconnects_total", "Broker sessions established after the first");
    connect_failures = counter("vibfuse_mqtt_connect_failures_total",
                               "Connection attempts that failed or were refused");
    disconnects = counter("vibfuse_mqtt_disconnects_total", "Established sessions lost");
    auto& msgs = prometheus::BuildCounter()
                     .Name("vibfuse_mqtt_messages_total")
                     .Help("Messages spooled, by kind")
                     .Register(r);
    msg_indicators = &msgs.Add({{"kind", "indicators"}});
    msg_alarm = &msgs.Add({{"kind", "alarm"}});
    msg_capture = &msgs.Add({{"kind", "capture"}});
    capture_errors = counter("vibfuse_mqtt_capture_errors_total",
                             "Capture files that could not be read (deleted, unreadable)");
    bus_lost = counter("vibfuse_mqtt_events_lost_total",
                       "Event bus events lost because this reader fell behind");
  }
};

}  // namespace vibfuse::mqtt
