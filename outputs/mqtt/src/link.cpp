#include "vibfuse/mqtt/link.hpp"

#include <mosquitto.h>
#include <mqtt_protocol.h>
#include <pthread.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <mutex>

namespace vibfuse::mqtt {

namespace {

std::int64_t steady_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

constexpr const char* kOnline = R"({"state":"online"})";
constexpr const char* kOffline = R"({"state":"offline"})";

// libmosquitto's process-wide init (OpenSSL, sockets): once, never undone while the process runs.
void lib_init() {
  static std::once_flag once;
  std::call_once(once, [] { mosquitto_lib_init(); });
}

}  // namespace

struct LinkCallbacks {
  static void connect(mosquitto* /*m*/, void* self, int rc, int /*flags*/,
                      const mosquitto_property* /*props*/) {
    static_cast<Link*>(self)->handle_connect(rc);
  }
  static void disconnect(mosquitto* /*m*/, void* self, int rc,
                         const mosquitto_property* /*props*/) {
    static_cast<Link*>(self)->handle_disconnect(rc);
  }
  static void publish(mosquitto* /*m*/, void* self, int mid, int reason,
                      const mosquitto_property* /*props*/) {
    static_cast<Link*>(self)->handle_publish(mid, reason);
  }
};

Link::Link(MqttSettings s, std::string client_id, std::string status_topic, std::string password)
    : s_(std::move(s)),
      client_id_(std::move(client_id)),
      status_topic_(std::move(status_topic)),
      password_(std::move(password)),
      in_(s_.inflight_messages + 1),
      done_(2 * s_.inflight_messages + 16),
      protocol_(s_.protocol == "3.1.1" ? 4 : 5),
      backoff_s_(s_.reconnect_min_s) {
  lib_init();
}

Link::~Link() {
  stop();
  Outgoing* m = nullptr;
  while (in_.pop(m)) delete m;
}

void Link::start() {
  if (thread_.joinable()) return;
  thread_ = std::jthread([this](const std::stop_token& st) {
    pthread_setname_np(pthread_self(), "vf-mqtt-net");
    run(st);
  });
}

void Link::stop() {
  if (!thread_.joinable()) return;
  thread_.request_stop();
  thread_.join();
}

bool Link::push(std::unique_ptr<Outgoing>& m) {
  if (!in_.push(m.get())) return false;
  (void)m.release();
  return true;
}

bool Link::connect() {
  mosq_ = mosquitto_new(client_id_.c_str(), true, this);
  if (mosq_ == nullptr) {
    spdlog::error("mqtt: cannot create the client (out of memory?)");
    return false;
  }
  mosquitto_int_option(mosq_, MOSQ_OPT_PROTOCOL_VERSION,
                       protocol_ == 5 ? MQTT_PROTOCOL_V5 : MQTT_PROTOCOL_V311);
  mosquitto_connect_v5_callback_set(mosq_, &LinkCallbacks::connect);
  mosquitto_disconnect_v5_callback_set(mosq_, &LinkCallbacks::disconnect);
  mosquitto_publish_v5_callback_set(mosq_, &LinkCallbacks::publish);
  mosquitto_log_callback_set(mosq_, [](mosquitto*, void*, int level, const char* text) {
    if (level & (MOSQ_LOG_ERR | MOSQ_LOG_WARNING)) spdlog::debug("mqtt: libmosquitto: {}", text);
  });
  mosquitto_max_inflight_messages_set(mosq_, std::min<unsigned>(s_.inflight_messages, 65535));
  std::string problem;
  int rc = mosquitto_will_set_v5(mosq_, status_topic_.c_str(), static_cast<int>(strlen(kOffline)),
                                 kOffline, 1, true, nullptr);
  if (rc == MOSQ_ERR_SUCCESS && !s_.username.empty()) {
    rc = mosquitto_username_pw_set(mosq_, s_.username.c_str(), password_.c_str());
  }
  if (rc == MOSQ_ERR_SUCCESS && !s_.tls.ca_file.empty()) {
    rc = mosquitto_tls_set(mosq_, s_.tls.ca_file.c_str(), nullptr,
                           s_.tls.cert_file.empty() ? nullptr : s_.tls.cert_file.c_str(),
                           s_.tls.key_file.empty() ? nullptr : s_.tls.key_file.c_str(), nullptr);
    if (rc == MOSQ_ERR_SUCCESS) rc = mosquitto_tls_insecure_set(mosq_, !s_.tls.verify_hostname);
    if (rc != MOSQ_ERR_SUCCESS) problem = " (TLS files: ca/cert/key unreadable or invalid?)";
  }
  if (rc == MOSQ_ERR_SUCCESS) {
    rc = mosquitto_connect_bind_async(mosq_, s_.host.c_str(), s_.port,
                                      static_cast<int>(s_.keepalive_s), nullptr);
  }
  if (rc != MOSQ_ERR_SUCCESS) {
    const char* what = rc == MOSQ_ERR_ERRNO ? std::strerror(errno) : mosquitto_strerror(rc);
    fail_reason_ = std::string(what) + problem;
    return false;
  }
  connect_deadline_ns_ = steady_ns() + static_cast<std::int64_t>(s_.connect_timeout_s * 1e9);
  return true;
}

void Link::drop(const std::string& why) {
  const bool was_up = session_up_;
  if (mosq_ != nullptr) {
    mosquitto_destroy(mosq_);  // forgets its own queue: pending_ is the only copy
    mosq_ = nullptr;
  }
  session_up_ = false;
  failed_ = false;
  published_upto_ = 0;
  mid_to_id_.clear();
  c_.connected.store(false, std::memory_order_relaxed);
  c_.protocol.store(0, std::memory_order_relaxed);
  if (was_up) {
    c_.disconnects.fetch_add(1, std::memory_order_relaxed);
    backoff_s_ = s_.reconnect_min_s;
  } else {
    c_.connect_failures.fetch_add(1, std::memory_order_relaxed);
  }
  spdlog::warn("mqtt: {} {}:{}: {}; {} messages waiting, retrying in {:.1f} s",
               was_up ? "lost the connection to" : "cannot connect to", s_.host, s_.port, why,
               pending_.size(), backoff_s_);
  retry_at_ns_ = steady_ns() + static_cast<std::int64_t>(backoff_s_ * 1e9);
  backoff_s_ = std::clamp(backoff_s_ * 2, s_.reconnect_min_s, s_.reconnect_max_s);
}

void Link::handle_connect(int rc) {
  spdlog::debug("mqtt: CONNACK reason {}", rc);
  if (rc == 0) {
    session_up_ = true;
    backoff_s_ = s_.reconnect_min_s;
    c_.connects.fetch_add(1, std::memory_order_relaxed);
    c_.protocol.store(protocol_, std::memory_order_relaxed);
    c_.connected.store(true, std::memory_order_relaxed);
    spdlog::info("mqtt: connected to {}:{} (MQTT {}{}) as {}; {} messages to send", s_.host,
                 s_.port, protocol_ == 5 ? "5" : "3.1.1", s_.tls.ca_file.empty() ? "" : ", TLS",
                 client_id_, pending_.size());
    mosquitto_publish_v5(mosq_, nullptr, status_topic_.c_str(), static_cast<int>(strlen(kOnline)),
                         kOnline, 1, true, nullptr);
    return;
  }
  // MQTT 5 reason codes (>= 128) or 3.1.1 CONNACK codes (1..5), depending on the protocol.
  const bool old_broker = protocol_ == 5 && (rc == MQTT_RC_UNSUPPORTED_PROTOCOL_VERSION ||
                                             rc == CONNACK_REFUSED_PROTOCOL_VERSION);
  if (old_broker && s_.protocol == "auto") {
    spdlog::warn("mqtt: {}:{} does not speak MQTT 5; falling back to 3.1.1", s_.host, s_.port);
    protocol_ = 4;
    backoff_s_ = 0.0;  // retry at once with the other protocol
  }
  failed_ = true;
  fail_reason_ =
      std::string("broker refused the connection: ") +
      (protocol_ == 5 || old_broker ? mosquitto_reason_string(rc) : mosquitto_connack_string(rc));
}

void Link::handle_disconnect(int rc) {
  if (failed_) return;  // after a refused CONNACK: keep its reason, the clearer one
  failed_ = true;
  fail_reason_ = rc == 0 ? std::string("disconnected") : mosquitto_strerror(rc);
}

void Link::handle_publish(int mid, int reason) {
  const auto it = mid_to_id_.find(mid);
  if (it == mid_to_id_.end()) return;  // the status message
  const std::uint64_t id = it->second;
  mid_to_id_.erase(it);
  if (reason >= 0x80) {
    c_.rejected.fetch_add(1, std::memory_order_relaxed);
    spdlog::warn("mqtt: broker rejected message {}: {}", id, mosquitto_reason_string(reason));
  } else {
    c_.acked.fetch_add(1, std::memory_order_relaxed);
  }
  const auto p =
      std::find_if(pending_.begin(), pending_.end(), [id](const auto& m) { return m->id == id; });
  if (p != pending_.end()) {
    const auto idx = static_cast<std::size_t>(p - pending_.begin());
    pending_.erase(p);
    if (idx < published_upto_) --published_upto_;
  }
  finish(id);
}

void Link::finish(std::uint64_t id) {
  done_overflow_.push_back(id);
  while (!done_overflow_.empty() && done_.push(done_overflow_.front())) done_overflow_.pop_front();
}

void Link::publish_pending() {
  const std::uint64_t discard = discard_below_.load(std::memory_order_relaxed);
  while (published_upto_ < pending_.size()) {
    auto& m = pending_[published_upto_];
    if (m->id < discard) {  // dropped by the spool meanwhile
      const std::uint64_t id = m->id;
      pending_.erase(pending_.begin() + static_cast<std::ptrdiff_t>(published_upto_));
      c_.discarded.fetch_add(1, std::memory_order_relaxed);
      finish(id);
      continue;
    }
    int mid = 0;
    const int rc =
        mosquitto_publish_v5(mosq_, &mid, m->topic.c_str(), static_cast<int>(m->payload.size()),
                             m->payload.data(), 1, false, nullptr);
    if (rc == MOSQ_ERR_OVERSIZE_PACKET || rc == MOSQ_ERR_PAYLOAD_SIZE || rc == MOSQ_ERR_INVAL ||
        rc == MOSQ_ERR_MALFORMED_UTF8) {
      // This message can never go (e.g. beyond the broker's maximum packet size): resending it
      // would block everything behind it, so it is released, counted and logged.
      const std::uint64_t id = m->id;
      spdlog::error("mqtt: message {} on {} ({} bytes) refused by the client library: {}", id,
                    m->topic, m->payload.size(), mosquitto_strerror(rc));
      pending_.erase(pending_.begin() + static_cast<std::ptrdiff_t>(published_upto_));
      c_.rejected.fetch_add(1, std::memory_order_relaxed);
      finish(id);
      continue;
    }
    if (rc != MOSQ_ERR_SUCCESS) {
      failed_ = true;
      fail_reason_ = std::string("publish failed: ") + mosquitto_strerror(rc);
      return;
    }
    mid_to_id_[mid] = m->id;
    c_.published.fetch_add(1, std::memory_order_relaxed);
    ++published_upto_;
  }
}

void Link::run(const std::stop_token& st) {
  while (!st.stop_requested()) {
    Outgoing* m = nullptr;
    while (in_.pop(m)) pending_.emplace_back(m);
    while (!done_overflow_.empty() && done_.push(done_overflow_.front()))
      done_overflow_.pop_front();
    if (mosq_ == nullptr) {
      if (steady_ns() < retry_at_ns_) {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
        continue;
      }
      if (!connect()) {
        drop(fail_reason_);
        continue;
      }
    }
    if (session_up_) publish_pending();
    const int rc = mosquitto_loop(mosq_, 50, 1);  // wakes at once on socket traffic
    if (rc != MOSQ_ERR_SUCCESS && !failed_) {
      failed_ = true;
      fail_reason_ = rc == MOSQ_ERR_ERRNO ? std::strerror(errno) : mosquitto_strerror(rc);
    }
    if (!session_up_ && !failed_ && steady_ns() > connect_deadline_ns_) {
      failed_ = true;
      fail_reason_ = "no CONNACK within connect_timeout_s";
    }
    if (failed_) drop(fail_reason_);
  }
  if (mosq_ != nullptr && session_up_) {
    // A clean stop: say offline ourselves (the broker sends the will only on a lost connection).
    mosquitto_publish_v5(mosq_, nullptr, status_topic_.c_str(), static_cast<int>(strlen(kOffline)),
                         kOffline, 1, true, nullptr);
    for (int i = 0; i < 5; ++i) mosquitto_loop(mosq_, 20, 1);
    mosquitto_disconnect(mosq_);
    mosquitto_loop(mosq_, 20, 1);
  }
  if (mosq_ != nullptr) mosquitto_destroy(mosq_);
  mosq_ = nullptr;
  c_.connected.store(false, std::memory_order_relaxed);
}

}  // namespace vibfuse::mqtt
