#pragma once
// What the indicator engines of one thread share (issue 14): FFT plans, work buffers and constant
// tables. Sharing them is what makes a channel's own state its two sample rings and little else.

#include <memory>

namespace vibfuse::indicators {

/// FFT plans, work buffers (windowed frames, spectra) and constant tables (Hann and Tukey windows,
/// the displacement path's gains) shared by the ChannelEngines of one thread, so that N channels
/// with the same settings hold one copy of them instead of N. Not thread-safe: every engine
/// sharing one workspace must be constructed and driven by the same thread (the monitoring
/// publisher makes one on its thread).
class Workspace {
 public:
  Workspace();
  ~Workspace();
  Workspace(const Workspace&) = delete;
  Workspace& operator=(const Workspace&) = delete;

  struct Impl;
  /// For the engines (outputs/indicators/src); opaque to everyone else.
  [[nodiscard]] Impl& impl() { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace vibfuse::indicators
