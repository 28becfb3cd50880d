#pragma once
// The MQTT uplink's network side: one thread that owns the libmosquitto client (connect with
// backoff, TLS, credentials, last will, MQTT 5 with 3.1.1 fallback, QoS 1 publishing). The mqtt
// publisher's thread hands it spooled messages through an SPSC ring and gets back, through
// another, the ids the broker acknowledged; connection state and counters are atomics. Nothing
// else crosses the two threads, and libmosquitto is only ever called on this one.

#include <atomic>
#include <boost/lockfree/spsc_queue.hpp>
#include <cstdint>
#include <deque>
#include <memory>
#include <string>
#include <thread>
#include <unordered_map>

#include "vibfuse/mqtt/settings.hpp"

struct mosquitto;

namespace vibfuse::mqtt {

/// One spooled message on its way to the broker. Plain data, owned by the holder of the pointer.
struct Outgoing {
  std::uint64_t id = 0;  ///< spool id
  std::string topic;
  std::string payload;
};

/// Counters of the link: written by the network thread, read anywhere (relaxed atomics).
struct LinkCounters {
  std::atomic<bool> connected{false};
  std::atomic<int> protocol{0};             ///< 5 or 4 (3.1.1) while connected
  std::atomic<std::uint64_t> published{0};  ///< PUBLISH packets handed to libmosquitto
  std::atomic<std::uint64_t> acked{0};      ///< PUBACKs received
  std::atomic<std::uint64_t> rejected{0};   ///< PUBACKs with an error reason (released anyway)
  std::atomic<std::uint64_t> discarded{0};  ///< dropped by the spool before they were sent
  std::atomic<std::uint64_t> connects{0};   ///< CONNACKs accepted
  std::atomic<std::uint64_t> connect_failures{0};  ///< attempts that failed or were refused
  std::atomic<std::uint64_t> disconnects{0};       ///< established connections lost
};

/// The network thread and its rings. Thread-safety: start/stop/push/pop_done/set_discard_below
/// from the owner (publisher) thread only; counters() from any thread.
class Link {
 public:
  /// `password` is the password file's first line (empty: none).
  Link(MqttSettings s, std::string client_id, std::string status_topic, std::string password);
  ~Link();
  Link(const Link&) = delete;
  Link& operator=(const Link&) = delete;

  void start();
  /// Publishes the offline status if connected, disconnects and joins (bounded: a DNS lookup
  /// in progress is the longest wait).
  void stop();
  /// Hands a message over; false when the ring is full (the caller keeps it).
  bool push(std::unique_ptr<Outgoing>& m);
  /// Next id the network thread is done with (acknowledged, rejected or discarded).
  bool pop_done(std::uint64_t& id) { return done_.pop(id); }
  /// Ids below this were dropped by the spool: not sent if not sent yet.
  void set_discard_below(std::uint64_t id) { discard_below_.store(id, std::memory_order_relaxed); }
  [[nodiscard]] const LinkCounters& counters() const { return c_; }

 private:
  void run(const std::stop_token& st);
  bool connect();
  void drop(const std::string& why);
  void publish_pending();
  void finish(std::uint64_t id);
  // libmosquitto callbacks, called inside mosquitto_loop() on the network thread.
  friend struct LinkCallbacks;
  void handle_connect(int rc);
  void handle_disconnect(int rc);
  void handle_publish(int mid, int reason);

  MqttSettings s_;
  std::string client_id_;
  std::string status_topic_;
  std::string password_;
  boost::lockfree::spsc_queue<Outgoing*> in_;
  boost::lockfree::spsc_queue<std::uint64_t> done_;
  std::atomic<std::uint64_t> discard_below_{0};
  LinkCounters c_;
  std::jthread thread_;

  // Network thread only.
  mosquitto* mosq_ = nullptr;
  bool session_up_ = false;  // CONNACK accepted on mosq_
  bool failed_ = false;      // a callback asked to drop the connection
  std::string fail_reason_;
  int protocol_ = 5;
  double backoff_s_ = 0.0;
  std::int64_t retry_at_ns_ = 0;
  std::int64_t connect_deadline_ns_ = 0;
  std::deque<std::unique_ptr<Outgoing>> pending_;  // id order; not yet acknowledged
  std::size_t published_upto_ = 0;                 // pending_[0..n) sent on this session
  std::unordered_map<int, std::uint64_t> mid_to_id_;
  std::deque<std::uint64_t> done_overflow_;
};

}  // namespace vibfuse::mqtt
