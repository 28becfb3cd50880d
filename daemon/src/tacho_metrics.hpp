#pragma once
// The tacho series of the daemon's /metrics (docs/orders.md): per channel the tacho speed
// (`vibfuse_shaft_speed_hz{source="tacho"}`, never NaN) and state, per pulse stream the pulse
// counters. Part of the MetricsBridge (daemon.cpp), kept here so the tacho code stays in one place.

#include <prometheus/counter.h>
#include <prometheus/family.h>
#include <prometheus/gauge.h>
#include <prometheus/registry.h>

#include <atomic>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "vibfuse/daemon/tacho_link.hpp"

namespace vibfuse::daemon {

/// Turns TachoStatus atomics into series. Thread-safety: the controlling (main) thread only, like
/// the MetricsBridge; prometheus-cpp handles concurrent scrapes.
class TachoMetrics {
 public:
  explicit TachoMetrics(prometheus::Registry& r);
  /// Removes every series bound so far (before a rebind to a new pipeline).
  void clear();
  /// The series of a channel (labels: `channel` and its static labels) on tacho `link`; the
  /// stream's counters once per link.
  void bind(const TachoLink& link, const std::map<std::string, std::string>& channel_labels);
  /// Copies the atomics into the series.
  void update();

 private:
  struct Channel {
    std::shared_ptr<TachoStatus> status;
    prometheus::Gauge *speed, *ok, *acquiring, *lost;
  };
  struct Stream {
    std::shared_ptr<TachoStatus> status;
    std::vector<std::pair<const std::atomic<std::uint64_t>*, prometheus::Counter*>> counters;
  };
  template <class M>
  M& add(prometheus::Family<M>& f, const prometheus::Labels& l) {
    M& m = f.Add(l);
    removers_.push_back([&f, &m]() { f.Remove(&m); });
    return m;
  }

  prometheus::Family<prometheus::Gauge>&speed_, &state_;
  prometheus::Family<prometheus::Counter>&pulses_, &lost_;
  std::vector<Channel> channels_;
  std::vector<Stream> streams_;
  std::vector<std::function<void()>> removers_;
};

}  // namespace vibfuse::daemon
