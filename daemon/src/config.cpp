// load_config: the cross-checks between the configuration's sections, run on whatever parsed so
// one pass reports every error with its position: streams fed by exactly one source, channels
// naming existing streams at an integer rate ratio, labels, tachos, process-value streams, and
// every plugin's own settings. The section schemas and the fusion-parameter mapping are in
// config_model.cpp.
// Over 400 lines: one CrossChecks method per section; splitting the class would scatter the
// one pass that reports every error.
#include "vibfuse/daemon/config.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <regex>
#include <set>
#include <unordered_map>

#include "vibfuse/acquisition/host.hpp"

namespace vibfuse::daemon {

using config::Context;

namespace {

/// `map[key]`, or a null node when absent: yaml-cpp's const lookup of a missing key yields a
/// "zombie" node that throws on everything but IsDefined().
YAML::Node get(const YAML::Node& map, const char* key) {
  if (!map.IsDefined() || !map.IsMap()) return YAML::Node();
  const YAML::Node v = map[key];
  return v.IsDefined() ? v : YAML::Node();
}

bool name_is(const YAML::Node& item, const std::string& name) {
  const YAML::Node n = get(item, "name");
  return n.IsScalar() && n.Scalar() == name;
}

/// The items of a list by their `name:` (the YAML nodes, for error positions), indexed once:
/// looking each configured item up by scanning the list made `--check-config` quadratic in the
/// number of channels (15 s for 5 000). The first item of a name wins; duplicates are reported
/// by check_unique. Read-only after construction.
class NamedItems {
 public:
  explicit NamedItems(const YAML::Node& seq) : seq_(seq) {
    if (!seq.IsSequence()) return;
    index_.reserve(seq.size());
    for (std::size_t i = 0; i < seq.size(); ++i) {
      const YAML::Node n = get(seq[i], "name");
      if (n.IsScalar()) index_.emplace(n.Scalar(), i);
    }
  }
  /// The item named `name` and its position; the list itself (position 0) when none is.
  YAML::Node find(const std::string& name, std::size_t* index) const {
    const auto it = index_.find(name);
    if (it == index_.end()) {
      *index = 0;
      return seq_;
    }
    *index = it->second;
    return seq_[it->second];
  }

 private:
  YAML::Node seq_;
  std::unordered_map<std::string, std::size_t> index_;
};

YAML::Node at_key(const YAML::Node& map, const char* key) {
  const YAML::Node v = get(map, key);
  return v.IsDefined() && !v.IsNull() ? v : map;
}

template <class Item>
void check_unique(const std::vector<Item>& items, const YAML::Node& seq, const Context& c) {
  std::set<std::string> seen;
  for (std::size_t i = 0; i < items.size(); ++i) {
    if (items[i].name.empty()) continue;
    if (!seen.insert(items[i].name).second) {
      // Report at the second occurrence: find it by counting.
      std::size_t found = 0;
      if (seq.IsSequence()) {
        for (std::size_t j = 0; j < seq.size(); ++j) {
          const YAML::Node n = seq[j];
          if (name_is(n, items[i].name) && ++found == 2) {
            c.index(j).child("name").error(get(n, "name"),
                                           "duplicate name '" + items[i].name + "'");
            break;
          }
        }
      }
      if (found < 2) c.error(seq, "duplicate name '" + items[i].name + "'");
    }
  }
}

bool valid_label_name(const std::string& s) {
  static const std::regex re("^[a-zA-Z_][a-zA-Z0-9_]*$");
  return std::regex_match(s, re) && s.rfind("__", 0) != 0;
}

void parse_labels(ChannelConfig& ch, const Context& c) {
  ch.label_map.clear();
  if (!ch.labels.present()) return;
  const YAML::Node& n = ch.labels.node;
  const Context lc = c.child("labels");
  if (!n.IsMap()) {
    lc.error(n, "expected a map of label name to value, got " + config::detail::describe_kind(n));
    return;
  }
  for (const auto& kv : n) {
    const std::string key = kv.first.Scalar();
    const Context kc = lc.child(key);
    if (!valid_label_name(key)) {
      kc.error(kv.first, "not a valid Prometheus label name ([a-zA-Z_][a-zA-Z0-9_]*, no __)");
      continue;
    }
    // The daemon's and the monitoring publisher's own label names (docs/metrics.md).
    if (key == "channel" || key == "stream" || key == "reason" || key == "source" ||
        key == "publisher" || key == "indicator" || key == "alarm" || key == "level" ||
        key == "defect" || key == "band" || key == "sensor" || key == "state") {
      kc.error(kv.first, "'" + key + "' is set by the daemon and cannot be a static label");
      continue;
    }
    if (!kv.second.IsScalar()) {
      kc.error(kv.second, "expected a string, got " + config::detail::describe_kind(kv.second));
      continue;
    }
    ch.label_map[key] = kv.second.Scalar();
  }
}

/// One load_config pass over a parsed configuration: its YAML lists indexed by name (for error
/// positions), the streams by name, and one check per section. Lives for one call; not shared.
class CrossChecks {
 public:
  CrossChecks(const YAML::Node& root, DaemonConfig& cfg, const Context& c)
      : cfg_(cfg),
        c_(c),
        src_seq_(get(root, "sources")),
        str_seq_(get(root, "streams")),
        ch_seq_(get(root, "channels")),
        pub_seq_(get(get(root, "outputs"), "publishers")),
        src_items_(src_seq_),
        str_items_(str_seq_),
        ch_items_(ch_seq_),
        pub_items_(pub_seq_) {
    check_unique(cfg.sources, src_seq_, c.child("sources"));
    check_unique(cfg.streams, str_seq_, c.child("streams"));
    check_unique(cfg.channels, ch_seq_, c.child("channels"));
    check_unique(cfg.outputs.publishers, pub_seq_, c.child("outputs").child("publishers"));
    // Streams by name, for the same reason as NamedItems (DaemonConfig::find_stream scans).
    stream_named_.reserve(cfg.streams.size());
    for (const auto& st : cfg.streams) stream_named_.emplace(st.name, &st);
  }

  /// Sources: known type, valid settings, and each declared stream fed by exactly one source.
  void sources(const PluginRegistries& registries) {
    std::map<std::string, std::string> fed_by;  // stream -> source
    bool all_sources_known = true;              // else "no source produces" would be a false alarm
    for (auto& src : cfg_.sources) {
      std::size_t i = 0;
      const YAML::Node n = src_items_.find(src.name, &i);
      const Context sc = c_.child("sources").index(i);
      const auto* desc = registries.sources.find(src.type);
      if (desc == nullptr) {
        std::string known;
        for (const auto& t : registries.sources.types()) known += (known.empty() ? "" : ", ") + t;
        sc.child("type").error(at_key(n, "type"),
                               "unknown source type '" + src.type + "' (known: " + known + ")");
        all_sources_known = false;
        continue;
      }
      config::RawNode settings = src.settings;
      if (settings.path.empty()) settings.path = sc.child("settings").path;
      if (!settings.node.IsDefined()) settings.node = YAML::Node(YAML::NodeType::Map);
      auto names = acquisition::validate_source(*desc, settings, sc.child("settings"));
      if (!names) {
        all_sources_known = false;
        continue;
      }
      src.streams = *names;
      for (const auto& s : src.streams) {
        if (find_stream(s) == nullptr) {
          sc.child("settings")
              .error(at_key(n, "settings"), "this source produces stream '" + s +
                                                "', which is not declared under "
                                                "streams:");
        }
        auto [it, fresh] = fed_by.emplace(s, src.name);
        if (!fresh) {
          sc.child("settings")
              .error(at_key(n, "settings"), "stream '" + s + "' is already fed by source '" +
                                                it->second +
                                                "'; each stream needs exactly one source");
        }
      }
    }
    if (cfg_.sources.size() != (src_seq_.IsSequence() ? src_seq_.size() : 0)) {
      all_sources_known = false;
    }
    if (!all_sources_known) return;
    for (const auto& st : cfg_.streams) {
      std::size_t i = 0;
      const YAML::Node n = str_items_.find(st.name, &i);
      if (fed_by.find(st.name) == fed_by.end()) {
        c_.child("streams").index(i).child("name").error(
            at_key(n, "name"), "no source produces stream '" + st.name + "'");
      }
    }
  }

  /// Channels: existing sample streams, each fused by one channel, labels, tacho, rate ratio and
  /// the fusion core's own verdict on the parameters.
  void channels() {
    if (ch_seq_.IsSequence() && ch_seq_.size() == 0) {
      c_.child("channels").error(ch_seq_, "at least one channel is needed");
    }
    for (auto& ch : cfg_.channels) {
      std::size_t i = 0;
      const YAML::Node n = ch_items_.find(ch.name, &i);
      const Context cc = c_.child("channels").index(i);
      parse_labels(ch, cc);
      const StreamConfig* hi = find_stream(ch.high);
      const StreamConfig* lo = find_stream(ch.low);
      if (hi == nullptr) {
        cc.child("high").error(at_key(n, "high"), "no stream named '" + ch.high + "'");
      }
      if (lo == nullptr) {
        cc.child("low").error(at_key(n, "low"), "no stream named '" + ch.low + "'");
      }
      if (hi != nullptr && lo != nullptr && hi == lo) {
        cc.child("low").error(at_key(n, "low"), "high and low must be different streams");
        continue;
      }
      channel_streams(ch, n, cc, {{{"high", hi}, {"low", lo}}});
      if (!ch.tacho.empty()) channel_tacho(ch, n, cc, hi);
      if (hi != nullptr && lo != nullptr && hi->rate_hz > 0 && lo->rate_hz > 0) {
        channel_ratio(ch, n, cc, *hi, *lo);
      }
    }
  }

  /// Process-value streams: a stream of their own, read by the fusion thread beside the
  /// channels (several channels of one machine may share one); never one a channel fuses.
  void process_streams() {
    for (const auto& ch : cfg_.channels) {
      if (ch.process_stream.empty()) continue;
      std::size_t i = 0;
      const YAML::Node n = ch_items_.find(ch.name, &i);
      const Context pc = c_.child("channels").index(i).child("process_stream");
      const YAML::Node at = at_key(n, "process_stream");
      const StreamConfig* p = find_stream(ch.process_stream);
      if (p == nullptr) {
        pc.error(at, "no stream named '" + ch.process_stream + "'");
      } else if (p->kind != "samples") {
        pc.error(at, "stream '" + p->name + "' is a pulse stream");
      } else if (const auto it = used_by_.find(p->name); it != used_by_.end()) {
        pc.error(at, "stream '" + p->name + "' is fused by channel '" + it->second +
                         "'; a process value needs a stream of its own");
      }
    }
  }

  /// Publishers: known type, and settings the plugin itself accepts (it is built once aside).
  void publishers(const PluginRegistries& registries, const config::Diagnostics& diag) {
    for (const auto& pub : cfg_.outputs.publishers) {
      std::size_t i = 0;
      const YAML::Node n = pub_items_.find(pub.name, &i);
      const Context pc = c_.child("outputs").child("publishers").index(i);
      const auto* desc = registries.find_publisher(pub.type);
      if (desc == nullptr) {
        std::string known;
        for (const auto& d : registries.publishers) known += (known.empty() ? "" : ", ") + d.type;
        pc.child("type").error(at_key(n, "type"),
                               "unknown publisher type '" + pub.type + "' (known: " + known + ")");
        continue;
      }
      config::RawNode settings = pub.settings;
      if (!settings.node.IsDefined()) settings.node = YAML::Node(YAML::NodeType::Map);
      try {
        const std::size_t before = diag.items().size();
        auto instance = desc->create(settings, pc.child("settings"));
        if (!instance && diag.items().size() == before) {
          pc.child("settings").error(at_key(n, "settings"), "invalid settings");
        }
      } catch (const std::exception& e) {
        pc.child("settings").error(at_key(n, "settings"), e.what());
      }
    }
  }

 private:
  using Ends = std::array<std::pair<const char*, const StreamConfig*>, 2>;

  const StreamConfig* find_stream(const std::string& name) const {
    const auto it = stream_named_.find(name);
    return it == stream_named_.end() ? nullptr : it->second;
  }

  void channel_streams(const ChannelConfig& ch, const YAML::Node& n, const Context& cc,
                       const Ends& ends) {
    for (const auto& [key, s] : ends) {
      if (s == nullptr) continue;
      if (s->kind != "samples") {
        cc.child(key).error(at_key(n, key), "stream '" + s->name + "' is a pulse stream");
      }
      auto [it, fresh] = used_by_.emplace(s->name, ch.name);
      if (!fresh) {
        cc.child(key).error(
            at_key(n, key),
            "stream '" + s->name + "' is already used by channel '" + it->second + "'");
      }
    }
  }

  void channel_tacho(const ChannelConfig& ch, const YAML::Node& n, const Context& cc,
                     const StreamConfig* hi) const {
    const StreamConfig* t = find_stream(ch.tacho);
    if (t == nullptr || t->kind != "pulses") {
      cc.child("tacho").error(at_key(n, "tacho"),
                              "no stream of kind: pulses named '" + ch.tacho + "'");
    } else if (hi != nullptr && t->rate_hz != hi->rate_hz) {
      cc.child("tacho").error(at_key(n, "tacho"),
                              "pulse stream '" + t->name + "' counts at " +
                                  YAML::Node(t->rate_hz).Scalar() + " Hz, the high stream at " +
                                  YAML::Node(hi->rate_hz).Scalar() +
                                  " Hz; pulse positions must be on the high stream's clock");
    }
  }

  static void channel_ratio(const ChannelConfig& ch, const YAML::Node& n, const Context& cc,
                            const StreamConfig& hi, const StreamConfig& lo) {
    const double q = hi.rate_hz / lo.rate_hz;
    const double rq = std::round(q);
    const Context rc = cc.child("ratio");
    if (rq < 1 || std::abs(q - rq) > 1e-9 * q) {
      rc.error(at_key(n, "ratio"), "rate of '" + hi.name + "' / rate of '" + lo.name +
                                       "' = " + YAML::Node(q).Scalar() +
                                       " is not an integer; both sensors must share one clock");
      return;
    }
    if (ch.ratio != 0 && static_cast<int>(rq) != ch.ratio) {
      rc.error(at_key(n, "ratio"), "ratio " + std::to_string(ch.ratio) + " does not match " +
                                       YAML::Node(hi.rate_hz).Scalar() + " Hz / " +
                                       YAML::Node(lo.rate_hz).Scalar() +
                                       " Hz = " + std::to_string(static_cast<int>(rq)));
    } else if (rq < 2) {
      rc.error(at_key(n, "ratio"), "the high stream must be faster than the low stream");
    }
    // The fusion core validates its parameters itself; ask it now so a bad combination is a
    // config error with a position rather than a failure at start.
    if (ch.ratio >= 1 && static_cast<int>(rq) == ch.ratio) {
      try {
        fusion::Channel probe(channel_params(ch, hi.rate_hz));
      } catch (const std::exception& e) {
        cc.child("fusion").error(at_key(n, "fusion"), e.what());
      }
    }
  }

  DaemonConfig& cfg_;
  const Context& c_;
  YAML::Node src_seq_, str_seq_, ch_seq_, pub_seq_;
  NamedItems src_items_, str_items_, ch_items_, pub_items_;
  std::unordered_map<std::string, const StreamConfig*> stream_named_;
  std::map<std::string, std::string> used_by_;  // stream -> the channel fusing it
};

}  // namespace

std::optional<DaemonConfig> load_config(const YAML::Node& root, config::Diagnostics& diag,
                                        const PluginRegistries& registries) {
  const Context c{diag, ""};
  if (!root.IsDefined()) return std::nullopt;  // load_file already reported why
  DaemonConfig cfg;
  DaemonConfig::schema().parse_into(root, cfg, c);
  if (!root.IsMap()) return std::nullopt;
  // Cross-checks run on whatever parsed, so one pass reports everything.
  CrossChecks checks(root, cfg, c);
  checks.sources(registries);
  checks.channels();
  checks.process_streams();
  checks.publishers(registries, diag);
  if (!diag.ok()) return std::nullopt;
  return cfg;
}

std::optional<DaemonConfig> load_config_file(const std::string& path, config::Diagnostics& diag,
                                             const PluginRegistries& registries) {
  const YAML::Node root = config::load_file(path, diag);
  if (!diag.ok()) return std::nullopt;
  try {
    return load_config(root, diag, registries);
  } catch (const std::exception& e) {
    // A validation path that trips over an unexpected document shape must not take the daemon
    // (or a SIGHUP reload) down: it becomes one more diagnostic.
    diag.error(0, 0, "", std::string("cannot validate: ") + e.what());
    return std::nullopt;
  }
}

std::string summary(const DaemonConfig& cfg) {
  auto plural = [](std::size_t n, const char* word) {
    return std::to_string(n) + " " + word + (n == 1 ? "" : "s");
  };
  std::string out = plural(cfg.sources.size(), "source") + ", " +
                    plural(cfg.streams.size(), "stream") + ", " +
                    plural(cfg.channels.size(), "channel") + ", " +
                    plural(cfg.outputs.publishers.size(), "publisher") + ", metrics ";
  const std::string scheme = cfg.http.tls.enabled() ? "https://" : "http://";
  out += cfg.http.enabled ? "on " + scheme + cfg.http.listen + "/metrics" : std::string("off");
  return out;
}

}  // namespace vibfuse::daemon
