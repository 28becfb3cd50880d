// The daemon's pipeline: built from a DaemonConfig and moved to the next one by its difference
// (what is kept, what must come up first, the rollback). Housekeeping is health.cpp.
#include "vibfuse/daemon/daemon.hpp"

#include <prometheus/counter.h>
#include <prometheus/family.h>
#include <prometheus/gauge.h>
#include <prometheus/histogram.h>
#include <pthread.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <thread>
#include <unordered_map>

#include "metrics_bridge.hpp"
#include "publisher_host.hpp"
#include "reload_diff.hpp"
#include "shared_history.hpp"
#include "vibfuse/acquisition/supervise.hpp"
#include "vibfuse/web/mount.hpp"

namespace vibfuse::daemon {

#ifndef VIBFUSE_VERSION
#define VIBFUSE_VERSION "0.0.0"
#endif
const char* version() {
  return VIBFUSE_VERSION;
}

/// How long start() waits for the publishers to finish their setup before acquiring anyway.
constexpr std::chrono::milliseconds kPublisherSetupWait{5000};

Daemon::Daemon(const PluginRegistries& registries)
    : registries_(registries),
      registry_(std::make_shared<prometheus::Registry>()),
      http_(registry_, &outputs::EventBus::process()) {}

Daemon::~Daemon() {
  stop();
}

void Daemon::start(DaemonConfig cfg) {
  if (cfg.http.enabled) http_.start(cfg.http);
  bridge_ = std::make_unique<MetricsBridge>(*registry_);
  apply(std::move(cfg), false);
}

void Daemon::reload(DaemonConfig cfg) {
  const bool http_changed = !(cfg.http == cfg_.http);
  if (http_changed) {
    // The new server needs the old one's port more often than not: stop, start, and put the old
    // one back if the new one cannot listen.
    http_.stop();
    try {
      if (cfg.http.enabled) http_.start(cfg.http);
    } catch (const std::exception& e) {
      if (cfg_.http.enabled) http_.start(cfg_.http);
      throw std::runtime_error(std::string("http: ") + e.what());
    }
  }
  try {
    apply(std::move(cfg), true);
  } catch (...) {
    if (http_changed) {
      http_.stop();
      if (cfg_.http.enabled) http_.start(cfg_.http);
    }
    throw;
  }
}

void Daemon::apply(DaemonConfig next, bool reloading) {
  const DaemonConfig& cur = cfg_;
  const std::vector<outputs::ChannelInfo> infos = channel_table(next);
  const bool table_kept = running_ && same_table(infos, infos_);
  // The shared history the publishers read (shared_history.hpp); one of a new size restarts them.
  const auto history_cap = shared_history_capacity(next.outputs.publishers, registries_, infos);
  const bool history_kept = table_kept && history_cap == history_cap_;
  std::shared_ptr<outputs::SampleHistory> shared_history =
      history_kept ? history_ : make_shared_history(history_cap);

  // --- Publishers first: a changed one must come up before anything else is touched. ---------
  std::vector<int> pub_from(next.outputs.publishers.size(), -1);  // old index kept, or -1
  std::vector<bool> old_pub_kept(publishers_.size(), false);
  for (std::size_t i = 0; history_kept && i < next.outputs.publishers.size(); ++i) {
    for (std::size_t j = 0; j < publishers_.size(); ++j) {
      if (!old_pub_kept[j] &&
          same_publisher(next.outputs.publishers[i], cur.outputs.publishers[j])) {
        pub_from[i] = static_cast<int>(j);
        old_pub_kept[j] = true;
        break;
      }
    }
  }
  // Replaced publishers stop first: they may hold the port or files their successors want.
  for (std::size_t j = 0; j < publishers_.size(); ++j) {
    if (!old_pub_kept[j]) publishers_[j]->stop();
  }
  std::vector<std::unique_ptr<FusedRing>> rings(next.outputs.publishers.size());
  std::vector<std::unique_ptr<PublisherHost>> pubs(next.outputs.publishers.size());
  std::vector<std::shared_ptr<web::Mount>> pub_mounts(next.outputs.publishers.size());
  std::vector<std::string> mounted_types;
  for (std::size_t i = 0; i < pub_from.size(); ++i) {
    const int j = pub_from[i];
    if (j >= 0 && pub_mounts_[static_cast<std::size_t>(j)]) {
      mounted_types.push_back(next.outputs.publishers[i].type);
    }
  }
  std::vector<std::size_t> started;
  for (std::size_t i = 0; i < next.outputs.publishers.size(); ++i) {
    if (pub_from[i] >= 0) continue;
    const auto& pc = next.outputs.publishers[i];
    const auto* desc = registries_.find_publisher(pc.type);
    if (desc == nullptr) throw std::logic_error("unknown publisher type '" + pc.type + "'");
    // A float32 type's ring keeps headers only when there is a history to read samples from.
    rings[i] = std::make_unique<FusedRing>(
        desc->takes_blocks ? pc.queue_blocks : 1,
        desc->takes_blocks && desc->float32_samples ? shared_history.get() : nullptr);
    // A type's routes go to its first instance: two publishers cannot answer one path.
    if (!desc->http_prefixes.empty() &&
        std::find(mounted_types.begin(), mounted_types.end(), pc.type) == mounted_types.end()) {
      mounted_types.push_back(pc.type);
      pub_mounts[i] = std::make_shared<web::Mount>(desc->http_prefixes);
    }
    pubs[i] = std::make_unique<PublisherHost>(pc, *desc, infos, *rings[i], registry_.get(),
                                              pub_mounts[i].get(), shared_history.get());
    pubs[i]->start();
    started.push_back(i);
  }
  // Consumers first, and ready: a publisher still building its state when fusion starts would
  // see its ring overflow (the monitoring publisher lost 1.4 s of 64 channels that way). Bounded:
  // one that is slow is waited for at most kPublisherSetupWait.
  const auto ready_by = std::chrono::steady_clock::now() + kPublisherSetupWait;
  std::string failed;
  for (const std::size_t i : started) {
    const auto st = pubs[i]->wait_up(ready_by);
    if (st == PublisherHost::Start::failed) {
      failed += (failed.empty() ? "" : ", ") + pubs[i]->name();
    } else if (st == PublisherHost::Start::timeout) {
      spdlog::warn("publisher {}: not polling after {} s; starting anyway", pubs[i]->name(),
                   std::chrono::duration<double>(kPublisherSetupWait).count());
    }
  }
  if (!failed.empty() && !reloading) {
    spdlog::warn("publisher(s) {} failed their setup; each is restarted with backoff", failed);
  }
  if (!failed.empty() && reloading) {
    // Roll back: the new instances go, the old ones come back; nothing else was touched.
    for (const std::size_t i : started) pubs[i]->stop(std::chrono::milliseconds(0));
    for (std::size_t j = 0; j < publishers_.size(); ++j) {
      if (!old_pub_kept[j]) publishers_[j]->start();
    }
    throw std::runtime_error("publisher(s) " + failed +
                             " did not come up (their error is logged above); the running "
                             "publishers are kept");
  }
  for (std::size_t i = 0; i < pub_from.size(); ++i) {
    const int j = pub_from[i];
    if (j < 0) continue;
    rings[i] = std::move(rings_[static_cast<std::size_t>(j)]);
    pubs[i] = std::move(publishers_[static_cast<std::size_t>(j)]);
    pub_mounts[i] = std::move(pub_mounts_[static_cast<std::size_t>(j)]);
  }

  // --- Sources that change stop, then the engine hands its channels over. ---------------------
  std::vector<int> src_from(next.sources.size(), -1);
  std::vector<bool> old_src_kept(sources_.size(), false);
  for (std::size_t i = 0; running_ && i < next.sources.size(); ++i) {
    for (std::size_t j = 0; j < sources_.size(); ++j) {
      if (!old_src_kept[j] && same_source(cur, cur.sources[j], next, next.sources[i])) {
        src_from[i] = static_cast<int>(j);
        old_src_kept[j] = true;
        break;
      }
    }
  }
  for (std::size_t j = 0; j < sources_.size(); ++j) {
    if (!old_src_kept[j]) sources_[j]->stop();
  }
  std::vector<EngineChannel> previous;
  if (engine_) {
    engine_->stop();  // fuses what is queued; kept sources go on filling their queues
    bridge_->update(*engine_);
    previous = engine_->take_channels();
  }

  // --- Stream queues: unchanged streams keep theirs (and what is in them). --------------------
  std::vector<std::unique_ptr<acquisition::StreamQueue>> queues(next.streams.size());
  std::map<std::string, std::uint32_t> stream_id;
  for (std::size_t i = 0; i < next.streams.size(); ++i) {
    stream_id[next.streams[i].name] = static_cast<std::uint32_t>(i);
    const int j = running_ ? index_of_stream(cur, next.streams[i].name) : -1;
    if (j >= 0 && queues_[static_cast<std::size_t>(j)] &&
        same_stream(cur.streams[static_cast<std::size_t>(j)], next.streams[i])) {
      queues[i] = std::move(queues_[static_cast<std::size_t>(j)]);
    } else {
      queues[i] = std::make_unique<acquisition::StreamQueue>(next.streams[i].queue_blocks);
    }
    queues[i]->set_doorbell(&bell_, i);
  }

  // --- Channels, reusing the filter state of unchanged ones. ----------------------------------
  kept_.clear();
  // By name: a reload of thousands of channels must not compare every pair.
  std::unordered_map<std::string, std::size_t> previous_by_name;
  for (std::size_t i = 0; i < previous.size() && i < cur.channels.size(); ++i) {
    previous_by_name.emplace(previous[i].info.name, i);
  }
  std::unordered_map<std::string, const StreamConfig*> cur_streams;
  for (const auto& st : cur.streams) cur_streams.emplace(st.name, &st);
  std::vector<EngineChannel> channels;
  // One decoder per pulse stream, shared by its channels; rebuilt by every reload (the pulses
  // waiting in the kept queue are decoded by the new one).
  std::map<std::string, std::shared_ptr<TachoLink>> tachos;
  std::map<std::string, std::shared_ptr<ProcessLink>> processes;  // likewise per process stream
  for (std::size_t i = 0; i < next.channels.size(); ++i) {
    const ChannelConfig& cc = next.channels[i];
    const StreamConfig& hi = next.streams[stream_id.at(cc.high)];
    const StreamConfig& lo = next.streams[stream_id.at(cc.low)];
    EngineChannel ec;
    ec.info = infos[i];
    ec.high = queues[stream_id[cc.high]].get();
    ec.low = queues[stream_id[cc.low]].get();
    if (!cc.tacho.empty()) {
      auto& link = tachos[cc.tacho];
      if (!link) {
        const StreamConfig& ts = next.streams[stream_id.at(cc.tacho)];
        link = std::make_shared<TachoLink>(ts.name, ts.tacho.value_or(orders::TachoSettings{}),
                                           ts.rate_hz, queues[stream_id.at(cc.tacho)].get());
      }
      ec.tacho = link;
      ec.tacho_cursor = link->end();
    }
    if (!cc.process_stream.empty()) {
      auto& link = processes[cc.process_stream];
      if (!link) {
        const std::uint32_t id = stream_id.at(cc.process_stream);
        link = std::make_shared<ProcessLink>(cc.process_stream, next.streams[id].rate_hz,
                                             queues[id].get());
      }
      ec.process = link;
    }
    ec.window_samples = std::max<std::uint64_t>(
        1, static_cast<std::uint64_t>(std::llround(next.outputs.metrics.window_s * hi.rate_hz)));
    if (const auto it = previous_by_name.find(cc.name); it != previous_by_name.end()) {
      EngineChannel& old = previous[it->second];
      const ChannelConfig& och = cur.channels[it->second];
      if (old.state && old.info.fs_hz == hi.rate_hz && old.high == ec.high && old.low == ec.low &&
          same_filter(och, *cur_streams.at(och.high), *cur_streams.at(och.low), cc, hi, lo)) {
        ec.state = std::move(old.state);
        ec.status = old.status;
        kept_.push_back(cc.name);
      }
    }
    if (!ec.state) {
      const auto history = static_cast<std::size_t>(std::ceil(cc.max_low_delay_s * hi.rate_hz)) +
                           acquisition::kBlockCapacity;
      ec.state = std::make_unique<ChannelState>(
          channel_params(cc, hi.rate_hz), history,
          static_cast<std::int64_t>(std::llround(cc.degraded_after_periods * cc.ratio)));
    }
    channels.push_back(std::move(ec));
  }

  // --- Sources: kept ones move over, new ones are built (started after the engine). -----------
  std::vector<std::unique_ptr<acquisition::SourceHost>> sources(next.sources.size());
  std::vector<std::size_t> new_sources;
  for (std::size_t i = 0; i < next.sources.size(); ++i) {
    if (src_from[i] >= 0) {
      sources[i] = std::move(sources_[static_cast<std::size_t>(src_from[i])]);
      continue;
    }
    const auto& sc = next.sources[i];
    acquisition::SourceSpec spec;
    spec.name = sc.name;
    spec.descriptor = registries_.sources.find(sc.type);
    spec.settings = sc.settings;
    if (!spec.settings.node.IsDefined()) spec.settings.node = YAML::Node(YAML::NodeType::Map);
    spec.backoff = sc.backoff;
    spec.stop_timeout = std::chrono::milliseconds(1000);
    for (const auto& sname : sc.streams) {
      const auto it = stream_id.find(sname);
      if (it == stream_id.end()) continue;
      const StreamConfig& st = next.streams[it->second];
      acquisition::StreamSetup setup;
      setup.stream_id = it->second;
      setup.binding.name = st.name;
      setup.binding.nominal_rate_hz = st.rate_hz;
      setup.binding.calibration.sensitivity = st.calibration.sensitivity;
      setup.binding.calibration.offset = st.calibration.offset;
      setup.binding.calibration.sign = st.calibration.sign;
      setup.binding.calibration.unit_to_si = unit_to_si(st.unit);
      if (st.kind == "pulses") setup.binding.calibration = {};  // positions, not a measurement
      setup.queue = queues[it->second].get();
      spec.streams.push_back(std::move(setup));
    }
    sources[i] = std::make_unique<acquisition::SourceHost>(std::move(spec));
    new_sources.push_back(i);
  }

  // --- Commit: what is not carried over goes (stopped already), the new pipeline runs. --------
  std::vector<FusedRing*> sinks;
  for (std::size_t i = 0; i < rings.size(); ++i) {
    // A publisher that uses no samples (the MQTT uplink) costs the fusion thread no copies.
    const auto* desc = registries_.find_publisher(next.outputs.publishers[i].type);
    if (rings[i] && desc != nullptr && desc->takes_blocks) sinks.push_back(rings[i].get());
  }
  std::vector<std::unique_ptr<PublisherHost>> publishers;
  std::vector<std::unique_ptr<FusedRing>> kept_rings;
  for (std::size_t i = 0; i < pubs.size(); ++i) {
    if (!pubs[i]) continue;
    publishers.push_back(std::move(pubs[i]));
    kept_rings.push_back(std::move(rings[i]));
  }
  reused_ = fmt::format("{}/{} sources, {}/{} channels, {}/{} publishers kept running",
                        next.sources.size() - new_sources.size(), next.sources.size(), kept_.size(),
                        next.channels.size(), next.outputs.publishers.size() - started.size(),
                        next.outputs.publishers.size());
  sources_.clear();  // the old hosts not carried over (stopped above)
  publishers_.clear();
  engine_.reset();
  queues_ = std::move(queues);
  sources_ = std::move(sources);
  publishers_ = std::move(publishers);
  rings_ = std::move(kept_rings);
  pub_mounts_.clear();
  mounts_.clear();
  for (auto& m : pub_mounts) {
    if (m) mounts_.push_back(m);
    pub_mounts_.push_back(std::move(m));
  }
  infos_ = infos;
  cfg_ = std::move(next);
  http_.set_site({infos_, mounts_});
  engine_ = std::make_unique<Engine>(std::move(channels), std::move(sinks), &bell_);
  history_ = std::move(shared_history);
  history_cap_ = history_cap;
  engine_->set_history(history_.get());
  bridge_->new_engine();
  bridge_->bind(cfg_, *engine_, sources_, publishers_, queues_);
  last_degraded_.assign(cfg_.channels.size(), 0);
  last_degraded_log_.assign(cfg_.channels.size(), {});
  suppressed_.assign(cfg_.channels.size(), 0);
  last_heartbeat_ = 0;
  engine_->start();
  for (const std::size_t i : new_sources) sources_[i]->start();
  running_ = true;
}

void Daemon::teardown() {
  if (!running_) return;
  for (auto& s : sources_) s->stop();
  if (engine_) {
    engine_->stop();  // fuses what is queued
    if (bridge_) bridge_->update(*engine_);
  }
  for (auto& p : publishers_) p->stop();
  sources_.clear();
  publishers_.clear();
  rings_.clear();
  pub_mounts_.clear();
  engine_.reset();
  history_.reset();
  history_cap_.clear();
  running_ = false;
}

void Daemon::reload_failed() {
  if (bridge_) bridge_->reload_result(false);
}
void Daemon::reload_succeeded() {
  if (bridge_) bridge_->reload_result(true);
}

void Daemon::stop() {
  teardown();
  http_.stop();
}

}  // namespace vibfuse::daemon
