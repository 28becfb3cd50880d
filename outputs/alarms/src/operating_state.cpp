#include "vibfuse/alarms/operating_state.hpp"

#include <cmath>
#include <sstream>

namespace vibfuse::alarms {

using config::Context;
using config::Schema;

bool StateSettings::matches(double speed, double process) const {
  auto in = [](double v, const std::optional<double>& lo, const std::optional<double>& hi) {
    if (!lo && !hi) return true;
    if (!std::isfinite(v)) return false;
    return (!lo || v >= *lo) && (!hi || v < *hi);
  };
  return in(speed, min_speed_hz, max_speed_hz) && in(process, min_process, max_process);
}

std::string StateSettings::fingerprint() const {
  std::ostringstream o;
  o.precision(17);
  auto b = [&o](const std::optional<double>& v) {
    if (v) {
      o << *v;
    } else {
      o << '-';
    }
  };
  o << "speed:";
  b(min_speed_hz);
  o << ',';
  b(max_speed_hz);
  o << ";process:";
  b(min_process);
  o << ',';
  b(max_process);
  return o.str();
}

const Schema<StateSettings>& StateSettings::schema() {
  static const Schema<StateSettings> s = [] {
    Schema<StateSettings> st("state");
    st.field("name", &StateSettings::name,
             {.doc = "State name (a label value: [A-Za-z0-9_]).", .required = true})
        .field("min_speed_hz", &StateSettings::min_speed_hz,
               {.doc = "Shaft speed at or above this, Hz.", .min = 0.0})
        .field("max_speed_hz", &StateSettings::max_speed_hz,
               {.doc = "Shaft speed below this, Hz.", .positive = true})
        .field("min_process", &StateSettings::min_process,
               {.doc = "Process value at or above this (its unit)."})
        .field("max_process", &StateSettings::max_process,
               {.doc = "Process value below this (its unit)."})
        .check([](const StateSettings& v, const YAML::Node& n, const Context& c) {
          if (v.name.empty() || v.name == kUnknownState) {
            c.error(n, "name must be non-empty and not 'unknown'");
          }
          for (const char ch : v.name) {
            const bool ok = (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') ||
                            (ch >= '0' && ch <= '9') || ch == '_';
            if (!ok) {
              c.error(n, "name may hold only letters, digits and '_'");
              break;
            }
          }
          if (v.min_speed_hz && v.max_speed_hz && *v.max_speed_hz <= *v.min_speed_hz)
            c.error(n, "max_speed_hz must be above min_speed_hz");
          if (v.min_process && v.max_process && *v.max_process <= *v.min_process)
            c.error(n, "max_process must be above min_process");
        });
    return st;
  }();
  return s;
}

const Schema<StatesSettings>& StatesSettings::schema() {
  static const Schema<StatesSettings> s = [] {
    Schema<StatesSettings> st("states");
    st.field(
          "list", &StatesSettings::list,
          {.doc = "Named states; the first whose ranges match is the candidate.", .required = true})
        .field("min_dwell_s", &StatesSettings::min_dwell_s,
               {.doc = "A candidate must hold this long before the state changes, s.", .min = 0.0})
        .field("settle_s", &StatesSettings::settle_s,
               {.doc = "Learnt levels are judged and learnt only this long after a change, s.",
                .min = 0.0})
        .field("process_indicator", &StatesSettings::process_indicator,
               {.doc = "Indicator of the channel used as process value (e.g. a band RMS that "
                       "follows the load)."})
        .check([](const StatesSettings& v, const YAML::Node& n, const Context& c) {
          if (v.list.empty()) c.error(n, "list needs at least one state");
          for (std::size_t i = 0; i < v.list.size(); ++i) {
            for (std::size_t j = 0; j < i; ++j) {
              if (v.list[i].name == v.list[j].name)
                c.error(n, "state '" + v.list[i].name + "' is listed twice");
            }
          }
        });
    return st;
  }();
  return s;
}

OperatingStateMachine::OperatingStateMachine(StatesSettings s) : cfg_(std::move(s)) {}

const std::string& OperatingStateMachine::name(std::size_t i) const {
  return i < cfg_.list.size() ? cfg_.list[i].name : unknown_;
}

bool OperatingStateMachine::update(double t_s, double speed_hz, double process) {
  if (!std::isfinite(t_s) || !std::isfinite(speed_hz)) return false;
  std::size_t cand = kUnknown;
  for (std::size_t i = 0; i < cfg_.list.size(); ++i) {
    if (cfg_.list[i].matches(speed_hz, process)) {
      cand = i;
      break;
    }
  }
  if (cand == state_) {
    has_pending_ = false;  // back inside the current range: the dwell starts over next time
    return false;
  }
  if (!has_pending_ || pending_ != cand) {
    has_pending_ = true;
    pending_ = cand;
    pending_since_s_ = t_s;
  }
  if (t_s - pending_since_s_ < cfg_.min_dwell_s) return false;
  state_ = cand;
  has_pending_ = false;
  since_s_ = t_s;
  ++transitions_;
  return true;
}

bool OperatingStateMachine::settled(double t_s) const {
  return state_ != kUnknown && !has_pending_ && t_s - since_s_ >= cfg_.settle_s;
}

}  // namespace vibfuse::alarms
