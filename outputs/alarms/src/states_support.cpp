#include "vibfuse/alarms/states_support.hpp"

#include <spdlog/spdlog.h>

#include <cmath>
#include <filesystem>

#include "vibfuse/alarms/baseline_store.hpp"

namespace vibfuse::alarms {

namespace {
prometheus::Labels with(prometheus::Labels l, const std::string& k, const std::string& v) {
  l[k] = v;
  return l;
}
}  // namespace

StatesSupport::StatesSupport(const AlarmsSettings& cfg, prometheus::Registry* r) : cfg_(cfg) {
  if (r == nullptr || !cfg_.states) return;
  f_state_ = &prometheus::BuildGauge()
                  .Name("vibfuse_machine_state")
                  .Help("1 for the operating state the channel's machine is in, 0 for the others")
                  .Register(*r);
  // The same baseline families as the exponential mean's, told apart by the state label.
  f_ind_.emplace(r);
  f_progress_ = &prometheus::BuildGauge()
                     .Name("vibfuse_baseline_learning_progress_ratio")
                     .Help("Share of the learning period done in this state, 0..1")
                     .Register(*r);
  file_refused_ = &prometheus::BuildGauge()
                       .Name("vibfuse_baseline_file_refused")
                       .Help("1 when the stored baseline file was refused at start (relearning)")
                       .Register(*r)
                       .Add({});
}

void StatesSupport::add_channel(const std::string& name, const prometheus::Labels& base,
                                ChannelMonitor* m) {
  Channel c;
  c.name = name;
  c.m = m;
  const auto* st = m != nullptr ? m->states() : nullptr;
  if (st != nullptr && f_state_ != nullptr) {
    for (std::size_t s = 0; s <= st->count(); ++s) {
      const std::size_t idx = s < st->count() ? s : OperatingStateMachine::kUnknown;
      c.state.push_back(&f_state_->Add(with(base, "state", st->name(idx))));
    }
    for (std::size_t li = 0; li < m->learned_count(); ++li) {
      for (std::size_t s = 0; s < st->count(); ++s) {
        const auto& ind = m->learned_indicator(li);
        const auto l = with(base, "state", st->name(s));
        c.baseline.push_back(f_ind_->add(IndicatorFamilies::Kind::kBaseline, ind, l));
        // A ratio for every indicator, so one family with the indicator label.
        c.progress.push_back(&f_progress_->Add(with(l, "indicator", ind)));
        c.spread.push_back(f_ind_->add(IndicatorFamilies::Kind::kSpread, ind, l));
      }
    }
  }
  if (m != nullptr && m->learned_count() > 0) active_ = true;
  ch_.push_back(std::move(c));
  if (m != nullptr) refresh(ch_.back());
}

void StatesSupport::refresh(Channel& c) {
  const auto* st = c.m->states();
  if (st == nullptr) return;
  if (c.shown_state != st->state() && !c.state.empty()) {
    for (std::size_t s = 0; s < c.state.size(); ++s) {
      const std::size_t idx = s < st->count() ? s : OperatingStateMachine::kUnknown;
      c.state[s]->Set(idx == st->state() ? 1.0 : 0.0);
    }
    c.shown_state = st->state();
  }
  std::size_t k = 0;
  for (std::size_t li = 0; li < c.m->learned_count(); ++li) {
    for (std::size_t s = 0; s < st->count() && k < c.baseline.size(); ++s, ++k) {
      const auto& l = c.m->learner(li, s);
      c.baseline[k].set(l.done() ? l.median() : std::nan(""));
      c.spread[k].set(l.done() ? l.spread() : std::nan(""));
      c.progress[k]->Set(l.progress());
    }
  }
}

bool StatesSupport::after_window(std::size_t i, bool levels_changed) {
  if (i >= ch_.size() || ch_[i].m == nullptr || ch_[i].m->states() == nullptr) return false;
  auto& c = ch_[i];
  const bool changed = c.m->take_state_changed();
  if (changed) {
    spdlog::info("state channel={} state={} speed_hz={}", c.name, c.m->state_name(),
                 c.m->engine().shaft_speed_hz());
  }
  if (levels_changed) dirty_ = true;
  // Still learning in this state: its reservoir moved. A finished set is not rewritten.
  const OperatingStateMachine* machine = c.m->states();
  const std::size_t st = machine != nullptr ? machine->state() : OperatingStateMachine::kUnknown;
  for (std::size_t li = 0; li < c.m->learned_count() && st != OperatingStateMachine::kUnknown;
       ++li) {
    if (!c.m->learner(li, st).done()) dirty_ = true;
  }
  refresh(c);
  return changed;
}

void StatesSupport::load() {
  if (!active_ || cfg_.baselines.file.empty()) return;
  const auto& path = cfg_.baselines.file;
  auto got = load_baselines(path);
  if (got.status == BaselineLoad::kMissing) {
    spdlog::info("baselines: {} not found; learning from scratch", path);
    return;
  }
  if (got.status == BaselineLoad::kRefused) {
    // Kept beside for inspection; the next save writes a fresh file.
    std::error_code ec;
    std::filesystem::rename(path, path + ".rejected", ec);
    spdlog::error("baselines: {}; relearning (the file is kept as {}.rejected)", got.error, path);
    if (file_refused_ != nullptr) file_refused_->Set(1);
    return;
  }
  if (got.data.relearn_id != cfg_.baselines.relearn_id) {
    spdlog::warn("baselines: relearn_id changed ('{}' -> '{}'); discarding {} and relearning",
                 got.data.relearn_id, cfg_.baselines.relearn_id, path);
    dirty_ = true;
    return;
  }
  for (auto& c : ch_) {
    if (c.m == nullptr) continue;
    const auto it = got.data.channels.find(c.name);
    if (it == got.data.channels.end()) continue;
    const std::size_t taken = c.m->restore_baselines(it->second);
    if (taken < it->second.size()) {
      spdlog::warn(
          "baselines: channel {}: {} of {} stored baselines did not match the config "
          "(state ranges or rules changed); those are relearnt",
          c.name, it->second.size() - taken, it->second.size());
    }
    refresh(c);
  }
  spdlog::info("baselines: loaded {}", path);
}

void StatesSupport::maybe_save(bool force) {
  if (!active_ || cfg_.baselines.file.empty() || !dirty_) return;
  const auto now = std::chrono::steady_clock::now();
  if (!force && now - last_save_ < std::chrono::duration<double>(cfg_.baselines.save_period_s)) {
    return;
  }
  last_save_ = now;
  StoredBaselines b;
  b.relearn_id = cfg_.baselines.relearn_id;
  for (const auto& c : ch_) {
    if (c.m != nullptr && c.m->learned_count() > 0) b.channels[c.name] = c.m->baseline_records();
  }
  std::string err;
  if (!save_baselines(cfg_.baselines.file, b, err)) {
    spdlog::error("baselines: cannot save: {}", err);
    return;
  }
  dirty_ = false;
}

void StatesSupport::relearn(std::size_t i) {
  for (std::size_t k = 0; k < ch_.size(); ++k) {
    if ((i != kAll && k != i) || ch_[k].m == nullptr || ch_[k].m->learned_count() == 0) continue;
    ch_[k].m->relearn();
    refresh(ch_[k]);
    spdlog::warn("baselines: channel {}: relearning on request", ch_[k].name);
    dirty_ = true;
  }
  maybe_save(true);
}

}  // namespace vibfuse::alarms
