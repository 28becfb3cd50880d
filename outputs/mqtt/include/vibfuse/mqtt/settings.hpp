#pragma once
// Settings of the `mqtt` publisher (fleet uplink, docs/mqtt.md): broker, TLS, credentials, topic
// scheme, payload sizes and the on-disk spool's limits. Plain data with a config::Schema.

#include <cstdint>
#include <string>

#include "vibfuse/config/schema.hpp"

namespace vibfuse::mqtt {

/// TLS towards the broker. Empty `ca_file` = no TLS. Plain data.
struct MqttTlsSettings {
  std::string ca_file;    ///< PEM CA bundle that signs the broker's certificate
  std::string cert_file;  ///< client certificate (PEM), with key_file; optional
  std::string key_file;
  bool verify_hostname = true;  ///< check the broker certificate's name against `host`
  static const config::Schema<MqttTlsSettings>& schema();
};

/// Settings of one mqtt publisher. Plain data.
struct MqttSettings {
  std::string host = "127.0.0.1";
  std::uint16_t port = 1883;
  std::string protocol = "auto";  ///< "auto" (MQTT 5, falls back to 3.1.1), "5", "3.1.1"
  MqttTlsSettings tls;
  std::string username;       ///< empty = no authentication
  std::string password_file;  ///< file whose first line is the password
  std::string client_id;      ///< empty = "vibfuse-<site>-<gateway>"
  double keepalive_s = 30.0;
  double reconnect_min_s = 1.0;   ///< first reconnect delay; doubles per failure
  double reconnect_max_s = 60.0;  ///< ceiling of the delay
  double connect_timeout_s = 10.0;
  std::string topic_prefix = "vibfuse";
  std::string site = "site";
  std::string gateway;    ///< empty = the host name
  double period_s = 1.0;  ///< indicator messages, one per channel every period
  bool indicators = true;
  bool alarms = true;
  bool captures = true;
  std::uint32_t max_message_bytes = 262144;  ///< capture chunks (header included) stay below this
  std::string spool_dir = "/var/lib/vibfuse/mqtt";  ///< systemd StateDirectory=vibfuse
  std::uint64_t spool_max_bytes = 256ULL << 20;
  double spool_max_age_s = 7 * 86400.0;
  std::string fsync = "interval";  ///< "always", "interval", "never"
  double fsync_interval_s = 1.0;
  std::uint32_t inflight_messages = 64;  ///< handed to the network thread and not yet acked
  static const config::Schema<MqttSettings>& schema();
};

}  // namespace vibfuse::mqtt
