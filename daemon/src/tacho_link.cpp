#include "vibfuse/daemon/tacho_link.hpp"

#include <algorithm>
#include <cmath>

namespace vibfuse::daemon {

namespace {
constexpr auto kRelaxed = std::memory_order_relaxed;
}

TachoLink::TachoLink(std::string stream, const orders::TachoSettings& settings, double fs_hz,
                     acquisition::StreamQueue* queue)
    : stream_(std::move(stream)), decoder_(settings, fs_hz), queue_(queue), ring_(kRing) {
  scratch_.resize(decoder_.max_emit());
}

void TachoLink::poll() {
  if (queue_ == nullptr) return;
  while (acquisition::SampleBlock* b = queue_->pop()) {
    // A restarted source may have restarted its clock: no interval across it means anything.
    if ((b->flags & acquisition::kBlockRestart) != 0) {
      decoder_.reset();
      has_index_ = false;
    }
    const std::uint32_t n = std::min(b->count, acquisition::kBlockCapacity);
    for (std::uint32_t i = 0; i < n; ++i) {
      // Pulse streams number their pulses (docs/orders.md): an index step > 1 is pulses the
      // source knows it did not time.
      const std::int64_t index = b->first_index + i;
      const std::uint64_t step =
          has_index_ && index > last_index_ ? static_cast<std::uint64_t>(index - last_index_) : 0;
      last_index_ = index;
      has_index_ = true;
      const std::size_t m = decoder_.push(b->samples[i], scratch_, step);
      for (std::size_t j = 0; j < m; ++j) ring_[(total_++) % kRing] = scratch_[j];
    }
    queue_->recycle(b);
  }
}

void TachoLink::attach(std::uint64_t& cursor, double now, outputs::FusedBlock& out) {
  decoder_.check(now);
  if (total_ - cursor > kRing) {
    status_->overrun.store(status_->overrun.load(kRelaxed) + (total_ - kRing - cursor), kRelaxed);
    cursor = total_ - kRing;
  }
  std::uint32_t k = 0;
  while (cursor < total_ && k < outputs::FusedBlock::kMaxPulses) {
    const orders::Pulse& p = ring_[cursor % kRing];
    out.pulse_seq[k] = p.seq;
    out.pulse_position[k] = p.position;
    ++k;
    ++cursor;
  }
  out.pulse_count = k;
  out.pulses_per_rev = static_cast<std::uint32_t>(decoder_.pulses_per_rev());
  out.tacho_state = static_cast<std::uint8_t>(decoder_.state());
  out.shaft_speed_hz = decoder_.speed_hz();
  publish_status();
}

void TachoLink::publish_status() {
  const orders::TachoCounters& c = decoder_.counters();
  TachoStatus& s = *status_;
  s.speed_hz.store(decoder_.speed_hz(), kRelaxed);
  s.state.store(static_cast<int>(decoder_.state()), kRelaxed);
  s.raw.store(c.raw, kRelaxed);
  s.accepted.store(c.accepted, kRelaxed);
  s.interpolated.store(c.interpolated, kRelaxed);
  s.double_pulses.store(c.double_pulses, kRelaxed);
  s.backwards.store(c.backwards, kRelaxed);
  s.non_finite.store(c.non_finite, kRelaxed);
  s.jitter.store(c.jitter, kRelaxed);
  s.lost.store(c.lost, kRelaxed);
  s.restarts.store(c.restarts, kRelaxed);
  s.wraps.store(c.wraps, kRelaxed);
}

}  // namespace vibfuse::daemon
