#include "vibfuse/alarms/spectral.hpp"

#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

namespace vibfuse::alarms {

using config::Context;
using config::Schema;

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
}

std::string SpectralBandSettings::value_name() const {
  return "spectral_" + name + (spectrum == "velocity" ? "_mm_s" : "_m_s2");
}

const Schema<SpectralBandSettings>& SpectralBandSettings::schema() {
  static const Schema<SpectralBandSettings> s = [] {
    Schema<SpectralBandSettings> b("spectral band");
    b.field(
         "name", &SpectralBandSettings::name,
         {.doc = "Band name ([a-z0-9_]); the alarm is spectral_<name>_<unit>.", .required = true})
        .field("low_hz", &SpectralBandSettings::low_hz, {.doc = "Low edge, Hz.", .min = 0.0})
        .field("high_hz", &SpectralBandSettings::high_hz,
               {.doc = "High edge, Hz.", .positive = true})
        .field("low_order", &SpectralBandSettings::low_order,
               {.doc = "Low edge in orders of the shaft speed.", .min = 0.0})
        .field("high_order", &SpectralBandSettings::high_order,
               {.doc = "High edge in orders of the shaft speed.", .positive = true})
        .field("spectrum", &SpectralBandSettings::spectrum,
               {.doc = "acceleration (m/s^2), velocity (mm/s) or envelope (m/s^2).",
                .choices = {"acceleration", "velocity", "envelope"}})
        .field("alert", &SpectralBandSettings::alert,
               {.doc = "Alert level (sine amplitude of the highest line).", .positive = true})
        .field("danger", &SpectralBandSettings::danger, {.doc = "Danger level.", .positive = true})
        .field("learned", &SpectralBandSettings::learned,
               {.doc = "Levels from this band's baseline per operating state."})
        .field("hysteresis", &SpectralBandSettings::hysteresis,
               {.doc = "Clears below level*(1-hysteresis).", .min = 0.0, .max = 0.9})
        .field("on_delay_s", &SpectralBandSettings::on_delay_s, {.doc = "On-delay, s.", .min = 0.0})
        .field("off_delay_s", &SpectralBandSettings::off_delay_s,
               {.doc = "Off-delay, s.", .min = 0.0})
        .field("latch", &SpectralBandSettings::latch, {.doc = "Stay raised until acknowledged."})
        .check([](const SpectralBandSettings& v, const YAML::Node& n, const Context& c) {
          const bool hz = v.low_hz || v.high_hz;
          const bool ord = v.low_order || v.high_order;
          if (hz == ord) c.error(n, "give low_hz/high_hz or low_order/high_order");
          if (hz && (!v.low_hz || !v.high_hz || *v.high_hz <= *v.low_hz))
            c.error(n, "needs low_hz < high_hz");
          if (ord && (!v.low_order || !v.high_order || *v.high_order <= *v.low_order))
            c.error(n, "needs low_order < high_order");
          if (!v.alert && !v.learned) c.error(n, "needs alert (or learned)");
          if (v.alert && v.danger && *v.danger <= *v.alert)
            c.error(n, "danger must be above alert");
          for (const char ch : v.name) {
            if (!((ch >= 'a' && ch <= 'z') || (ch >= '0' && ch <= '9') || ch == '_')) {
              c.error(n, "name may hold only a-z, 0-9 and '_'");
              break;
            }
          }
        });
    return b;
  }();
  return s;
}

SpectralBands::SpectralBands(std::vector<SpectralBandSettings> bands,
                             const indicators::IndicatorSettings& ind)
    : bands_(std::move(bands)), value_(bands_.size(), kNaN), freq_(bands_.size(), kNaN) {
  for (const auto& b : bands_) {
    if (b.spectrum == "envelope" && !ind.envelope.enabled) {
      throw std::invalid_argument("spectral band '" + b.name +
                                  "': the envelope spectrum needs indicators.envelope.enabled");
    }
  }
}

void SpectralBands::compute(const indicators::ChannelEngine& e, double speed, bool valid) {
  for (std::size_t i = 0; i < bands_.size(); ++i) {
    const auto& b = bands_[i];
    value_[i] = kNaN;
    freq_[i] = kNaN;
    if (!valid) continue;
    double lo = 0, hi = 0;
    if (b.low_hz) {
      lo = *b.low_hz;
      hi = *b.high_hz;
    } else {
      if (!std::isfinite(speed) || speed <= 0) continue;  // no speed: the band is not placed
      lo = *b.low_order * speed;
      hi = *b.high_order * speed;
    }
    const bool env = b.spectrum == "envelope";
    const auto env_spec = e.envelope_spectrum();
    const double df = env ? e.envelope_bin_hz() : e.spectrum_bin_hz();
    const std::size_t bins = env ? env_spec.size() : e.spectrum_bins();
    if (!(df > 0) || bins < 2) continue;
    // Bins whose centre lies in [lo, hi]; never DC, never beyond the spectrum.
    const auto k0 = std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(lo / df)));
    const auto k1 = std::min(bins - 1, static_cast<std::size_t>(std::floor(hi / df)));
    double best = -1.0;
    std::size_t at = 0;
    for (std::size_t k = k0; k <= k1; ++k) {
      double a = env ? env_spec[k] : e.spectrum_amplitude(k);
      if (b.spectrum == "velocity") {
        a = a / (2.0 * std::numbers::pi * static_cast<double>(k) * df) * 1e3;  // m/s^2 -> mm/s
      }
      if (a > best) {
        best = a;
        at = k;
      }
    }
    if (best >= 0) {
      value_[i] = best;
      freq_[i] = static_cast<double>(at) * df;
    }
  }
}

}  // namespace vibfuse::alarms
