// Replay of a recorded log (see replay.h). Layout of one run:
//   1. VACUUM INTO <scratch>/replay.db: a consistent copy of the log or export (seqs, ids, hashes,
//      subject keys), so the original is only read and a live log may keep growing.
//   2. A ReducerHost over the copy, without appends or ticks, runs an Observer (first) and every
//      reducer wrapped in a Stamp (which remembers, per derived id, the seq that caused it) up to
//      to_seq.
//   3. The recorded decisions the Observer saw are matched by id with the collected re-derived
//      events; unmatched re-derived events are looked up by id in the copy.
#include "server/replay.h"

#include <sqlite3.h>
#include <stdlib.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <unordered_map>

#include "server/reducers.h"
#include "storage/event_log.h"
#include "storage/reducer_host.h"

namespace hri {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr auto kProgressEvery = std::chrono::milliseconds(100);
constexpr std::int64_t kCancelCheckEvery = 256;  // events between looks at ReplayOptions::cancel

// Thrown by the Observer out of ReducerHost::run_until when the replay is cancelled.
struct Cancelled {};

// A fresh folder for the scratch copy, removed with everything in it.
class Scratch {
 public:
  static Result<std::unique_ptr<Scratch>> make(const std::string& base) {
    std::string root = base;
    if (root.empty()) {
      const char* tmp = std::getenv("TMPDIR");
      root = tmp && *tmp ? tmp : "/tmp";
    }
    std::string templ = (fs::path(root) / "hri-replay-XXXXXX").string();
    if (!mkdtemp(templ.data()))
      return Status::IoError("cannot create a scratch folder under " + root);
    return std::unique_ptr<Scratch>(new Scratch(templ));
  }
  ~Scratch() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  std::string file(const std::string& name) const { return (fs::path(path_) / name).string(); }

 private:
  explicit Scratch(std::string p) : path_(std::move(p)) {}
  std::string path_;
};

// A read-only sqlite3 handle (closed at scope exit).
struct RawDb {
  sqlite3* db = nullptr;
  ~RawDb() { sqlite3_close(db); }
  std::string error() const { return db ? sqlite3_errmsg(db) : "out of memory"; }
};

Status open_raw(const std::string& path, RawDb* out) {
  int rc = sqlite3_open_v2(path.c_str(), &out->db, SQLITE_OPEN_READONLY, nullptr);
  if (rc != SQLITE_OK) return Status::IoError("cannot open " + path + ": " + out->error());
  sqlite3_busy_timeout(out->db, 5000);
  return Status::Ok();
}

// Copies the log at `src` into `dst` in one read transaction.
Status snapshot_copy(const std::string& src, const std::string& dst) {
  if (!fs::exists(src)) return Status::NotFound("no log at " + src);
  RawDb db;
  if (Status s = open_raw(src, &db); !s.ok()) return s;
  // Reading the header first gives "not a database" a clear message.
  sqlite3_stmt* st = nullptr;
  int rc = sqlite3_prepare_v2(db.db, "SELECT count(*) FROM sqlite_master WHERE name = 'events'", -1,
                              &st, nullptr);
  bool has_events = false;
  if (rc == SQLITE_OK && sqlite3_step(st) == SQLITE_ROW) has_events = sqlite3_column_int(st, 0);
  std::string err = rc == SQLITE_OK ? "" : db.error();
  sqlite3_finalize(st);
  if (!err.empty()) return Status::Corruption(src + " is not an hri event log: " + err);
  if (!has_events) return Status::Corruption(src + " is not an hri event log (no events table)");
  st = nullptr;
  rc = sqlite3_prepare_v2(db.db, "VACUUM INTO ?", -1, &st, nullptr);
  if (rc == SQLITE_OK) {
    sqlite3_bind_text(st, 1, dst.c_str(), -1, SQLITE_TRANSIENT);
    rc = sqlite3_step(st);
  }
  err = db.error();
  sqlite3_finalize(st);
  if (rc != SQLITE_DONE) return Status::IoError("copying " + src + " to " + dst + ": " + err);
  return Status::Ok();
}

// log_meta's exported_range of an `hri export` file, or "" for a log.
std::string exported_range(sqlite3* db) {
  sqlite3_stmt* st = nullptr;
  std::string out;
  if (sqlite3_prepare_v2(db, "SELECT value FROM log_meta WHERE key = 'exported_range'", -1, &st,
                         nullptr) == SQLITE_OK &&
      sqlite3_step(st) == SQLITE_ROW) {
    const unsigned char* t = sqlite3_column_text(st, 0);
    if (t) out = reinterpret_cast<const char*>(t);
  }
  sqlite3_finalize(st);
  return out;
}

// Whether an event with this id is anywhere in the file.
bool id_in_file(sqlite3* db, const std::string& id) {
  auto bytes = uuid_to_bytes(id);
  if (!bytes.ok()) return false;
  sqlite3_stmt* st = nullptr;
  bool found = false;
  if (sqlite3_prepare_v2(db, "SELECT 1 FROM events WHERE id = ?", -1, &st, nullptr) == SQLITE_OK) {
    sqlite3_bind_blob(st, 1, bytes->data(), static_cast<int>(bytes->size()), SQLITE_TRANSIENT);
    found = sqlite3_step(st) == SQLITE_ROW;
  }
  sqlite3_finalize(st);
  return found;
}

bool has_erased_field(const Event& e) {
  if (!e.payload.is_object()) return false;
  for (const auto& [k, v] : e.payload.items())
    if (v.is_object() && v.value("$erased", false)) return true;
  return false;
}

bool is_derived(const Event& e) { return e.source.rfind("reducer:", 0) == 0; }

// What the replay learns while the host applies the copy: erased events (and everything caused
// by them), the recorded decisions in range, and progress. Derives nothing.
class Observer final : public Reducer {
 public:
  Observer(std::int64_t from, std::int64_t to, std::int64_t total,
           const std::function<void(const ReplayProgress&)>& progress,
           const std::atomic<bool>* cancel)
      : from_(from), to_(to), progress_(progress), cancel_(cancel), last_report_(Clock::now()) {
    p_.total = total;
    every_ = std::max<std::int64_t>(1, total / 100);
  }
  std::string_view name() const override { return "replay.observer"; }
  void apply(const Event& e, std::vector<Event>*) override {
    bool erased = has_erased_field(e);
    for (std::int64_t c : e.caused_by) erased = erased || erased_.count(c);
    if (erased) erased_.insert(e.seq);
    if (is_derived(e) && e.seq >= from_ && e.seq <= to_) recorded_.push_back(e);
    ++p_.applied;
    p_.seq = e.seq;
    if (cancel_ && p_.applied % kCancelCheckEvery == 0 && cancel_->load()) throw Cancelled{};
    if (!progress_) return;
    if (p_.applied % every_ == 0 || Clock::now() - last_report_ >= kProgressEvery) {
      last_report_ = Clock::now();
      progress_(p_);
    }
  }
  nlohmann::json snapshot() const override { return {{"applied", p_.applied}}; }
  Status restore(const nlohmann::json&) override { return Status::Ok(); }

  const ReplayProgress& progress() const { return p_; }
  bool erased(std::int64_t seq) const { return erased_.count(seq) > 0; }
  std::vector<Event>& recorded() { return recorded_; }

 private:
  std::int64_t from_, to_;
  const std::function<void(const ReplayProgress&)>& progress_;
  const std::atomic<bool>* cancel_;
  ReplayProgress p_;
  std::int64_t every_ = 1;
  Clock::time_point last_report_;
  std::set<std::int64_t> erased_;
  std::vector<Event> recorded_;
};

// Forwards everything to the wrapped reducer and notes, for each event it derives, the seq of
// the event that caused it (the id the host will give it is a function of both).
class Stamp final : public Reducer {
 public:
  Stamp(std::unique_ptr<Reducer> inner, std::unordered_map<std::string, std::int64_t>* trigger)
      : inner_(std::move(inner)), name_(inner_->name()), trigger_(trigger) {}
  std::string_view name() const override { return name_; }
  int version() const override { return inner_->version(); }
  void apply(const Event& e, std::vector<Event>* out) override {
    const size_t before = out->size();
    inner_->apply(e, out);
    for (size_t i = before; i < out->size(); ++i)
      (*trigger_)[name_uuid(name_ + "/" + e.id + "/" + std::to_string(i - before))] = e.seq;
  }
  nlohmann::json snapshot() const override { return inner_->snapshot(); }
  Status restore(const nlohmann::json& s) override { return inner_->restore(s); }
  std::optional<Micros> wake_at() const override { return inner_->wake_at(); }

 private:
  std::unique_ptr<Reducer> inner_;
  std::string name_;
  std::unordered_map<std::string, std::int64_t>* trigger_;
};

std::string payload_text(const nlohmann::json& j) {
  if (auto t = dump_json(j)) return *t;
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

// The envelope fields in which the re-derived event differs from the recorded one.
std::vector<std::string> differing_fields(const Event& rec, const Event& rep) {
  std::vector<std::string> f;
  if (rec.type != rep.type) f.push_back("type");
  if (rec.schema_version != rep.schema_version) f.push_back("schema_version");
  if (rec.source != rep.source) f.push_back("source");
  if (rec.mode != rep.mode) f.push_back("mode");
  if (rec.session != rep.session) f.push_back("session");
  if (rec.user_id != rep.user_id) f.push_back("user_id");
  if (rec.occurred_at != rep.occurred_at) f.push_back("occurred_at");
  if (rec.caused_by != rep.caused_by) f.push_back("caused_by");
  if (payload_text(rec.payload) != payload_text(rep.payload)) f.push_back("payload");
  return f;
}

nlohmann::json event_json(const Event& e, bool recorded) {
  nlohmann::json j = to_json(e);
  if (!recorded) {
    // Assigned by the log; a re-derived event was never appended.
    j.erase("seq");
    j.erase("recorded_at");
    j.erase("hash");
  }
  return j;
}

std::string cut(std::string s, size_t width) {
  if (s.size() > width) {
    s.resize(width > 1 ? width - 1 : width);
    s += "…";
  }
  return s;
}

std::string field_text(const Event& e, const std::string& field) {
  nlohmann::json j = event_json(e, true);
  if (!j.contains(field)) return "(absent)";
  return payload_text(j[field]);
}

}  // namespace

std::string_view to_string(ReplayDifference::Kind k) {
  switch (k) {
    case ReplayDifference::Kind::kDiffer:
      return "differ";
    case ReplayDifference::Kind::kMissing:
      return "missing";
    case ReplayDifference::Kind::kExtra:
      return "extra";
  }
  return "differ";
}

Result<ReplayReport> replay_log(const std::string& path, const ReplayOptions& options,
                                const std::function<void(const ReplayProgress&)>& progress) {
  const auto started = Clock::now();
  ReplayReport rep;
  rep.path = path;

  auto scratch = Scratch::make(options.scratch_dir);
  if (!scratch.ok()) return scratch.status();
  const std::string copy = (*scratch)->file("replay.db");
  if (Status s = snapshot_copy(path, copy); !s.ok()) return s;

  RawDb raw;
  if (Status s = open_raw(copy, &raw); !s.ok()) return s;
  rep.exported_range = exported_range(raw.db);
  rep.kind = rep.exported_range.empty() ? "log" : "export";

  LogOptions lo;
  lo.path = copy;
  lo.read_only = true;
  const Catalogue& cat = options.catalogue ? *options.catalogue : Catalogue::builtin();
  auto log = EventLog::open(lo, cat);
  if (!log.ok()) {
    // Name the file the caller gave, not the scratch copy.
    std::string msg = log.status().message();
    for (size_t at; (at = msg.find(copy)) != std::string::npos;) msg.replace(at, copy.size(), path);
    return Status::Corruption(msg);
  }
  rep.last_seq = (*log)->last_seq();
  {
    Query q;
    q.limit = 1;
    q.decrypt = false;
    auto first = (*log)->read(q);
    if (!first.ok()) return first.status().with_context(path);
    rep.first_seq = first->empty() ? 0 : first->front().seq;
  }
  rep.from_seq = options.from_seq > 0 ? options.from_seq : rep.first_seq;
  rep.to_seq = options.to_seq > 0 ? options.to_seq : rep.last_seq;
  if ((options.from_seq > 0 || options.to_seq > 0) &&
      (rep.first_seq == 0 || rep.from_seq < rep.first_seq || rep.to_seq > rep.last_seq ||
       rep.from_seq > rep.to_seq)) {
    return Status::InvalidArgument(
        "range " + std::to_string(rep.from_seq) + ".." + std::to_string(rep.to_seq) +
        " is outside the events of " + path + " (" +
        (rep.first_seq == 0 ? std::string("none")
                            : std::to_string(rep.first_seq) + ".." + std::to_string(rep.last_seq)) +
        ")");
  }

  std::vector<std::unique_ptr<Reducer>> reducers;
  try {
    reducers = options.reducers ? options.reducers(options.cfg) : make_reducers(options.cfg);
  } catch (const std::exception& e) {
    return Status::InvalidArgument(std::string("the reducers cannot be built: ") + e.what());
  }

  const std::int64_t total = rep.first_seq == 0 ? 0 : rep.to_seq - rep.first_seq + 1;
  std::unordered_map<std::string, std::int64_t> trigger;
  auto observer_owned =
      std::make_unique<Observer>(rep.from_seq, rep.to_seq, total, progress, options.cancel);
  Observer* observer = observer_owned.get();
  ReducerHostOptions ho;
  ho.append_derived = false;
  ho.emit_ticks = false;
  ho.resume = false;
  ReducerHost host(**log, ho);
  host.add(std::move(observer_owned));
  for (auto& r : reducers) {
    rep.reducers.emplace_back(r->name());
    host.add(std::make_unique<Stamp>(std::move(r), &trigger));
  }
  if (rep.to_seq > 0) {
    try {
      if (Status s = host.run_until(rep.to_seq); !s.ok())
        return s.with_context("replaying " + path);
    } catch (const Cancelled&) {
      return Status::Unavailable("the replay of " + path + " was cancelled");
    }
  }
  rep.events = observer->progress().applied;
  if (progress) progress(observer->progress());

  // Match.
  std::vector<Event> replayed = host.take_collected();
  std::unordered_map<std::string, size_t> by_id;
  for (size_t i = 0; i < replayed.size(); ++i) by_id.emplace(replayed[i].id, i);
  std::vector<bool> matched(replayed.size(), false);
  auto keep = [&](ReplayDifference d) {
    if (rep.differences.size() < options.max_differences) rep.differences.push_back(std::move(d));
  };
  for (Event& rec : observer->recorded()) {
    ++rep.decisions;
    auto it = by_id.find(rec.id);
    if (it != by_id.end()) matched[it->second] = true;
    if (observer->erased(rec.seq)) {
      ++rep.erased;
      continue;
    }
    ReplayDifference d;
    d.seq = rec.seq;
    d.type = rec.type;
    d.id = rec.id;
    if (it == by_id.end()) {
      ++rep.missing;
      d.kind = ReplayDifference::Kind::kMissing;
      d.recorded = std::move(rec);
      keep(std::move(d));
      continue;
    }
    const Event& again = replayed[it->second];
    d.fields = differing_fields(rec, again);
    if (d.fields.empty()) {
      ++rep.same;
      continue;
    }
    ++rep.differ;
    d.kind = ReplayDifference::Kind::kDiffer;
    d.recorded = std::move(rec);
    d.replayed = again;
    keep(std::move(d));
  }
  for (size_t i = 0; i < replayed.size(); ++i) {
    if (matched[i]) continue;
    const Event& e = replayed[i];
    auto t = trigger.find(e.id);
    const std::int64_t cause = t == trigger.end() ? 0 : t->second;
    if (cause < rep.from_seq || cause > rep.to_seq) continue;  // another range's decision
    if (id_in_file(raw.db, e.id)) continue;                    // recorded, after to_seq
    ++rep.decisions;
    if (observer->erased(cause)) {
      ++rep.erased;
      continue;
    }
    ++rep.extra;
    ReplayDifference d;
    d.kind = ReplayDifference::Kind::kExtra;
    d.seq = cause;
    d.type = e.type;
    d.id = e.id;
    d.replayed = e;
    keep(std::move(d));
  }
  std::stable_sort(
      rep.differences.begin(), rep.differences.end(),
      [](const ReplayDifference& a, const ReplayDifference& b) { return a.seq < b.seq; });

  if (options.verify) {
    (*log)->close();
    VerifyOptions vo;
    vo.path = copy;
    auto v = verify_log(vo);
    if (!v.ok()) return v.status().with_context("verifying the copy of " + path);
    rep.verify = *v;
  }
  rep.seconds = std::chrono::duration<double>(Clock::now() - started).count();
  return rep;
}

nlohmann::json to_json(const VerifyReport& v) {
  return {{"ok", v.ok},
          {"events", v.events},
          {"first_seq", v.first_seq},
          {"last_seq", v.last_seq},
          {"checkpoints", v.checkpoints},
          {"unsigned_tail", v.unsigned_tail},
          {"bad_seq", v.bad_seq},
          {"problem", v.problem},
          {"key_id", v.key_id}};
}

nlohmann::json to_json(const ReplayDifference& d) {
  nlohmann::json j = {{"kind", std::string(to_string(d.kind))},
                      {"seq", d.seq},
                      {"type", d.type},
                      {"id", d.id},
                      {"fields", d.fields},
                      {"recorded", d.recorded ? event_json(*d.recorded, true) : nlohmann::json()},
                      {"replayed", d.replayed ? event_json(*d.replayed, false) : nlohmann::json()}};
  return j;
}

nlohmann::json to_json(const ReplayReport& r) {
  nlohmann::json diffs = nlohmann::json::array();
  for (const auto& d : r.differences) diffs.push_back(to_json(d));
  nlohmann::json j = {
      {"path", r.path},
      {"kind", r.kind},
      {"first_seq", r.first_seq},
      {"last_seq", r.last_seq},
      {"from", r.from_seq},
      {"to", r.to_seq},
      {"events", r.events},
      {"decisions", r.decisions},
      {"same", r.same},
      {"differ", r.differ},
      {"missing", r.missing},
      {"extra", r.extra},
      {"erased", r.erased},
      {"mismatches", r.mismatches()},
      {"reducers", r.reducers},
      {"differences", diffs},
      {"differences_truncated", static_cast<std::int64_t>(r.differences.size()) < r.mismatches()},
      {"seconds", r.seconds}};
  if (!r.exported_range.empty()) j["exported_range"] = r.exported_range;
  j["verify"] = r.verify ? to_json(*r.verify) : nlohmann::json();
  return j;
}

std::vector<std::string> describe_difference(const ReplayDifference& d, size_t width) {
  std::vector<std::string> lines;
  if (d.kind == ReplayDifference::Kind::kMissing) {
    lines.push_back("recorded, not re-derived: payload " +
                    cut(payload_text(d.recorded->payload), width));
    return lines;
  }
  if (d.kind == ReplayDifference::Kind::kExtra) {
    lines.push_back("re-derived, not recorded: payload " +
                    cut(payload_text(d.replayed->payload), width));
    return lines;
  }
  for (const std::string& f : d.fields) {
    if (f == "payload" && d.recorded->payload.is_object() && d.replayed->payload.is_object()) {
      // One line per top-level payload key that differs.
      std::set<std::string> keys;
      for (const auto& [k, v] : d.recorded->payload.items()) keys.insert(k);
      for (const auto& [k, v] : d.replayed->payload.items()) keys.insert(k);
      for (const std::string& k : keys) {
        const auto a = d.recorded->payload.find(k), b = d.replayed->payload.find(k);
        const std::string ta = a == d.recorded->payload.end() ? "(absent)" : payload_text(*a);
        const std::string tb = b == d.replayed->payload.end() ? "(absent)" : payload_text(*b);
        if (ta != tb)
          lines.push_back("payload." + k + ": " + cut(ta, width) + " → " + cut(tb, width));
      }
      continue;
    }
    lines.push_back(f + ": " + cut(field_text(*d.recorded, f), width) + " → " +
                    cut(field_text(*d.replayed, f), width));
  }
  return lines;
}

// ---------------------------------------------------------------------------------------------
// ReplayJobs

struct ReplayJobs::Job {
  std::string id;
  std::string state = "queued";  // queued | running | done | failed
  ReplayJobRequest request;      // the upload's bytes are dropped once written
  size_t upload_bytes = 0;
  Micros created_at = 0, started_at = 0, finished_at = 0;
  ReplayProgress progress;
  std::optional<nlohmann::json> result;  // to_json(ReplayReport)
  std::string error;
  std::vector<std::shared_ptr<ReplayFeed>> feeds;  // watchers of a queued or running job
};

ReplayJobs::ReplayJobs(Config cfg, const Catalogue& catalogue, EventLog& log, ReducerHost* host,
                       size_t max_queued, size_t keep)
    : cfg_(std::move(cfg)),
      catalogue_(catalogue),
      log_(log),
      host_(host),
      max_queued_(max_queued),
      keep_(std::max<size_t>(keep, 1)) {
  worker_ = std::thread([this] { loop(); });
}

ReplayJobs::~ReplayJobs() { stop(); }

void ReplayJobs::stop() {
  {
    std::lock_guard<std::mutex> l(mu_);
    if (stopping_ && !worker_.joinable()) return;
    stopping_ = true;
  }
  cancel_ = true;
  cv_.notify_all();
  if (worker_.joinable()) worker_.join();
  std::lock_guard<std::mutex> l(mu_);
  for (const std::string& id : queue_) {
    Job& j = *jobs_.at(id);
    j.state = "failed";
    j.error = "the server stopped before the replay ran";
    broadcast(j, payload_text({{"type", "result"}, {"job", job_json(j, true)}}));
    for (auto& f : j.feeds) f->finish();
    j.feeds.clear();
  }
  queue_.clear();
}

Result<nlohmann::json> ReplayJobs::start(ReplayJobRequest request) {
  const bool upload = !request.upload.empty();
  if (!upload) {
    const std::int64_t last = log_.last_seq();
    if (request.to == 0) request.to = last;
    if (request.to > last)
      return Status::InvalidArgument("to (" + std::to_string(request.to) +
                                         ") is after the log's last seq " + std::to_string(last),
                                     "/to");
    if (request.from > request.to)
      return Status::InvalidArgument("from (" + std::to_string(request.from) + ") is after to (" +
                                         std::to_string(request.to) + ")",
                                     "/from");
  }
  std::lock_guard<std::mutex> l(mu_);
  if (stopping_) return Status::Unavailable("the server is stopping: no new replays");
  if (queue_.size() >= max_queued_)
    return Status::Busy(std::to_string(queue_.size()) +
                        " replays are waiting behind the running one; try again later");
  auto job = std::make_unique<Job>();
  job->id = new_uuid_v7();
  job->created_at = now_micros();
  job->upload_bytes = request.upload.size();
  job->request = std::move(request);
  const std::string id = job->id;
  nlohmann::json out = {{"id", id}, {"state", job->state}};
  jobs_.emplace(id, std::move(job));
  queue_.push_back(id);
  cv_.notify_all();
  return out;
}

Result<nlohmann::json> ReplayJobs::job(const std::string& id) const {
  std::lock_guard<std::mutex> l(mu_);
  auto it = jobs_.find(id);
  if (it == jobs_.end()) return Status::NotFound("no replay job " + id);
  return job_json(*it->second, true);
}

nlohmann::json ReplayJobs::jobs() const {
  std::lock_guard<std::mutex> l(mu_);
  nlohmann::json list = nlohmann::json::array();
  // Ids are time-ordered UUIDs: reverse map order is newest first.
  for (auto it = jobs_.rbegin(); it != jobs_.rend(); ++it)
    list.push_back(job_json(*it->second, false));
  return {{"replays", list}};
}

Result<std::shared_ptr<ReplayFeed>> ReplayJobs::watch(const std::string& id) {
  std::lock_guard<std::mutex> l(mu_);
  auto it = jobs_.find(id);
  if (it == jobs_.end()) return Status::NotFound("no replay job " + id);
  Job& j = *it->second;
  auto feed = std::make_shared<ReplayFeed>();
  feed->push(payload_text({{"type", "state"}, {"job", job_json(j, false)}}));
  if (j.state == "done" || j.state == "failed") {
    feed->push(payload_text({{"type", "result"}, {"job", job_json(j, true)}}));
    feed->finish();
  } else {
    j.feeds.push_back(feed);
  }
  return feed;
}

void ReplayJobs::loop() {
  for (;;) {
    Job* job = nullptr;
    {
      std::unique_lock<std::mutex> l(mu_);
      cv_.wait(l, [&] { return stopping_ || !queue_.empty(); });
      if (stopping_) return;
      job = jobs_.at(queue_.front()).get();
      queue_.pop_front();
      job->state = "running";
      job->started_at = now_micros();
      broadcast(*job, payload_text({{"type", "state"}, {"job", job_json(*job, false)}}));
    }
    run(*job);
  }
}

void ReplayJobs::wait_for_live_reducers() {
  if (!host_) return;
  const auto deadline = Clock::now() + std::chrono::seconds(5);
  while (Clock::now() < deadline) {
    const std::int64_t last = log_.last_seq();
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
    if (!host_->wait_applied(last, left)) return;
    // The host appends an event's derived events just after it counts the event as applied.
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (log_.last_seq() == last) return;
  }
}

void ReplayJobs::run(Job& job) {
  // `job` stays in jobs_ while it runs: only finished jobs are trimmed.
  std::unique_ptr<Scratch> upload_dir;
  std::string path;
  Status failure;
  ReplayOptions o;
  {
    std::lock_guard<std::mutex> l(mu_);
    o.from_seq = job.request.from;
    o.to_seq = job.request.to;
  }
  if (job.upload_bytes > 0) {
    auto dir = Scratch::make("");
    if (!dir.ok()) {
      failure = dir.status();
    } else {
      upload_dir = std::move(*dir);
      path = upload_dir->file("upload.db");
      std::string bytes;
      {
        std::lock_guard<std::mutex> l(mu_);
        bytes = std::exchange(job.request.upload, {});
      }
      std::ofstream out(path, std::ios::binary);
      out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
      if (!out.flush()) failure = Status::IoError("cannot write the upload to " + path);
    }
  } else {
    wait_for_live_reducers();
    path = log_.options().path;
  }
  Result<ReplayReport> report = failure.ok() ? Status::Unavailable("not run") : failure;
  if (failure.ok()) {
    o.cfg = cfg_;
    o.catalogue = &catalogue_;
    o.verify = true;
    o.cancel = &cancel_;
    report = replay_log(path, o, [this, &job](const ReplayProgress& p) {
      std::lock_guard<std::mutex> l(mu_);
      job.progress = p;
      broadcast(job, payload_text({{"type", "progress"},
                                   {"id", job.id},
                                   {"applied", p.applied},
                                   {"total", p.total},
                                   {"seq", p.seq}}));
    });
  }
  std::lock_guard<std::mutex> l(mu_);
  job.finished_at = now_micros();
  if (report.ok()) {
    nlohmann::json r = to_json(*report);
    // An upload's scratch path means nothing to the client.
    if (job.upload_bytes > 0) r["path"] = "upload";
    job.result = std::move(r);
    job.state = "done";
  } else {
    std::string msg = report.status().to_string();
    if (job.upload_bytes > 0)
      for (size_t at; (at = msg.find(path)) != std::string::npos;)
        msg.replace(at, path.size(), "the uploaded file");
    job.error = msg;
    job.state = "failed";
  }
  broadcast(job, payload_text({{"type", "result"}, {"job", job_json(job, true)}}));
  for (auto& f : job.feeds) f->finish();
  job.feeds.clear();
  finished_.push_back(job.id);
  while (finished_.size() > keep_) {
    jobs_.erase(finished_.front());
    finished_.pop_front();
  }
}

void ReplayJobs::broadcast(Job& j, const std::string& message) {
  j.feeds.erase(std::remove_if(j.feeds.begin(), j.feeds.end(),
                               [](const std::shared_ptr<ReplayFeed>& f) { return f->closed(); }),
                j.feeds.end());
  for (auto& f : j.feeds) f->push(message);
}

nlohmann::json ReplayJobs::job_json(const Job& j, bool with_result) const {
  nlohmann::json out = {
      {"id", j.id},
      {"state", j.state},
      {"source", j.upload_bytes > 0 ? "upload" : "live"},
      {"from", j.request.from},
      {"to", j.request.to},
      {"created_at", j.created_at},
      {"started_at", j.started_at},
      {"finished_at", j.finished_at},
      {"progress",
       {{"applied", j.progress.applied}, {"total", j.progress.total}, {"seq", j.progress.seq}}},
      {"error", j.error.empty() ? nlohmann::json() : nlohmann::json(j.error)}};
  if (j.upload_bytes > 0) out["upload_bytes"] = j.upload_bytes;
  if (j.result) {
    const nlohmann::json& r = *j.result;
    nlohmann::json counts = nlohmann::json::object();
    for (const char* k :
         {"decisions", "same", "differ", "missing", "extra", "erased", "mismatches", "events"})
      counts[k] = r.at(k);
    out["counts"] = counts;
    out["verify"] = r.at("verify");
    if (with_result) out["result"] = r;
  } else {
    out["counts"] = nullptr;
    out["verify"] = nullptr;
  }
  return out;
}

}  // namespace hri
