#include "vibfuse/mqtt/settings.hpp"

namespace vibfuse::mqtt {

using config::Context;
using config::Schema;

const Schema<MqttTlsSettings>& MqttTlsSettings::schema() {
  static const Schema<MqttTlsSettings> s = [] {
    Schema<MqttTlsSettings> sc("mqtt tls");
    sc.field("ca_file", &MqttTlsSettings::ca_file,
             {.doc = "PEM CA certificate(s) that sign the broker's certificate; enables TLS.",
              .required = true})
        .field("cert_file", &MqttTlsSettings::cert_file,
               {.doc = "client certificate (PEM) for brokers that require one; with key_file."})
        .field("key_file", &MqttTlsSettings::key_file, {.doc = "client private key (PEM)."})
        .field("verify_hostname", &MqttTlsSettings::verify_hostname,
               {.doc = "check the broker certificate's name against host (turn off only for "
                       "brokers reached by an address their certificate does not name)."})
        .check([](const MqttTlsSettings& v, const YAML::Node& map, const Context& c) {
          if (v.cert_file.empty() != v.key_file.empty()) {
            c.error(map, "cert_file and key_file go together (both set, or neither)");
          }
        });
    return sc;
  }();
  return s;
}

namespace {
bool topic_safe(const std::string& v) {
  return !v.empty() && v.find_first_of("+#/") == std::string::npos;
}
}  // namespace

const Schema<MqttSettings>& MqttSettings::schema() {
  static const Schema<MqttSettings> s = [] {
    Schema<MqttSettings> sc("mqtt publisher settings");
    sc.field("host", &MqttSettings::host, {.doc = "broker host name or address."})
        .field("port", &MqttSettings::port,
               {.doc = "broker TCP port (1883 plain, 8883 usually with TLS).", .min = 1})
        .field("protocol", &MqttSettings::protocol,
               {.doc = "MQTT version: auto tries 5 and falls back to 3.1.1 when the broker "
                       "refuses it.",
                .choices = {"auto", "5", "3.1.1"}})
        .field("tls", &MqttSettings::tls, {.doc = "TLS to the broker (absent: plain TCP)."})
        .field("username", &MqttSettings::username,
               {.doc = "user name; empty sends no credentials."})
        .field("password_file", &MqttSettings::password_file,
               {.doc = "file whose first line is the password (kept out of the config)."})
        .field("client_id", &MqttSettings::client_id,
               {.doc = "MQTT client identifier; empty: vibfuse-<site>-<gateway>."})
        .field("keepalive_s", &MqttSettings::keepalive_s,
               {.doc = "keepalive interval, s; the broker publishes the offline status after "
                       "1.5 times this without traffic.",
                .min = 5.0,
                .max = 65535.0})
        .field("reconnect_min_s", &MqttSettings::reconnect_min_s,
               {.doc = "delay before the first reconnect attempt, s; doubles per failure.",
                .min = 0.1,
                .max = 3600.0})
        .field("reconnect_max_s", &MqttSettings::reconnect_max_s,
               {.doc = "ceiling of the reconnect delay, s.", .min = 0.1, .max = 86400.0})
        .field("connect_timeout_s", &MqttSettings::connect_timeout_s,
               {.doc = "give a connection attempt up after this long without CONNACK, s.",
                .min = 1.0,
                .max = 600.0})
        .field("topic_prefix", &MqttSettings::topic_prefix,
               {.doc = "first topic level(s): <topic_prefix>/<site>/<gateway>/<channel>/<kind>."})
        .field("site", &MqttSettings::site, {.doc = "site (mine) name, one topic level."})
        .field("gateway", &MqttSettings::gateway,
               {.doc = "gateway name, one topic level; empty: the host name."})
        .field("period_s", &MqttSettings::period_s,
               {.doc = "indicator messages (one per channel, every indicator) every period, s.",
                .min = 0.1,
                .max = 86400.0})
        .field("indicators", &MqttSettings::indicators, {.doc = "send indicator messages."})
        .field("alarms", &MqttSettings::alarms, {.doc = "send alarm transitions."})
        .field("captures", &MqttSettings::captures,
               {.doc = "send the recorder's event captures (needs a recorder publisher)."})
        .field("max_message_bytes", &MqttSettings::max_message_bytes,
               {.doc = "largest payload sent, bytes: captures are split into chunks below it.",
                .min = 4096,
                .max = 268435455})
        .field("spool_dir", &MqttSettings::spool_dir,
               {.doc = "directory of the store-and-forward spool (created if missing)."})
        .field("spool_max_bytes", &MqttSettings::spool_max_bytes,
               {.doc = "spool size limit, bytes: beyond it the oldest messages are dropped and "
                       "counted.",
                .min = 65536})
        .field("spool_max_age_s", &MqttSettings::spool_max_age_s,
               {.doc = "messages older than this are dropped unsent and counted, s.", .min = 1.0})
        .field("fsync", &MqttSettings::fsync,
               {.doc = "when the spool is flushed to the disk: always (every message), interval "
                       "(every fsync_interval_s), never (the kernel decides; kill -9 loses "
                       "nothing, a power cut may).",
                .choices = {"always", "interval", "never"}})
        .field("fsync_interval_s", &MqttSettings::fsync_interval_s,
               {.doc = "flush period with fsync: interval, s.", .min = 0.01, .max = 3600.0})
        .field("inflight_messages", &MqttSettings::inflight_messages,
               {.doc = "messages handed to the network thread and not yet acknowledged (QoS 1).",
                .min = 1,
                .max = 65535})
        .check([](const MqttSettings& v, const YAML::Node& map, const Context& c) {
          if (v.host.empty()) c.child("host").error(map, "must not be empty");
          if (!topic_safe(v.site)) {
            c.child("site").error(map["site"], "must be one topic level (no /, +, #)");
          }
          if (!v.gateway.empty() && !topic_safe(v.gateway)) {
            c.child("gateway").error(map["gateway"], "must be one topic level (no /, +, #)");
          }
          if (v.topic_prefix.empty() || v.topic_prefix.find_first_of("+#") != std::string::npos ||
              v.topic_prefix.front() == '/' || v.topic_prefix.back() == '/') {
            c.child("topic_prefix")
                .error(map["topic_prefix"], "must be topic levels without +, # or outer /");
          }
          if (v.username.empty() != v.password_file.empty()) {
            c.error(map, "username and password_file go together (both set, or neither)");
          }
          if (v.reconnect_max_s < v.reconnect_min_s) {
            c.child("reconnect_max_s").error(map, "must be >= reconnect_min_s");
          }
          if (v.spool_dir.empty()) c.child("spool_dir").error(map, "must not be empty");
          if (v.spool_max_bytes < 4ULL * v.max_message_bytes) {
            c.child("spool_max_bytes")
                .error(map, "must hold at least 4 messages of max_message_bytes");
          }
        });
    return sc;
  }();
  return s;
}

}  // namespace vibfuse::mqtt
