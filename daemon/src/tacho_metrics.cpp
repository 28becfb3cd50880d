#include "tacho_metrics.hpp"

#include <cmath>

#include "vibfuse/metrics/counters.hpp"

namespace vibfuse::daemon {

TachoMetrics::TachoMetrics(prometheus::Registry& r)
    : speed_(prometheus::BuildGauge()
                 .Name("vibfuse_shaft_speed_hz")
                 .Help("Shaft speed: source=tacho from the channel's pulse stream (0 unless its "
                       "tacho state is ok); see docs/orders.md")
                 .Register(r)),
      state_(prometheus::BuildGauge()
                 .Name("vibfuse_tacho_state")
                 .Help("1 for the channel's tacho state (ok, acquiring, lost)")
                 .Register(r)),
      pulses_(prometheus::BuildCounter()
                  .Name("vibfuse_tacho_pulses_total")
                  .Help("Tacho pulses by result (accepted, interpolated, double, backwards, "
                        "non_finite, jitter, overrun, wrapped)")
                  .Register(r)),
      lost_(prometheus::BuildCounter()
                .Name("vibfuse_tacho_lost_total")
                .Help("Times the tacho turned lost (no pulse for timeout_s)")
                .Register(r)) {}

void TachoMetrics::clear() {
  for (auto& f : removers_) f();
  removers_.clear();
  channels_.clear();
  streams_.clear();
}

void TachoMetrics::bind(const TachoLink& link,
                        const std::map<std::string, std::string>& channel_labels) {
  const auto& st = link.status();
  const prometheus::Labels l(channel_labels.begin(), channel_labels.end());
  auto with = [&](const char* k, const char* v) {
    prometheus::Labels x = l;
    x[k] = v;
    return x;
  };
  channels_.push_back({st, &add(speed_, with("source", "tacho")), &add(state_, with("state", "ok")),
                       &add(state_, with("state", "acquiring")),
                       &add(state_, with("state", "lost"))});
  for (const auto& s : streams_) {
    if (s.status == st) return;
  }
  Stream s{st, {}};
  const prometheus::Labels sl{{"stream", link.stream()}};
  const std::pair<const char*, const std::atomic<std::uint64_t>*> results[] = {
      {"accepted", &st->accepted},     {"interpolated", &st->interpolated},
      {"double", &st->double_pulses},  {"backwards", &st->backwards},
      {"non_finite", &st->non_finite}, {"jitter", &st->jitter},
      {"overrun", &st->overrun},       {"wrapped", &st->wraps}};
  for (const auto& [name, value] : results) {
    prometheus::Labels x = sl;
    x["result"] = name;
    s.counters.emplace_back(value, &add(pulses_, x));
  }
  s.counters.emplace_back(&st->lost, &add(lost_, sl));
  streams_.push_back(std::move(s));
}

void TachoMetrics::update() {
  for (auto& m : channels_) {
    const double v = m.status->speed_hz.load();
    const int state = m.status->state.load();
    const bool ok = state == static_cast<int>(orders::TachoState::ok);
    m.speed->Set(ok && std::isfinite(v) ? v : 0.0);  // never NaN (docs/orders.md)
    m.ok->Set(ok ? 1 : 0);
    m.acquiring->Set(state == static_cast<int>(orders::TachoState::acquiring) ? 1 : 0);
    m.lost->Set(state == static_cast<int>(orders::TachoState::lost) ? 1 : 0);
  }
  for (auto& s : streams_) {
    for (auto& [value, counter] : s.counters) {
      metrics::sync_counter(*counter, static_cast<double>(value->load()));
    }
  }
}

}  // namespace vibfuse::daemon
