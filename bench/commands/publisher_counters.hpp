#pragma once
// Per-publisher counters of the in-process daemon's registry, for the daemon and soak commands.

#include <prometheus/metric_family.h>
#include <prometheus/registry.h>

#include <map>
#include <string>

namespace vibfuse::bench {

/// Per-publisher value of a counter family of the daemon's registry, by the `publisher` label.
inline std::map<std::string, double> per_publisher(prometheus::Registry& reg,
                                                   const std::string& family) {
  std::map<std::string, double> out;
  for (const auto& f : reg.Collect()) {
    if (f.name != family) continue;
    for (const auto& m : f.metric) {
      for (const auto& l : m.label) {
        if (l.name == "publisher") out[l.value] += m.counter.value;
      }
    }
  }
  return out;
}

}  // namespace vibfuse::bench
