// The overview and trend routes: views of the metric families, so the UI reads exactly what
// Prometheus scrapes (one metrics table) and no publisher needs another way to export state.
#include <cmath>
#include <nlohmann/json.hpp>

#include "vibfuse/outputs/indicator_series.hpp"
#include "vibfuse/web/routes.hpp"

namespace vibfuse::web {

namespace {

using nlohmann::json;

const std::string* label(const prometheus::ClientMetric& m, std::string_view name) {
  for (const auto& l : m.label) {
    if (l.name == name) return &l.value;
  }
  return nullptr;
}

double value_of(const prometheus::MetricFamily& f, const prometheus::ClientMetric& m) {
  return f.type == prometheus::MetricType::Counter ? m.counter.value : m.gauge.value;
}

/// JSON has no NaN: an indicator not computed yet is null.
json number(double v) {
  return std::isfinite(v) ? json(v) : json(nullptr);
}

std::string dump(const json& j) {
  return j.dump(-1, ' ', false, json::error_handler_t::replace) + "\n";
}

}  // namespace

Reply overview_reply(const std::vector<prometheus::MetricFamily>& families,
                     const std::vector<outputs::ChannelInfo>& channels) {
  std::map<std::string, json> by_name;
  for (const auto& c : channels) {
    json j;
    j["name"] = c.name;
    j["fs_hz"] = c.fs_hz;
    j["labels"] = c.labels;
    j["indicators"] = json::object();
    j["alarms"] = json::array();
    j["degraded"] = nullptr;
    j["alarms_suppressed"] = nullptr;
    j["machine_running"] = nullptr;
    j["shaft_speed_hz"] = nullptr;
    j["bearing_defects_hz"] = json::object();
    j["acknowledgements"] = 0;
    by_name.emplace(c.name, std::move(j));
  }
  for (const auto& f : families) {
    for (const auto& m : f.metric) {
      const std::string* ch = label(m, "channel");
      if (ch == nullptr) continue;
      const auto it = by_name.find(*ch);
      if (it == by_name.end()) continue;
      json& j = it->second;
      const double v = value_of(f, m);
      if (const auto r = outputs::indicator_of_series(f.name, m)) {
        j["indicators"][r->name] = number(r->value);  // the indicator's own unit (mm/s, µm)
      } else if (f.name == "vibfuse_alarm_state") {
        const auto* al = label(m, "alarm");
        const auto* kind = label(m, "kind");
        j["alarms"].push_back(
            {{"alarm", al ? *al : ""}, {"kind", kind ? *kind : ""}, {"level", number(v)}});
      } else if (f.name == "vibfuse_channel_degraded") {
        j["degraded"] = number(v);
      } else if (f.name == "vibfuse_alarms_suppressed") {
        j["alarms_suppressed"] = number(v);
      } else if (f.name == "vibfuse_machine_running") {
        j["machine_running"] = number(v);
      } else if (f.name == "vibfuse_shaft_speed_hz") {
        j["shaft_speed_hz"] = number(v);
      } else if (f.name == "vibfuse_bearing_defect_hz") {
        if (const auto* d = label(m, "defect")) j["bearing_defects_hz"][*d] = number(v);
      } else if (f.name == "vibfuse_alarm_acknowledgements_total") {
        j["acknowledgements"] = v;
      }
    }
  }
  json out;
  out["channels"] = json::array();
  for (const auto& c : channels) out["channels"].push_back(std::move(by_name[c.name]));
  return json_reply(dump(out));
}

void TrendStore::sample(const std::vector<prometheus::MetricFamily>& families, double time_s) {
  const auto& wanted = trended_indicators();
  std::map<std::string, std::map<std::string, double>> now;
  for (const auto& f : families) {
    for (const auto& m : f.metric) {
      const std::string* ch = label(m, "channel");
      if (ch == nullptr) continue;
      const auto r = outputs::indicator_of_series(f.name, m);
      if (!r || std::find(wanted.begin(), wanted.end(), r->name) == wanted.end()) continue;
      now[*ch][r->name] = r->value;
    }
  }
  for (auto& [ch, values] : now) {
    Series& s = by_channel_[ch];
    if (s.time_s.capacity() == 0) s.time_s.set_capacity(points_);
    s.time_s.push_back(time_s);
    // Every series of a channel has one value per time, NaN where the indicator was missing.
    for (const auto& ind : wanted) {
      auto& d = s.values[ind];
      if (d.capacity() == 0) d.set_capacity(points_);
      const auto it = values.find(ind);
      d.push_back(it == values.end() ? std::nan("") : it->second);
    }
  }
}

Reply TrendStore::reply(const std::string& channel) const {
  const auto it = by_channel_.find(channel);
  if (it == by_channel_.end()) {
    return json_error(404, "no trend for channel '" + channel + "' (yet)", "bad_query");
  }
  json out;
  out["channel"] = channel;
  out["time_s"] = std::vector<double>(it->second.time_s.begin(), it->second.time_s.end());
  out["series"] = json::object();
  for (const auto& [k, d] : it->second.values) {
    json a = json::array();
    for (const double v : d) a.push_back(number(v));
    out["series"][k] = std::move(a);
  }
  return json_reply(dump(out));
}

}  // namespace vibfuse::web
