#pragma once
// What the daemon and soak commands both need around the in-process daemon's publishers: a bench
// probe's descriptor and the per-publisher counters of the daemon's registry.

#include <prometheus/metric_family.h>
#include <prometheus/registry.h>

#include <map>
#include <memory>
#include <string>
#include <utility>

#include "vibfuse/outputs/publisher.hpp"

namespace vibfuse::bench {

/// The descriptor of a bench-only publisher `P` (no settings), to add to the daemon's registry.
template <class P>
outputs::PublisherDescriptor probe_descriptor(std::string type, std::string summary) {
  outputs::PublisherDescriptor d;
  d.type = std::move(type);
  d.summary = std::move(summary);
  d.settings_markdown = [] { return std::string(); };
  d.create = [](const config::RawNode&, const config::Context&) { return std::make_unique<P>(); };
  return d;
}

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
