#include "storage/reducer_host.h"

#include <algorithm>
#include <cstdio>

#include "storage/events/foundation_events.h"

namespace hri {

struct ReducerHost::Slot {
  std::unique_ptr<Reducer> reducer;
  std::string name;
  std::int64_t last_seq = 0;  // last event applied (GUARDED_BY host mu_)
};

ReducerHost::ReducerHost(EventLog& log, ReducerHostOptions options)
    : log_(log), options_(options) {}

ReducerHost::~ReducerHost() { stop(); }

void ReducerHost::add(std::unique_ptr<Reducer> reducer) {
  auto slot = std::make_unique<Slot>();
  slot->name = std::string(reducer->name());
  slot->reducer = std::move(reducer);
  std::lock_guard<std::mutex> l(mu_);
  slots_.push_back(std::move(slot));
}

std::vector<std::string> ReducerHost::names() const {
  std::lock_guard<std::mutex> l(mu_);
  std::vector<std::string> out;
  for (const auto& s : slots_) out.push_back(s->name);
  return out;
}

Result<nlohmann::json> ReducerHost::snapshot(std::string_view name) const {
  std::lock_guard<std::mutex> l(mu_);
  for (const auto& s : slots_) {
    if (s->name == name) {
      nlohmann::json j = s->reducer->snapshot();
      return nlohmann::json{
          {"name", s->name}, {"applied_seq", s->last_seq}, {"state", std::move(j)}};
    }
  }
  return Status::NotFound("no projection named '" + std::string(name) + "'");
}

Status ReducerHost::inspect(std::string_view name,
                            const std::function<void(const Reducer&)>& fn) const {
  std::lock_guard<std::mutex> l(mu_);
  for (const auto& s : slots_) {
    if (s->name != name) continue;
    fn(*s->reducer);
    return Status::Ok();
  }
  return Status::NotFound("no projection named '" + std::string(name) + "'");
}

std::int64_t ReducerHost::applied_seq() const {
  std::lock_guard<std::mutex> l(mu_);
  return applied_seq_;
}

std::vector<Event> ReducerHost::take_collected() {
  std::lock_guard<std::mutex> l(mu_);
  return std::exchange(collected_, {});
}

static Status restore_checkpoints(EventLog& log,
                                  std::vector<std::unique_ptr<ReducerHost::Slot>>& slots,
                                  bool resume) {
  for (auto& s : slots) {
    s->last_seq = 0;
    if (!resume) continue;
    auto cp = log.load_reducer_checkpoint(s->name);
    if (!cp.ok()) return cp.status();
    if (!cp->has_value()) continue;
    const ReducerCheckpoint& c = **cp;
    if (c.version != s->reducer->version()) continue;  // format changed: rebuild from the log
    if (c.last_seq > log.last_seq()) continue;         // checkpoint from another log: ignore it
    Status st = s->reducer->restore(c.state);
    if (!st.ok()) return st.with_context("restoring reducer " + s->name);
    s->last_seq = c.last_seq;
  }
  return Status::Ok();
}

Status ReducerHost::start() {
  std::int64_t from;
  {
    std::lock_guard<std::mutex> l(mu_);
    Status s = restore_checkpoints(log_, slots_, options_.resume);
    if (!s.ok()) return s;
    from = slots_.empty() ? log_.last_seq() : slots_.front()->last_seq;
    for (const auto& sl : slots_) from = std::min(from, sl->last_seq);
    applied_seq_ = from;
  }
  EventLog::SubscribeOptions so;
  so.after = from;
  sub_ = log_.subscribe(so);
  stop_ = false;
  thread_ = std::thread([this] { loop(); });
  return Status::Ok();
}

void ReducerHost::stop() {
  if (!thread_.joinable()) return;
  stop_ = true;
  if (sub_) sub_->close();
  thread_.join();
  save_checkpoints();
  sub_.reset();
}

void ReducerHost::loop() {
  while (!stop_) {
    auto batch = sub_->next(512, options_.idle_poll);
    if (!batch.ok()) {
      if (batch.status().code() != Status::Code::kUnavailable)
        std::fprintf(stderr, "reducer host: subscription failed: %s\n",
                     batch.status().to_string().c_str());
      break;
    }
    for (const auto& e : *batch) {
      Status s = apply_one(*e);
      if (!s.ok()) std::fprintf(stderr, "reducer host: %s\n", s.to_string().c_str());
    }
    if (since_checkpoint_ >= options_.checkpoint_every) save_checkpoints();
    if (batch->empty() && options_.emit_ticks) maybe_tick();
  }
}

Status ReducerHost::run_until(std::int64_t seq) {
  if (seq == 0) seq = log_.last_seq();
  std::int64_t from;
  {
    std::lock_guard<std::mutex> l(mu_);
    if (applied_seq_ == 0) {
      Status s = restore_checkpoints(log_, slots_, options_.resume);
      if (!s.ok()) return s;
    }
    from = seq;
    for (const auto& sl : slots_) from = std::min(from, sl->last_seq);
  }
  while (from < seq) {
    Query q;
    q.after = from;
    q.to_seq = seq;
    q.limit = 4096;
    auto page = log_.read(q);
    if (!page.ok()) return page.status();
    if (page->empty()) break;
    for (const auto& e : *page) {
      Status s = apply_one(e);
      if (!s.ok()) return s;
    }
    from = page->back().seq;
    if (since_checkpoint_ >= options_.checkpoint_every && options_.append_derived)
      save_checkpoints();
  }
  return Status::Ok();
}

Status ReducerHost::apply_one(const Event& e) {
  last_event_time_ = std::max(last_event_time_, e.occurred_at);
  last_mode_ = e.mode;
  last_session_ = e.session;
  if (e.type == kClockTick) last_tick_ = std::max(last_tick_, e.occurred_at);
  Status result;
  std::vector<Event> derived;
  {
    std::unique_lock<std::mutex> l(mu_);
    for (auto& slot : slots_) {
      if (e.seq <= slot->last_seq) continue;
      std::vector<Event> out;
      slot->reducer->apply(e, &out);
      slot->last_seq = e.seq;
      for (size_t i = 0; i < out.size(); ++i) {
        Event& d = out[i];
        d.id = name_uuid(slot->name + "/" + e.id + "/" + std::to_string(i));
        d.mode = e.mode;
        d.session = e.session;
        d.source = "reducer:" + slot->name;
        if (d.caused_by.empty()) d.caused_by = {e.seq};
        if (d.occurred_at == 0) d.occurred_at = e.occurred_at;
        derived.push_back(std::move(d));
      }
    }
    std::int64_t applied = e.seq;
    for (const auto& s : slots_) applied = std::min(applied, s->last_seq);
    applied_seq_ = std::max(applied_seq_, applied);
    if (!options_.append_derived)
      collected_.insert(collected_.end(), derived.begin(), derived.end());
  }
  applied_cv_.notify_all();
  ++since_checkpoint_;
  if (!derived.empty() && options_.append_derived) {
    auto r = log_.append(derived);
    if (!r.ok()) {
      // A reducer produced an event the catalogue refuses: keep it, say so, go on.
      nlohmann::json raw = nlohmann::json::array();
      for (const auto& d : derived) raw.push_back(to_json(d));
      log_.quarantine("reducer-host", r.status().to_string(),
                      raw.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace));
      result = r.status().with_context("derived events of seq " + std::to_string(e.seq) +
                                       " quarantined");
    }
  }
  return result;
}

void ReducerHost::save_checkpoints() {
  (void)save_checkpoints_now();
  since_checkpoint_ = 0;
}

Status ReducerHost::save_checkpoints_now() {
  std::vector<ReducerCheckpoint> cps;
  {
    std::lock_guard<std::mutex> l(mu_);
    for (const auto& s : slots_) {
      if (s->last_seq == 0) continue;
      cps.push_back({s->name, s->reducer->version(), s->last_seq, s->reducer->snapshot()});
    }
  }
  Status first;
  for (const auto& cp : cps) {
    Status s = log_.save_reducer_checkpoint(cp);
    if (!s.ok() && s.code() != Status::Code::kUnavailable) {
      std::fprintf(stderr, "reducer host: checkpoint of %s: %s\n", cp.name.c_str(),
                   s.to_string().c_str());
      if (first.ok()) first = s;
    }
  }
  return first;
}

void ReducerHost::maybe_tick() {
  std::optional<Micros> wake;
  std::vector<std::string> waiting;
  {
    std::lock_guard<std::mutex> l(mu_);
    for (const auto& s : slots_) {
      auto w = s->reducer->wake_at();
      if (!w) continue;
      if (!wake || *w < *wake) {
        wake = w;
        waiting.clear();
      }
      if (*w == *wake) waiting.push_back(s->name);
    }
  }
  if (!wake || *wake <= last_tick_ || now_micros() < *wake) return;
  Event tick;
  tick.type = kClockTick;
  tick.id = name_uuid("clock.tick/" + last_session_ + "/" + std::to_string(*wake));
  tick.mode = last_mode_;
  tick.session = last_session_;
  tick.source = "reducer-host";
  tick.occurred_at = *wake;
  tick.payload = ClockTick{*wake, waiting};
  auto r = log_.append({tick});
  if (r.ok())
    last_tick_ = *wake;
  else if (r.status().code() != Status::Code::kUnavailable)
    std::fprintf(stderr, "reducer host: clock.tick: %s\n", r.status().to_string().c_str());
}

bool ReducerHost::wait_applied(std::int64_t seq, std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> l(mu_);
  return applied_cv_.wait_for(l, timeout, [&] { return applied_seq_ >= seq; });
}

}  // namespace hri
