#include "tacho_metrics.hpp"

#include <cmath>
#include <utility>

namespace vibfuse::daemon {

void declare_channel_series(metrics::SeriesTable& t, const std::shared_ptr<TachoStatus>& st) {
  const auto is = [](const TachoStatus& s, orders::TachoState want) {
    return s.state.load() == static_cast<int>(want);
  };
  t.gauge("vibfuse_shaft_speed_hz", kShaftSpeedHelp, {{"source", "tacho"}}, [st, is] {
    const double v = st->speed_hz.load();
    return is(*st, orders::TachoState::ok) && std::isfinite(v) ? v : 0.0;  // never NaN
  });
  const std::pair<const char*, orders::TachoState> states[] = {
      {"ok", orders::TachoState::ok},
      {"acquiring", orders::TachoState::acquiring},
      {"lost", orders::TachoState::lost}};
  for (const auto& [name, state] : states) {
    t.gauge("vibfuse_tacho_state", "1 for the channel's tacho state (ok, acquiring, lost)",
            {{"state", name}}, [st, is, want = state] { return is(*st, want) ? 1.0 : 0.0; });
  }
}

void declare_stream_series(metrics::SeriesTable& t, const TachoStatus& st) {
  const char* help =
      "Tacho pulses by result (accepted, interpolated, double, backwards, non_finite, jitter, "
      "overrun, wrapped)";
  const std::pair<const char*, const std::atomic<std::uint64_t>*> results[] = {
      {"accepted", &st.accepted},     {"interpolated", &st.interpolated},
      {"double", &st.double_pulses},  {"backwards", &st.backwards},
      {"non_finite", &st.non_finite}, {"jitter", &st.jitter},
      {"overrun", &st.overrun},       {"wrapped", &st.wraps}};
  for (const auto& [name, value] : results) {
    t.counter("vibfuse_tacho_pulses_total", help, {{"result", name}}, *value);
  }
  t.counter("vibfuse_tacho_lost_total", "Times the tacho turned lost (no pulse for timeout_s)", {},
            st.lost);
}

}  // namespace vibfuse::daemon
