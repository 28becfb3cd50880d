#include "vibfuse/alarms/baseline.hpp"

#include <algorithm>
#include <cmath>

#include "vibfuse/alarms/settings.hpp"

namespace vibfuse::alarms {

using config::Context;
using config::Schema;

namespace {
// Scales the median absolute deviation to the standard deviation of a normal distribution.
constexpr double kMadToSigma = 1.4826;

double median_of(std::vector<double>& v) {
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  double m = *mid;
  if (v.size() % 2 == 0) m = 0.5 * (m + *std::max_element(v.begin(), mid));
  return m;
}
}  // namespace

const Schema<LearnedSettings>& LearnedSettings::schema() {
  static const Schema<LearnedSettings> s = [] {
    Schema<LearnedSettings> l("learned");
    l.field("method", &LearnedSettings::method,
            {.doc = "iso_20816 (baseline + 0.25 x zone B/C, capped at 1.25 x B/C) or statistical "
                    "(median + k x robust spread).",
             .choices = {"iso_20816", "statistical"}})
        .field("zone_bc", &LearnedSettings::zone_bc,
               {.doc = "Zone B/C boundary, indicator's unit.", .positive = true})
        .field("zone_cd", &LearnedSettings::zone_cd,
               {.doc = "Zone C/D boundary, indicator's unit.", .positive = true})
        .field("iso_group", &LearnedSettings::iso_group,
               {.doc = "Zones from ISO 10816-3 group 1 or 2 (velocity_rms_mm_s only).",
                .min = 1,
                .max = 2})
        .field("iso_foundation", &LearnedSettings::iso_foundation,
               {.doc = "With iso_group: rigid or flexible.", .choices = {"rigid", "flexible"}})
        .field("danger_factor", &LearnedSettings::danger_factor,
               {.doc = "Danger = this x alert instead of zone C/D.", .min = 1.0})
        .field("alert_spreads", &LearnedSettings::alert_spreads,
               {.doc = "statistical: alert = median + this x spread.", .positive = true})
        .field("danger_spreads", &LearnedSettings::danger_spreads,
               {.doc = "statistical: danger = median + this x spread.", .positive = true})
        .field("min_spread_fraction", &LearnedSettings::min_spread_fraction,
               {.doc = "statistical: spread at least this fraction of the median.", .min = 0.0})
        .check([](const LearnedSettings& v, const YAML::Node& n, const Context& c) {
          if (v.zone_bc && v.zone_cd && *v.zone_cd <= *v.zone_bc)
            c.error(n, "zone_cd must be above zone_bc");
          if (v.method == "statistical" && v.danger_spreads <= v.alert_spreads)
            c.error(n, "danger_spreads must be above alert_spreads");
          if (v.zone_bc.has_value() != v.zone_cd.has_value() && !v.iso_group)
            c.error(n, "give both zone_bc and zone_cd (or iso_group)");
        });
    return l;
  }();
  return s;
}

const Schema<BaselineSettings>& BaselineSettings::schema() {
  static const Schema<BaselineSettings> s = [] {
    Schema<BaselineSettings> b("baselines");
    b.field("learn_s", &BaselineSettings::learn_s,
            {.doc = "Running time in a state needed to learn its baseline, s.", .positive = true})
        .field("max_samples", &BaselineSettings::max_samples,
               {.doc = "Windows kept per indicator and state (thinned 2:1 when full).",
                .min = 16,
                .max = 65536})
        .field("min_samples", &BaselineSettings::min_samples,
               {.doc = "Fewer windows never complete a baseline.", .min = 1, .max = 65536})
        .field("file", &BaselineSettings::file,
               {.doc = "File the baselines persist in (versioned JSON, atomic replace); empty: "
                       "not persisted."})
        .field("save_period_s", &BaselineSettings::save_period_s,
               {.doc = "A changed baseline set is written this often (and at stop), s.",
                .positive = true})
        .field("relearn_id", &BaselineSettings::relearn_id,
               {.doc = "Change it and reload (SIGHUP) to discard every stored baseline once."})
        .check([](const BaselineSettings& v, const YAML::Node& n, const Context& c) {
          if (v.min_samples > v.max_samples) c.error(n, "min_samples must be <= max_samples");
        });
    return b;
  }();
  return s;
}

std::optional<ZoneBoundaries> zone_boundaries(const LearnedSettings& s,
                                              const std::string& indicator) {
  if (s.zone_bc && s.zone_cd) return ZoneBoundaries{*s.zone_bc, *s.zone_cd};
  if (s.iso_group && indicator == "velocity_rms_mm_s") {
    const auto z = iso_10816_3_zones(*s.iso_group, s.iso_foundation.value_or("rigid") == "rigid");
    return ZoneBoundaries{s.zone_bc.value_or(z.bc), s.zone_cd.value_or(z.cd)};
  }
  return std::nullopt;
}

AlarmLevels iso_20816_levels(double baseline, const ZoneBoundaries& z,
                             std::optional<double> danger_factor, AlarmLevels timing) {
  AlarmLevels l = timing;
  l.alert = std::min(baseline + 0.25 * z.bc, 1.25 * z.bc);
  l.danger = danger_factor ? *danger_factor * l.alert : z.cd;
  // A baseline already near zone C/D would put alert above danger: danger is never below alert.
  if (*l.danger <= l.alert) l.danger = l.alert * 1.0001;
  return l;
}

AlarmLevels learned_levels(const LearnedSettings& s, const std::optional<ZoneBoundaries>& z,
                           const BaselineLearner& b, AlarmLevels timing) {
  if (s.method == "iso_20816" && z)
    return iso_20816_levels(b.median(), *z, s.danger_factor, timing);
  AlarmLevels l = timing;
  const double spread = std::max(b.spread(), s.min_spread_fraction * std::abs(b.median()));
  l.alert = b.median() + s.alert_spreads * spread;
  l.danger = b.median() + s.danger_spreads * spread;
  if (s.danger_factor) l.danger = *s.danger_factor * l.alert;
  if (*l.danger <= l.alert) l.danger = l.alert * 1.0001;
  return l;
}

BaselineLearner::BaselineLearner(const BaselineSettings& s, std::string fingerprint)
    : learn_s_(s.learn_s),
      cap_(s.max_samples),
      min_samples_(s.min_samples),
      fingerprint_(std::move(fingerprint)) {
  samples_.reserve(cap_);
  scratch_.reserve(cap_);
}

void BaselineLearner::reset() {
  samples_.clear();
  seen_ = 0;
  stride_ = 1;
  learned_s_ = 0.0;
  done_ = false;
  median_ = spread_ = 0.0;
}

double BaselineLearner::progress() const {
  return done_ ? 1.0 : std::min(1.0, learned_s_ / learn_s_);
}

bool BaselineLearner::add(double value, double dt_s) {
  if (done_ || !std::isfinite(value)) return false;
  if (std::isfinite(dt_s) && dt_s > 0) learned_s_ += dt_s;
  // Keep every stride-th window; a full reservoir drops every other sample and doubles the
  // stride, so the kept windows stay evenly spread over the whole learning period.
  if (seen_++ % stride_ == 0) {
    if (samples_.size() == cap_) {
      std::size_t w = 0;
      for (std::size_t i = 0; i < samples_.size(); i += 2) samples_[w++] = samples_[i];
      samples_.resize(w);
      stride_ *= 2;
    }
    if (samples_.size() < cap_) samples_.push_back(value);
  }
  if (learned_s_ >= learn_s_ && samples_.size() >= min_samples_) {
    finish();
    return true;
  }
  return false;
}

void BaselineLearner::finish() {
  scratch_.assign(samples_.begin(), samples_.end());
  median_ = median_of(scratch_);
  for (auto& v : scratch_) v = std::abs(v - median_);
  spread_ = kMadToSigma * median_of(scratch_);
  done_ = true;
}

BaselineRecord BaselineLearner::record() const {
  BaselineRecord r;
  r.fingerprint = fingerprint_;
  r.learned_s = learned_s_;
  r.done = done_;
  r.median = median_;
  r.spread = spread_;
  r.seen = seen_;
  r.stride = stride_;
  r.samples = samples_;
  return r;
}

bool BaselineLearner::restore(const BaselineRecord& r) {
  if (r.fingerprint != fingerprint_ || r.samples.size() > cap_ || r.stride == 0 ||
      !std::isfinite(r.learned_s) || r.learned_s < 0 || !std::isfinite(r.median) ||
      !std::isfinite(r.spread) || r.spread < 0 ||
      std::any_of(r.samples.begin(), r.samples.end(), [](double v) { return !std::isfinite(v); })) {
    return false;
  }
  if (r.done && r.samples.empty()) return false;
  samples_.assign(r.samples.begin(), r.samples.end());
  seen_ = r.seen;
  stride_ = r.stride;
  learned_s_ = r.learned_s;
  done_ = r.done;
  median_ = r.median;
  spread_ = r.spread;
  // A learning period shortened in the config completes at the next window; a stored finished
  // baseline is taken as it was (its statistics, not a recomputation).
  return true;
}

}  // namespace vibfuse::alarms
