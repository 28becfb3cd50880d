// Run-up / coast-down capture and resonance detection (docs/orders.md, "Transients").
#include "vibfuse/orders/transient.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <stdexcept>

namespace vibfuse::orders {

const config::Schema<TransientSettings>& TransientSettings::schema() {
  static const config::Schema<TransientSettings> s = [] {
    config::Schema<TransientSettings> t("transient capture");
    t.field("low_hz", &TransientSettings::low_hz,
            {.doc = "Bottom of the captured speed range, Hz.", .required = true, .positive = true})
        .field("high_hz", &TransientSettings::high_hz,
               {.doc = "Top of the captured speed range, Hz.", .required = true, .positive = true})
        .field("direction", &TransientSettings::direction,
               {.doc = "Which crossings to capture.", .choices = {"run_up", "coast_down", "both"}})
        .field("max_rows", &TransientSettings::max_rows,
               {.doc = "Rows (revolutions) per capture at most; a longer one is ended there.",
                .min = 16,
                .max = 10000000})
        .field("min_phase_change_deg", &TransientSettings::min_phase_change_deg,
               {.doc = "Phase change across a peak for it to be a resonance, degrees.",
                .min = 0.0,
                .max = 360.0})
        .field("min_peak_ratio", &TransientSettings::min_peak_ratio,
               {.doc = "A resonance peak is at least this multiple of the median amplitude.",
                .min = 1.0})
        .check([](const TransientSettings& v, const YAML::Node& n, const config::Context& c) {
          if (v.low_hz >= v.high_hz) c.error(n, "low_hz must be below high_hz");
        });
    return t;
  }();
  return s;
}

TransientCapture::TransientCapture(const TransientSettings& settings, std::vector<double> orders)
    : cfg_(settings) {
  if (!(cfg_.low_hz > 0) || !(cfg_.high_hz > cfg_.low_hz))
    throw std::invalid_argument("transient: needs 0 < low_hz < high_hz");
  current_.orders = std::move(orders);
  current_.rows.reserve(std::min<std::size_t>(cfg_.max_rows, 1 << 16));
}

void TransientCapture::abort() {
  if (recording_) ++counters_.aborted;
  recording_ = false;
  prev_speed_ = -1.0;
}

bool TransientCapture::push(const Revolution& r) {
  if (done_) {
    current_.rows.clear();
    current_.resonances.clear();
    done_ = false;
  }
  const double v = r.speed_hz;
  const double p = prev_speed_;
  prev_speed_ = v;
  if (!std::isfinite(v)) {
    abort();
    return false;
  }
  const bool up_ok = cfg_.direction != "coast_down";
  const bool down_ok = cfg_.direction != "run_up";
  if (!recording_) {
    if (p < 0) return false;
    const bool up = up_ok && p < cfg_.low_hz && v >= cfg_.low_hz && v <= cfg_.high_hz;
    const bool down = down_ok && p > cfg_.high_hz && v <= cfg_.high_hz && v >= cfg_.low_hz;
    if (!up && !down) return false;
    recording_ = true;
    current_.run_up = up;
    current_.rows.clear();
    current_.resonances.clear();
    ++counters_.started;
  }
  const bool finished = current_.run_up ? v > cfg_.high_hz : v < cfg_.low_hz;
  const bool turned = current_.run_up ? v < cfg_.low_hz : v > cfg_.high_hz;
  if (turned) {
    abort();
    return false;
  }
  if (!finished) {
    BodeRow row;
    row.speed_hz = v;
    row.center_index = r.center_index;
    row.orders = r.orders;
    current_.rows.push_back(row);
    if (current_.rows.size() < cfg_.max_rows) return false;
    ++counters_.truncated;
  }
  recording_ = false;
  done_ = true;
  ++counters_.completed;
  for (std::size_t k = 0; k < current_.orders.size(); ++k) {
    auto res = find_resonances(current_, k, cfg_);
    current_.resonances.insert(current_.resonances.end(), res.begin(), res.end());
  }
  return true;
}

namespace {
// Rows a resonance's half-power band must hold (one row per revolution): fewer cannot tell a
// mode from a noise spike.
constexpr std::size_t kMinBandRows = 5;
}  // namespace

std::vector<Resonance> find_resonances(const Transient& t, std::size_t order_index,
                                       const TransientSettings& settings) {
  std::vector<Resonance> out;
  const std::size_t n = t.rows.size();
  if (n < 8 || order_index >= t.orders.size()) return out;
  std::vector<std::size_t> idx(n);
  std::iota(idx.begin(), idx.end(), std::size_t{0});
  std::stable_sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t b) {
    return t.rows[a].speed_hz < t.rows[b].speed_hz;
  });
  std::vector<double> f(n), a(n), ph(n);
  for (std::size_t i = 0; i < n; ++i) {
    const BodeRow& r = t.rows[idx[i]];
    f[i] = r.speed_hz;
    a[i] = r.orders[order_index].amplitude;
    ph[i] = r.orders[order_index].phase_deg;
  }
  // Unwrap the phase along increasing speed.
  for (std::size_t i = 1; i < n; ++i) {
    double d = ph[i] - ph[i - 1];
    while (d > 180.0) d -= 360.0;
    while (d < -180.0) d += 360.0;
    ph[i] = ph[i - 1] + d;
  }
  std::vector<double> sorted_a = a;
  std::nth_element(sorted_a.begin(), sorted_a.begin() + static_cast<std::ptrdiff_t>(n / 2),
                   sorted_a.end());
  const double median = sorted_a[n / 2];
  // Phase at speed x, by linear interpolation between rows (clamped to the table).
  auto phase_at = [&](double x) {
    if (x <= f.front()) return ph.front();
    if (x >= f.back()) return ph.back();
    const auto it = std::lower_bound(f.begin(), f.end(), x);
    const auto j = static_cast<std::size_t>(it - f.begin());
    const double span = f[j] - f[j - 1];
    const double w = span > 0 ? (x - f[j - 1]) / span : 0.0;
    return ph[j - 1] + w * (ph[j] - ph[j - 1]);
  };
  std::size_t i = 1;
  while (i + 1 < n) {
    // A candidate: the largest amplitude of its half-power band, with that band closed on both
    // sides inside the table.
    if (!(a[i] >= a[i - 1] && a[i] >= a[i + 1]) || a[i] < settings.min_peak_ratio * median) {
      ++i;
      continue;
    }
    const double half = a[i] / std::sqrt(2.0);
    std::size_t l = i, r = i;
    double peak = a[i];
    std::size_t p = i;
    while (l > 0 && a[l] >= half) {
      if (a[l] > peak) {
        peak = a[l];
        p = l;
      }
      --l;
    }
    while (r + 1 < n && a[r] >= half) {
      if (a[r] > peak) {
        peak = a[r];
        p = r;
      }
      ++r;
    }
    if (a[l] >= half || a[r] >= half || p != i) {  // not closed, or not the band's maximum
      i = std::max(i + 1, p);
      if (p == i) ++i;
      continue;
    }
    const double hp = peak / std::sqrt(2.0);
    auto cross = [&](std::size_t j0, std::size_t j1) {  // speed where a crosses hp in [j0, j1]
      const double w = (hp - a[j0]) / (a[j1] - a[j0]);
      return f[j0] + w * (f[j1] - f[j0]);
    };
    const double f1 = cross(l, l + 1);
    const double f2 = cross(r - 1, r);
    const double bw = std::max(f2 - f1, 1e-9);
    const double below = phase_at(f[p] - 2.0 * bw);
    const double above = phase_at(f[p] + 2.0 * bw);
    const double change = above - below;
    // A mode's phase turns by 90 degrees between its half-power points (45 -> 135 for a single
    // degree of freedom), and its band is resolved by several rows; a noise peak has neither
    // (its band is a row or two wide and its phase is random).
    const double half_power_turn = std::abs(phase_at(f2) - phase_at(f1));
    const bool resolved = r - l - 1 >= kMinBandRows;
    if (resolved && half_power_turn >= 45.0 && half_power_turn <= 135.0 &&
        std::abs(change) >= settings.min_phase_change_deg) {
      // Critical speed: where the phase is half-way, searched between the half-power points.
      const double mid = 0.5 * (below + above);
      double fc = f[p];
      for (std::size_t j = l; j < r; ++j) {
        if ((ph[j] - mid) * (ph[j + 1] - mid) <= 0 && ph[j + 1] != ph[j]) {
          fc = f[j] + (mid - ph[j]) / (ph[j + 1] - ph[j]) * (f[j + 1] - f[j]);
          break;
        }
      }
      Resonance res;
      res.order_index = order_index;
      res.critical_speed_hz = fc;
      res.peak_speed_hz = f[p];
      res.peak_amplitude = peak;
      res.phase_change_deg = change;
      res.damping_ratio = bw / (2.0 * fc);
      out.push_back(res);
    }
    i = r + 1;
  }
  return out;
}

std::string to_csv(const Transient& t) {
  std::string s = "speed_hz,sample_index";
  char buf[64];
  for (double o : t.orders) {
    std::snprintf(buf, sizeof buf, ",%gx_amplitude_m_s2,%gx_phase_deg", o, o);
    s += buf;
  }
  s += '\n';
  for (const BodeRow& r : t.rows) {
    std::snprintf(buf, sizeof buf, "%.6f,%.1f", r.speed_hz, r.center_index);
    s += buf;
    for (std::size_t k = 0; k < t.orders.size(); ++k) {
      std::snprintf(buf, sizeof buf, ",%.6g,%.3f", r.orders[k].amplitude, r.orders[k].phase_deg);
      s += buf;
    }
    s += '\n';
  }
  return s;
}

nlohmann::json to_json(const Transient& t, const std::string& channel) {
  nlohmann::json j;
  j["channel"] = channel;
  j["direction"] = t.run_up ? "run_up" : "coast_down";
  j["orders"] = t.orders;
  auto& rows = j["rows"] = nlohmann::json::array();
  for (const BodeRow& r : t.rows) {
    nlohmann::json amp = nlohmann::json::array(), ph = nlohmann::json::array();
    for (std::size_t k = 0; k < t.orders.size(); ++k) {
      amp.push_back(r.orders[k].amplitude);
      ph.push_back(r.orders[k].phase_deg);
    }
    rows.push_back({{"speed_hz", r.speed_hz},
                    {"sample_index", r.center_index},
                    {"amplitude_m_s2", amp},
                    {"phase_deg", ph}});
  }
  auto& res = j["resonances"] = nlohmann::json::array();
  for (const Resonance& r : t.resonances) {
    res.push_back({{"order", t.orders[r.order_index]},
                   {"critical_speed_hz", r.critical_speed_hz},
                   {"peak_speed_hz", r.peak_speed_hz},
                   {"peak_amplitude_m_s2", r.peak_amplitude},
                   {"phase_change_deg", r.phase_change_deg},
                   {"damping_ratio", r.damping_ratio}});
  }
  return j;
}

}  // namespace vibfuse::orders
