// Accuracy of computed order tracking and of the run-up capture against closed-form truth.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <numbers>
#include <vector>

#include <nlohmann/json.hpp>
#include "vibfuse/orders/tracker.hpp"

#include "vibfuse/orders/transient.hpp"

namespace vibfuse::orders {
namespace {

constexpr double kPi = std::numbers::pi;

// A speed profile: hold f0 for t_hold seconds, then a linear ramp at alpha Hz/s up to f1, then
// hold f1. cycles(t) is the shaft angle in revolutions; pulse_time(n) its inverse at whole turns.
struct Ramp {
  double f0, f1, alpha, t_hold;
  [[nodiscard]] double t_end_ramp() const { return t_hold + (f1 - f0) / alpha; }
  [[nodiscard]] double speed(double t) const {
    if (t < t_hold) return f0;
    if (t < t_end_ramp()) return f0 + alpha * (t - t_hold);
    return f1;
  }
  [[nodiscard]] double cycles(double t) const {
    if (t < t_hold) return f0 * t;
    const double tr = std::min(t, t_end_ramp()) - t_hold;
    double c = f0 * t_hold + f0 * tr + 0.5 * alpha * tr * tr;
    if (t > t_end_ramp()) c += f1 * (t - t_end_ramp());
    return c;
  }
  [[nodiscard]] double pulse_time(double n) const {
    if (n <= f0 * t_hold) return n / f0;
    const double c_ramp = cycles(t_end_ramp());
    if (n <= c_ramp) {
      const double r = n - f0 * t_hold;
      return t_hold + (-f0 + std::sqrt(f0 * f0 + 2.0 * alpha * r)) / alpha;
    }
    return t_end_ramp() + (n - c_ramp) / f1;
  }
};

// Feeds a tracker blocks of samples and the pulses falling inside each block, as the daemon does.
template <class SignalFn>
void run(OrderTracker& tr, const Ramp& ramp, double fs, double duration_s, SignalFn&& signal,
         const std::function<void(std::span<const Revolution>)>& on_revs) {
  const auto total = static_cast<std::int64_t>(duration_s * fs);
  constexpr std::int64_t kBlock = 512;
  std::vector<double> block(kBlock);
  std::uint64_t next_pulse = 0;
  for (std::int64_t k0 = 0; k0 < total; k0 += kBlock) {
    for (std::int64_t i = 0; i < kBlock; ++i) block[static_cast<std::size_t>(i)] = signal(k0 + i);
    std::vector<Pulse> ps;
    for (;;) {
      const double pos = ramp.pulse_time(static_cast<double>(next_pulse)) * fs;
      if (pos >= static_cast<double>(k0 + kBlock)) break;
      ps.push_back({next_pulse, pos});
      ++next_pulse;
    }
    tr.push_samples(k0, block);
    tr.push_pulses(ps);
    on_revs(tr.take());
  }
}

TEST(OrderTracking, NonIntegerOrderDuringLinearRampIsOneLine) {
  const double fs = 25600.0;
  const Ramp ramp{10.0, 20.0, 1.0, 0.5};  // 10 -> 20 Hz at 1 Hz/s: the tone sweeps 32 -> 64 Hz
  const double amplitude = 1.7;
  TrackerSettings st;
  st.samples_per_rev = 64;
  st.spectrum_revs = 16;
  st.orders = {1.0, 3.2};
  OrderTracker tr(st, 1, fs);
  int frames = 0;
  std::uint64_t last_spectra = 0;
  auto signal = [&](std::int64_t k) {
    const double t = static_cast<double>(k) / fs;
    return amplitude * std::cos(2.0 * kPi * 3.2 * ramp.cycles(t) + 0.4);
  };
  run(tr, ramp, fs, 11.0, signal, [&](std::span<const Revolution>) {
    if (tr.counters().spectra == last_spectra) return;
    last_spectra = tr.counters().spectra;
    const OrderLine line = tr.find_line(0.5, 12.0);
    EXPECT_NEAR(line.order, 3.2, 0.01);
    EXPECT_NEAR(line.amplitude, amplitude, 0.02 * amplitude);
    // A single line: every bin further than 4 bins from it holds under 1 % of its amplitude.
    const auto spec = tr.spectrum();
    const double bin = tr.spectrum_bin_order();
    for (std::size_t k = 1; k < spec.size(); ++k) {
      if (std::abs(static_cast<double>(k) * bin - line.order) > 4 * bin) {
        ASSERT_LT(spec[k], 0.01 * amplitude) << "order " << static_cast<double>(k) * bin;
      }
    }
    ++frames;
  });
  EXPECT_GT(frames, 10);  // the ramp holds many frames
  EXPECT_EQ(tr.counters().restarts, 0U);
  EXPECT_EQ(tr.counters().invalid_windows, 0U);
}

TEST(OrderTracking, IntegerOrdersAmplitudeAndPhaseAgainstKeyphasor) {
  const double fs = 25600.0;
  const Ramp ramp{5.0, 30.0, 2.0, 0.5};
  TrackerSettings st;
  OrderTracker tr(st, 1, fs);
  // 1x: 2 m/s^2 peaking 40 degrees after the keyphasor; 2x: 0.5 m/s^2 at 300 degrees; plus a
  // gear-mesh tone at 1230 Hz that would alias into the angle domain without the kernel.
  auto signal = [&](std::int64_t k) {
    const double t = static_cast<double>(k) / fs;
    const double th = 2.0 * kPi * ramp.cycles(t);
    return 2.0 * std::cos(th - 40.0 * kPi / 180) + 0.5 * std::cos(2 * th - 300.0 * kPi / 180) +
           3.0 * std::sin(2.0 * kPi * 1230.0 * t);
  };
  std::size_t n = 0;
  run(tr, ramp, fs, 12.0, signal, [&](std::span<const Revolution> revs) {
    for (const Revolution& r : revs) {
      EXPECT_NEAR(r.orders[0].amplitude, 2.0, 0.02);
      EXPECT_NEAR(r.orders[0].phase_deg, 40.0, 1.0);
      EXPECT_NEAR(r.orders[1].amplitude, 0.5, 0.01);
      EXPECT_NEAR(r.orders[1].phase_deg, 300.0, 2.0);
      // Mean speed of the window = speed at its middle under a constant acceleration (away
      // from the kinks of the profile).
      const double t = r.center_index / fs;
      if (t > ramp.t_hold + 1.0 && t < ramp.t_end_ramp() - 1.0) {
        EXPECT_NEAR(r.speed_hz, ramp.speed(t), 0.001 * ramp.speed(t));
      }
      ++n;
    }
  });
  EXPECT_GT(n, 100U);
}

// Single-degree-of-freedom rotor with unbalance: x'' + 2 zeta wn x' + wn^2 x = e w^2 cos(th - b);
// the accelerometer reads x''. Integrated with RK4 (the real, transient physics), compared with
// the steady-state formula.
TEST(RunUp, SdofResonanceCriticalSpeedAmplitudeAndPhase) {
  const double fs = 2048.0, fn = 12.5, zeta = 0.05, e = 1e-3, beta = 30.0 * kPi / 180.0;
  const double wn = 2.0 * kPi * fn;
  const Ramp ramp{2.0, 25.0, 0.05, 3.0};
  const double duration = ramp.t_end_ramp() + 2.0;
  auto force = [&](double t) {
    const double w = 2.0 * kPi * ramp.speed(t);
    return e * w * w * std::cos(2.0 * kPi * ramp.cycles(t) - beta);
  };
  auto deriv = [&](double t, double x, double v, double& dx, double& dv) {
    dx = v;
    dv = force(t) - 2.0 * zeta * wn * v - wn * wn * x;
  };
  const auto total = static_cast<std::size_t>(duration * fs);
  std::vector<double> acc(total);
  double x = 0, v = 0;
  const double h = 1.0 / fs;
  for (std::size_t k = 0; k < total; ++k) {
    const double t = static_cast<double>(k) * h;
    double k1x, k1v, k2x, k2v, k3x, k3v, k4x, k4v;
    deriv(t, x, v, k1x, k1v);
    acc[k] = k1v;
    deriv(t + h / 2, x + h / 2 * k1x, v + h / 2 * k1v, k2x, k2v);
    deriv(t + h / 2, x + h / 2 * k2x, v + h / 2 * k2v, k3x, k3v);
    deriv(t + h, x + h * k3x, v + h * k3v, k4x, k4v);
    x += h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x);
    v += h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v);
  }
  auto analytic_amp = [&](double f) {
    const double r = f / fn, w = 2.0 * kPi * f;
    return e * w * w * r * r /
           std::sqrt((1 - r * r) * (1 - r * r) + (2 * zeta * r) * (2 * zeta * r));
  };
  auto analytic_phase = [&](double f) {  // lag of x'' = -w^2 x behind the keyphasor, degrees
    const double r = f / fn;
    const double lag = beta + std::atan2(2 * zeta * r, 1 - r * r) + kPi;
    return std::fmod(lag * 180.0 / kPi, 360.0);
  };

  TrackerSettings st;
  st.orders = {1.0, 2.0};
  OrderTracker tr(st, 1, fs);
  TransientSettings ts;
  ts.low_hz = 2.5;
  ts.high_hz = 24.5;
  TransientCapture cap(ts, st.orders);
  bool done = false;
  Transient result;
  run(
      tr, ramp, fs, duration, [&](std::int64_t k) { return acc[static_cast<std::size_t>(k)]; },
      [&](std::span<const Revolution> revs) {
        for (const Revolution& r : revs) {
          if (cap.push(r)) {
            done = true;
            result = cap.result();
          }
        }
      });
  ASSERT_TRUE(done);
  EXPECT_TRUE(result.run_up);
  ASSERT_GT(result.rows.size(), 1000U);
  // The 1x curve within 3 % of the analytic response over the whole run-up, its phase within
  // 5 degrees.
  std::size_t checked = 0;
  for (const BodeRow& row : result.rows) {
    const double want = analytic_amp(row.speed_hz);
    ASSERT_NEAR(row.orders[0].amplitude, want, 0.03 * want) << row.speed_hz << " Hz";
    double dph = row.orders[0].phase_deg - analytic_phase(row.speed_hz);
    dph = std::remainder(dph, 360.0);
    ASSERT_LT(std::abs(dph), 5.0) << row.speed_hz << " Hz";
    ++checked;
  }
  EXPECT_EQ(checked, result.rows.size());
  // One resonance of 1x, at 12.5 Hz within 1 %; the phase has turned by 90 degrees there.
  std::vector<Resonance> ones;
  for (const Resonance& r : result.resonances) {
    if (r.order_index == 0) ones.push_back(r);
  }
  ASSERT_EQ(ones.size(), 1U);
  EXPECT_EQ(ones.size(), result.resonances.size()) << "2x carries no mode: nothing found there";
  EXPECT_NEAR(ones[0].critical_speed_hz, fn, 0.01 * fn);
  EXPECT_NEAR(ones[0].damping_ratio, zeta, 0.2 * zeta);
  EXPECT_GT(ones[0].phase_change_deg, 120.0);
  // At the critical speed the response lags its force by 90 degrees: the measured lag minus the
  // unbalance angle and the 180 degrees of x'' = -w^2 x.
  const BodeRow* at = &result.rows.front();
  for (const BodeRow& row : result.rows) {
    if (std::abs(row.speed_hz - fn) < std::abs(at->speed_hz - fn)) at = &row;
  }
  EXPECT_NEAR(std::remainder(at->orders[0].phase_deg - (beta * 180.0 / kPi + 180.0), 360.0), 90.0,
              5.0);
  // Files: CSV header names the orders; JSON holds the resonance.
  const std::string csv = to_csv(result);
  EXPECT_EQ(csv.substr(0, csv.find('\n')),
            "speed_hz,sample_index,1x_amplitude_m_s2,1x_phase_deg,2x_amplitude_m_s2,2x_phase_deg");
  const auto j = to_json(result, "ch");
  EXPECT_EQ(j["direction"], "run_up");
  EXPECT_EQ(j["rows"].size(), result.rows.size());
}

TEST(RunUp, CoastDownAndTurnBackAreToldApart) {
  TransientSettings ts;
  ts.low_hz = 5.0;
  ts.high_hz = 10.0;
  TransientCapture cap(ts, {1.0});
  auto rev = [](double speed) {
    Revolution r;
    r.speed_hz = speed;
    r.orders[0].amplitude = 1.0;
    return r;
  };
  // Up into the range and back down: aborted, nothing completed.
  for (double s : {4.0, 6.0, 7.0, 4.5}) EXPECT_FALSE(cap.push(rev(s)));
  EXPECT_EQ(cap.counters().aborted, 1U);
  // A coast-down from above through the range completes.
  bool done = false;
  for (double s = 12.0; s > 3.0 && !done; s -= 0.1) done = cap.push(rev(s));
  EXPECT_TRUE(done);
  EXPECT_EQ(cap.counters().completed, 1U);
  EXPECT_FALSE(cap.result().run_up);
  EXPECT_GT(cap.result().rows.size(), 40U);
  EXPECT_TRUE(cap.result().resonances.empty());  // a flat amplitude has no resonance
  // A NaN speed (tacho lost) while recording aborts.
  cap.push(rev(4.0));
  cap.push(rev(6.0));
  cap.push(rev(std::numeric_limits<double>::quiet_NaN()));
  EXPECT_EQ(cap.counters().aborted, 2U);
}

}  // namespace
}  // namespace vibfuse::orders
