#pragma once
// Runs a StreamPublisher on its own thread, fed from the test thread through an SPSC ring exactly
// as the daemon's fusion thread would feed it, with its routes mounted on a real web::HttpServer
// as the daemon mounts them.
#include <prometheus/registry.h>
#include <boost/lockfree/spsc_queue.hpp>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "vibfuse/stream/stream_publisher.hpp"
#include "vibfuse/web/server.hpp"

namespace vibfuse::test {

/// Deterministic test signal: channel- and index-dependent, exactly representable in float32,
/// and inside (-1, 1) so that sox (which converts through normalised integers) reads it exactly.
inline double test_value(std::uint32_t ch, std::int64_t idx) {
  return static_cast<double>(ch + 1) * static_cast<double>((idx % 4096) - 2048) / 8192.0;
}

class PublisherHarness {
 public:
  explicit PublisherHarness(stream::StreamSettings s, std::vector<outputs::ChannelInfo> channels)
      : pub_(std::move(s)),
        pool_(kPool),
        mount_(std::make_shared<web::Mount>(stream::stream_publisher_descriptor().http_prefixes)),
        http_(registry_ptr_, &bus_) {
    for (auto& b : pool_) free_.push(&b);
    ctx_.channels = std::move(channels);
    ctx_.stop = stop_.get_token();
    ctx_.registry = &registry_;
    ctx_.errors = &errors_;
    ctx_.events = &bus_;
    ctx_.http = mount_.get();
    web::HttpSettings hs;
    hs.listen = "127.0.0.1:0";
    http_.start(hs);
    http_.set_site({ctx_.channels, {mount_}});
    ctx_.next = [this]() -> const outputs::FusedBlock* {
      if (last_ != nullptr) {
        free_.push(last_);
        last_ = nullptr;
      }
      outputs::FusedBlock* b = nullptr;
      if (!data_.pop(b)) {
        nulls_.fetch_add(1);
        return nullptr;
      }
      popped_.fetch_add(1);
      last_ = b;
      return b;
    };
    thread_ = std::thread([this] {
      try {
        pub_.run(ctx_);
      } catch (const std::exception& e) {
        std::fprintf(stderr, "publisher threw: %s\n", e.what());
        failed_ = true;
      }
    });
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while (pub_.stream_port() == 0 && !failed_) {
      if (std::chrono::steady_clock::now() > deadline) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    if (pub_.stream_port() == 0) {
      stop_.request_stop();
      thread_.join();
      throw std::runtime_error("stream publisher did not start listening");
    }
  }
  ~PublisherHarness() {
    stop_.request_stop();
    thread_.join();
    http_.stop();
  }

  /// Feeds one block (count samples of test_value) of `ch` starting at `first`.
  void feed(std::uint32_t ch, std::int64_t first, std::uint32_t count,
            double (*fn)(std::uint32_t, std::int64_t) = test_value) {
    outputs::FusedBlock* b = nullptr;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (!free_.pop(b)) {
      if (std::chrono::steady_clock::now() > deadline)
        throw std::runtime_error("feed: no free block");
      std::this_thread::yield();
    }
    b->channel = ch;
    b->count = count;
    b->flags = 0;
    b->first_index = first;
    b->mono_time_ns = first * 1000;
    for (std::uint32_t i = 0; i < count; ++i) b->samples[i] = fn(ch, first + i);
    data_.push(b);
    ++fed_;
  }

  /// Waits until the publisher has taken and processed every fed block; false on timeout.
  bool wait_processed(double timeout_s = 10.0) {
    const auto deadline =
        std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    while (popped_.load() < fed_) {
      if (std::chrono::steady_clock::now() > deadline) return false;
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
    // next() is only called again after the previous block was handled.
    const auto n0 = nulls_.load();
    while (nulls_.load() == n0) {
      if (std::chrono::steady_clock::now() > deadline) return false;
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
    return true;
  }

  /// Sum of a counter family's values with the given label value (empty = all).
  double metric(const std::string& family, const std::string& label_value = {}) {
    double v = 0.0;
    for (const auto& f : registry_.Collect()) {
      if (f.name != family) continue;
      for (const auto& m : f.metric) {
        bool match = label_value.empty();
        for (const auto& l : m.label) match = match || l.value == label_value;
        if (match) v += m.counter.value + m.gauge.value;
      }
    }
    return v;
  }

  [[nodiscard]] std::uint16_t port() const { return pub_.stream_port(); }
  /// The HTTP server's port, where the publisher's routes are mounted.
  [[nodiscard]] std::uint16_t http_port() const { return http_.port(); }
  [[nodiscard]] std::uint64_t errors() const { return errors_.load(); }

 private:
  static constexpr std::size_t kPool = 64;
  stream::StreamPublisher pub_;
  std::vector<outputs::FusedBlock> pool_;
  boost::lockfree::spsc_queue<outputs::FusedBlock*> data_{kPool};
  boost::lockfree::spsc_queue<outputs::FusedBlock*> free_{kPool};
  outputs::FusedBlock* last_ = nullptr;  // publisher thread only
  std::atomic<std::uint64_t> popped_{0};
  std::atomic<std::uint64_t> nulls_{0};
  std::uint64_t fed_ = 0;
  std::atomic<bool> failed_{false};
  std::atomic<std::uint64_t> errors_{0};
  std::shared_ptr<prometheus::Registry> registry_ptr_ = std::make_shared<prometheus::Registry>();
  prometheus::Registry& registry_ = *registry_ptr_;
  outputs::EventBus bus_;
  std::shared_ptr<web::Mount> mount_;
  web::HttpServer http_;
  std::stop_source stop_;
  outputs::PublisherContext ctx_;
  std::thread thread_;
};

}  // namespace vibfuse::test
