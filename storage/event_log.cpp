// The writer, readers and subscriptions of the event log. Layout of the file: migrations/*.sql.
//
// Chain: hash(n) = SHA-256(hash(n-1) || canonical_envelope(event n)), hash(0) = genesis (or, in
// an export, the chain base recorded in log_meta). The canonical envelope splices in the payload
// text exactly as stored, so the chain covers ciphertext, never plaintext.
//
// Personal field on disk: {"$enc": base64(nonce || AES-256-GCM ciphertext || tag),
// "subject": "<subject>"}; the AAD is "<event id>/<field>", so a sealed value cannot be moved to
// another event or field. The subject is the event's user_id, or "session:<session>" for a person
// not yet identified.
#include "storage/event_log.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <condition_variable>
#include <cstdio>
#include <ctime>
#include <deque>
#include <filesystem>
#include <future>
#include <map>
#include <mutex>
#include <thread>
#include <unordered_map>

#include "storage/crypto.h"
#include "storage/events/foundation_events.h"
#include "storage/migrations.h"
#include "storage/sqlite_util.h"

namespace hri {

namespace {

std::string subject_of(const Event& e) { return e.user_id ? *e.user_id : "session:" + e.session; }

// The key of a scoped personal field (catalogue.h "x-personal"): one per scope and UTC day of the
// event's occurrence, so retention can destroy a day's images whole.
std::string scoped_subject(const std::string& subject, const std::string& scope, Micros at) {
  if (scope.empty()) return subject;
  std::time_t t = static_cast<std::time_t>(at / 1000000);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char day[40];
  std::snprintf(day, sizeof day, "%04d-%02d-%02d", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday);
  return subject + "/" + scope + "/" + day;
}

// Reducer checkpoints hold derived state, which may include personal fields (a name in the
// people projection), so they are sealed at rest under a key of their own; erasure destroys it
// (EventLog::rotate_checkpoint_key) once the reducers have dropped the person.
constexpr char kCheckpointSubject[] = "$checkpoints";

bool type_matches(const std::vector<std::string>& types, const std::string& type) {
  if (types.empty()) return true;
  for (const auto& t : types) {
    if (!t.empty() && t.back() == '*') {
      if (type.compare(0, t.size() - 1, t, 0, t.size() - 1) == 0) return true;
    } else if (t == type) {
      return true;
    }
  }
  return false;
}

std::string caused_by_text(const std::vector<std::int64_t>& v) {
  if (v.empty()) return "[]";
  std::string s = "[";
  for (size_t i = 0; i < v.size(); ++i) {
    if (i) s += ',';
    s += std::to_string(v[i]);
  }
  s += ']';
  return s;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Subscription state, shared between the consumer and the writer's notifier.

struct Subscription::State {
  std::weak_ptr<EventLog::Impl> log;
  EventLog::SubscribeOptions opts;
  size_t capacity = 0;
  mutable std::mutex mu;
  std::condition_variable cv;
  std::deque<EventPtr> buffer;   // GUARDED_BY(mu): live events since `armed`
  bool armed = false;            // GUARDED_BY(mu): buffer collects live events
  bool overflowed = false;       // GUARDED_BY(mu): buffer was full and dropped some
  bool live = false;             // GUARDED_BY(mu): delivering from the buffer
  bool closed = false;           // GUARDED_BY(mu)
  std::int64_t last = 0;         // GUARDED_BY(mu): last delivered seq
  std::function<void()> notify;  // GUARDED_BY(mu)

  bool matches(const Event& e) const {
    if (opts.user && (!e.user_id || *e.user_id != *opts.user)) return false;
    return type_matches(opts.types, e.type);
  }
};

// ---------------------------------------------------------------------------------------------

struct Request {
  enum class Kind { kAppend, kQuarantine, kSaveCheckpoint, kShred, kCheckpoint, kScrub } kind;
  std::vector<Event> events;
  std::vector<std::string> payload_texts;  // kAppend: each payload serialised by the caller
  AppendCallback done;
  std::function<void(Status)> done_status;
  // kQuarantine: source, reason, raw; kShred: subject; kSaveCheckpoint: checkpoint, state text;
  // kScrub: needles.
  std::string a, b, c;
  std::vector<std::string> needles;
  ReducerCheckpoint checkpoint;
};

class EventLog::Impl {
 public:
  Impl(EventLog* owner, const LogOptions& o, const Catalogue& c)
      : owner_(owner), opts_(o), cat_(c) {}

  Status open();
  void start_writer() {
    writer_ = std::thread([this] { writer_loop(); });
  }
  void close();

  Status enqueue(Request r, bool block);
  Result<std::vector<Event>> read(const Query& q);
  Result<sql::Db*> acquire_reader();
  void release_reader(sql::Db* db);
  Result<std::string> subject_key(sql::Db* db, const std::string& subject);
  void decrypt(Event* e, sql::Db* db);

  std::shared_ptr<Subscription::State> add_subscription(const SubscribeOptions& o);
  void notify_subscribers(const std::vector<EventPtr>& committed);
  std::string head_hash_hex() const {
    std::lock_guard<std::mutex> l(head_mu_);
    return crypto::to_hex(head_hash_);
  }

  EventLog* owner_;
  LogOptions opts_;
  const Catalogue& cat_;
  std::optional<crypto::SigningKey> key_;
  std::atomic<std::uint64_t> transactions_{0}, events_{0};
  std::atomic<std::uint64_t> writer_cache_bytes_{0};  // the write connection's page cache

  // Writer side.
  sql::Db wdb_;
  std::thread writer_;
  std::mutex qmu_;
  std::condition_variable q_nonempty_, q_space_;
  std::deque<Request> queue_;              // GUARDED_BY(qmu_)
  size_t queued_events_ = 0;               // GUARDED_BY(qmu_)
  bool stopping_ = false;                  // GUARDED_BY(qmu_)
  bool closed_ = false;                    // GUARDED_BY(qmu_)
  std::int64_t next_seq_ = 1;              // writer thread
  std::string prev_hash_;                  // writer thread: raw hash of next_seq_-1
  Micros last_recorded_ = 0;               // writer thread
  std::int64_t last_checkpoint_head_ = 0;  // writer thread: head_seq of the last checkpoint
  bool last_is_checkpoint_ = false;        // writer thread
  std::unordered_map<std::string, std::string> wkeys_;  // writer thread: subject -> key
  bool truncate_wal_ = false;  // writer thread: the group scrubbed bytes out of the quarantine
  int lock_fd_ = -1;           // flock'ed <path>.lock while open for writing

  mutable std::mutex head_mu_;
  std::string head_hash_;  // GUARDED_BY(head_mu_)

  // Readers.
  std::mutex rmu_;
  std::vector<std::unique_ptr<sql::Db>> readers_;  // GUARDED_BY(rmu_): idle connections
  std::atomic<std::uint64_t> readers_open_{0};     // read connections, idle and in use
  std::mutex kmu_;
  std::unordered_map<std::string, std::string> rkeys_;  // GUARDED_BY(kmu_): reader key cache

  // Subscriptions.
  std::mutex smu_;
  std::vector<std::weak_ptr<Subscription::State>> subs_;  // GUARDED_BY(smu_)

 private:
  void writer_loop();
  Status process_group(std::vector<Request>& group, std::vector<Status>* results,
                       std::vector<std::vector<std::int64_t>>* seqs,
                       std::vector<EventPtr>* committed, std::vector<std::string>* shredded);
  Status insert_event(Event& e, std::string payload_text, std::vector<std::int64_t>* seqs,
                      std::vector<EventPtr>* committed, std::vector<std::string>* new_keys);
  Status seal_personal(const Event& e, std::string* payload_text,
                       std::vector<std::string>* new_keys);
  // The subject's key, created when missing (writer thread).
  Result<std::string> writer_key(const std::string& subject, std::vector<std::string>* new_keys);
  Status append_checkpoint_locked(std::vector<EventPtr>* committed);

  // Transaction control, prepared once: the writer runs these for every group and batch.
  sql::Stmt begin_, commit_, rollback_, savepoint_, release_, rollback_to_;
  Status run(sql::Stmt& st, const char* what) {
    int rc = st.step();
    st.reset();
    return rc == SQLITE_DONE ? Status::Ok() : sql::error_status(wdb_.get(), rc, what);
  }
  sql::Stmt ins_event_, sel_seq_by_id_, sel_key_, ins_key_, del_key_, ins_quarantine_,
      up_checkpoint_;
};

Status EventLog::Impl::open() {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::path p(opts_.path);
  if (!opts_.read_only && p.has_parent_path()) fs::create_directories(p.parent_path(), ec);
  if (opts_.read_only && !fs::exists(p)) return Status::NotFound("no log at " + opts_.path);
  if (!opts_.read_only) {
    // One writer per log, across processes: two writers would fork the chain.
    const std::string lock_path = opts_.path + ".lock";
    lock_fd_ = ::open(lock_path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (lock_fd_ < 0) return Status::IoError("cannot create " + lock_path);
    if (::flock(lock_fd_, LOCK_EX | LOCK_NB) != 0) {
      char pid[32] = {0};
      ssize_t n = ::pread(lock_fd_, pid, sizeof pid - 1, 0);
      ::close(lock_fd_);
      lock_fd_ = -1;
      std::string who = n > 0 ? std::string(pid, static_cast<size_t>(n)) : "unknown";
      while (!who.empty() && who.back() == '\n') who.pop_back();
      return Status::Unavailable("another process (pid " + who + ") has " + opts_.path +
                                 " open for writing");
    }
    std::string me = std::to_string(::getpid()) + "\n";
    if (::ftruncate(lock_fd_, 0) != 0 || ::pwrite(lock_fd_, me.data(), me.size(), 0) < 0) {
      // The pid is only a courtesy for the message above; the lock itself is held.
    }
  }
  auto db = sql::Db::open(opts_.path, opts_.read_only, true);
  if (!db.ok()) return db.status();
  wdb_ = std::move(db.value());
  Status s;
  if (!opts_.read_only) {
    s = wdb_.exec(
        "PRAGMA journal_mode=WAL; PRAGMA synchronous=FULL; PRAGMA secure_delete=ON; "
        "PRAGMA cache_size=-" +
        std::to_string(kWriterCacheKiB) + "; PRAGMA wal_autocheckpoint=4000;");
    if (!s.ok()) return s.with_context(opts_.path);
    auto v = migrate(wdb_.get(), builtin_migrations(), opts_.path);
    if (!v.ok()) return v.status();
  } else {
    auto v = schema_version(wdb_.get());
    if (!v.ok()) return v.status().with_context(opts_.path);
    if (*v == 0) return Status::Corruption(opts_.path + " is not an hri event log");
    if (*v > builtin_migrations().back().version)
      return Status::NotSupported(opts_.path + " has schema version " + std::to_string(*v) +
                                  ", written by a newer hri; upgrade hri to read it");
  }

  // Chain head.
  prev_hash_ = crypto::genesis_hash();
  next_seq_ = 1;
  {
    sql::Stmt base(
        wdb_.get(),
        "SELECT key, value FROM log_meta WHERE key IN ('chain_base_seq','chain_base_hash')");
    if (!base.ok()) return Status::Corruption(opts_.path + ": " + base.prepare_error());
    while (base.step() == SQLITE_ROW) {
      if (base.col_text(0) == "chain_base_seq") next_seq_ = std::stoll(base.col_text(1)) + 1;
      if (base.col_text(0) == "chain_base_hash") {
        auto h = crypto::from_hex(base.col_text(1));
        if (!h.ok()) return Status::Corruption(opts_.path + ": bad chain_base_hash");
        prev_hash_ = *h;
      }
    }
    sql::Stmt head(wdb_.get(),
                   "SELECT seq, hash, recorded_at, type FROM events ORDER BY seq DESC LIMIT 1");
    if (head.step() == SQLITE_ROW) {
      next_seq_ = head.col_int(0) + 1;
      prev_hash_ = head.col_blob(1);
      last_recorded_ = head.col_int(2);
      last_is_checkpoint_ = head.col_text(3) == kLogCheckpoint;
    }
    sql::Stmt cp(wdb_.get(),
                 "SELECT seq FROM events WHERE type = 'log.checkpoint' ORDER BY seq DESC LIMIT 1");
    if (cp.step() == SQLITE_ROW) last_checkpoint_head_ = cp.col_int(0) - 1;
  }
  owner_->last_seq_.store(next_seq_ - 1, std::memory_order_release);
  head_hash_ = prev_hash_;

  if (opts_.read_only) return Status::Ok();

  std::string key_path =
      opts_.signing_key_path.empty() ? opts_.path + ".signing-key" : opts_.signing_key_path;
  auto key = crypto::SigningKey::load_or_create(key_path, opts_.create_signing_key);
  if (!key.ok()) return key.status();
  key_.emplace(std::move(key.value()));
  owner_->key_id_ = key_->key_id();
  owner_->public_key_hex_ = crypto::to_hex(key_->public_key());
  {
    sql::Stmt m(wdb_.get(), "INSERT OR IGNORE INTO log_meta(key, value) VALUES (?, ?)");
    m.bind(1, "public_key." + owner_->key_id_);
    m.bind(2, owner_->public_key_hex_);
    if (m.step() != SQLITE_DONE)
      return sql::error_status(wdb_.get(), SQLITE_ERROR, "recording the public key");
  }

  auto prep = [&](sql::Stmt& st, const char* q) -> Status {
    st = sql::Stmt(wdb_.get(), q);
    return st.ok() ? Status::Ok()
                   : Status::Corruption(std::string("preparing ") + q + ": " + st.prepare_error());
  };
  if (!(s = prep(
            ins_event_,
            "INSERT INTO events(seq, id, mode, type, schema_version, source, session, user_id, "
            "occurred_at, recorded_at, caused_by, payload, hash) VALUES "
            "(?,?,?,?,?,?,?,?,?,?,?,?,?) ON CONFLICT(id) DO NOTHING"))
           .ok())
    return s;
  if (!(s = prep(begin_, "BEGIN IMMEDIATE")).ok()) return s;
  if (!(s = prep(commit_, "COMMIT")).ok()) return s;
  if (!(s = prep(rollback_, "ROLLBACK")).ok()) return s;
  if (!(s = prep(savepoint_, "SAVEPOINT batch")).ok()) return s;
  if (!(s = prep(release_, "RELEASE batch")).ok()) return s;
  if (!(s = prep(rollback_to_, "ROLLBACK TO batch")).ok()) return s;
  if (!(s = prep(sel_seq_by_id_, "SELECT seq FROM events WHERE id = ?")).ok()) return s;
  if (!(s = prep(sel_key_, "SELECT key FROM subject_keys WHERE subject = ?")).ok()) return s;
  if (!(s = prep(ins_key_, "INSERT INTO subject_keys(subject, key, created_at) VALUES (?, ?, ?)"))
           .ok())
    return s;
  if (!(s = prep(del_key_, "DELETE FROM subject_keys WHERE subject = ?")).ok()) return s;
  if (!(s = prep(ins_quarantine_,
                 "INSERT INTO quarantine(received_at, source, reason, raw) VALUES (?,?,?,?)"))
           .ok())
    return s;
  if (!(s = prep(
            up_checkpoint_,
            "INSERT INTO reducer_checkpoints(name, version, last_seq, state, updated_at) "
            "VALUES (?,?,?,?,?) ON CONFLICT(name) DO UPDATE SET version=excluded.version, "
            "last_seq=excluded.last_seq, state=excluded.state, updated_at=excluded.updated_at"))
           .ok())
    return s;
  return Status::Ok();
}

Status EventLog::Impl::enqueue(Request r, bool block) {
  std::unique_lock<std::mutex> l(qmu_);
  if (stopping_ || closed_) return Status::Unavailable("the event log is closing");
  size_t n = std::max<size_t>(r.events.size(), 1);
  auto fits = [&] { return queued_events_ == 0 || queued_events_ + n <= opts_.queue_capacity; };
  if (!fits()) {
    if (!block)
      return Status::Busy("the event log's queue is full (" + std::to_string(queued_events_) +
                          " events waiting)");
    q_space_.wait(l, [&] { return fits() || stopping_; });
    if (stopping_) return Status::Unavailable("the event log is closing");
  }
  queued_events_ += n;
  queue_.push_back(std::move(r));
  l.unlock();
  q_nonempty_.notify_one();
  return Status::Ok();
}

void EventLog::Impl::writer_loop() {
  for (;;) {
    std::vector<Request> group;
    {
      std::unique_lock<std::mutex> l(qmu_);
      q_nonempty_.wait(l, [&] { return !queue_.empty() || stopping_; });
      if (queue_.empty() && stopping_) break;
      size_t n = 0;
      while (!queue_.empty()) {
        size_t k = std::max<size_t>(queue_.front().events.size(), 1);
        if (!group.empty() && n + k > opts_.max_group_events) break;
        n += k;
        group.push_back(std::move(queue_.front()));
        queue_.pop_front();
      }
      queued_events_ -= n;
    }
    q_space_.notify_all();

    std::vector<Status> results(group.size());
    std::vector<std::vector<std::int64_t>> seqs(group.size());
    std::vector<EventPtr> committed;
    std::vector<std::string> shredded;
    Status s = process_group(group, &results, &seqs, &committed, &shredded);
    if (s.ok()) {
      owner_->last_seq_.store(next_seq_ - 1, std::memory_order_release);
      {
        std::lock_guard<std::mutex> l(head_mu_);
        head_hash_ = prev_hash_;
      }
      transactions_.fetch_add(1, std::memory_order_relaxed);
      events_.fetch_add(committed.size(), std::memory_order_relaxed);
      int cache = 0, unused = 0;
      if (sqlite3_db_status(wdb_.get(), SQLITE_DBSTATUS_CACHE_USED, &cache, &unused, 0) ==
          SQLITE_OK)
        writer_cache_bytes_.store(static_cast<std::uint64_t>(cache), std::memory_order_relaxed);
      if (!shredded.empty()) {
        std::lock_guard<std::mutex> l(kmu_);
        for (const auto& subj : shredded) rkeys_.erase(subj);
      }
      if (!shredded.empty() || truncate_wal_) {
        // Push the pages that held the keys (or scrubbed bytes) out of the WAL (secure_delete
        // zeroed them).
        sqlite3_wal_checkpoint_v2(wdb_.get(), nullptr, SQLITE_CHECKPOINT_TRUNCATE, nullptr,
                                  nullptr);
      }
    }
    truncate_wal_ = false;
    // Acknowledge only now: the transaction has committed (or failed as a whole).
    for (size_t i = 0; i < group.size(); ++i) {
      Status r = s.ok() ? results[i] : s;
      if (group[i].done) {
        if (r.ok())
          group[i].done(AppendResult{std::move(seqs[i])});
        else
          group[i].done(r);
      }
      if (group[i].done_status) group[i].done_status(r);
    }
    if (s.ok() && !committed.empty()) notify_subscribers(committed);
  }
}

Status EventLog::Impl::process_group(std::vector<Request>& group, std::vector<Status>* results,
                                     std::vector<std::vector<std::int64_t>>* seqs,
                                     std::vector<EventPtr>* committed,
                                     std::vector<std::string>* shredded) {
  const std::int64_t group_seq = next_seq_;
  const std::string group_hash = prev_hash_;
  const Micros group_recorded = last_recorded_;
  const std::int64_t group_cp = last_checkpoint_head_;
  const bool group_is_cp = last_is_checkpoint_;
  std::vector<std::string> new_keys;
  auto restore = [&] {
    next_seq_ = group_seq;
    prev_hash_ = group_hash;
    last_recorded_ = group_recorded;
    last_checkpoint_head_ = group_cp;
    last_is_checkpoint_ = group_is_cp;
    for (const auto& k : new_keys) wkeys_.erase(k);
    committed->clear();
    shredded->clear();
  };

  Status s = run(begin_, "starting a transaction");
  if (!s.ok()) return s.with_context("starting a transaction");
  for (size_t i = 0; i < group.size(); ++i) {
    Request& r = group[i];
    switch (r.kind) {
      case Request::Kind::kAppend: {
        const std::int64_t seq0 = next_seq_;
        const std::string hash0 = prev_hash_;
        const bool cp0 = last_is_checkpoint_;
        const size_t committed0 = committed->size();
        const size_t keys0 = new_keys.size();
        Status rs = run(savepoint_, "starting a batch");
        for (size_t k = 0; rs.ok() && k < r.events.size(); ++k)
          rs = insert_event(r.events[k], std::move(r.payload_texts[k]), &(*seqs)[i], committed,
                            &new_keys);
        if (rs.ok()) {
          rs = run(release_, "ending a batch");
        } else {
          run(rollback_to_, "rolling a batch back");
          run(release_, "ending a batch");
          next_seq_ = seq0;
          prev_hash_ = hash0;
          last_is_checkpoint_ = cp0;
          committed->resize(committed0);
          for (size_t k = keys0; k < new_keys.size(); ++k) wkeys_.erase(new_keys[k]);
          new_keys.resize(keys0);
          (*seqs)[i].clear();
        }
        (*results)[i] = rs;
        break;
      }
      case Request::Kind::kQuarantine: {
        auto& st = ins_quarantine_;
        st.reset();
        st.bind(1, now_micros());
        st.bind(2, r.a);
        st.bind(3, r.b);
        st.bind_blob(4, r.c);
        int rc = st.step();
        (*results)[i] = rc == SQLITE_DONE ? Status::Ok()
                                          : sql::error_status(wdb_.get(), rc, "quarantining input");
        break;
      }
      case Request::Kind::kSaveCheckpoint: {
        auto key = writer_key(kCheckpointSubject, &new_keys);  // forgotten on a rollback
        if (!key.ok()) {
          (*results)[i] = key.status();
          break;
        }
        const std::string sealed = nlohmann::json{
            {"$enc", crypto::to_base64(crypto::seal(*key, r.a, "checkpoint/" + r.checkpoint.name))},
            {"subject",
             kCheckpointSubject}}.dump();
        r.a = sealed;
        auto& st = up_checkpoint_;
        st.reset();
        st.bind(1, r.checkpoint.name);
        st.bind(2, static_cast<std::int64_t>(r.checkpoint.version));
        st.bind(3, r.checkpoint.last_seq);
        st.bind(4, r.a);
        st.bind(5, now_micros());
        int rc = st.step();
        (*results)[i] = rc == SQLITE_DONE
                            ? Status::Ok()
                            : sql::error_status(wdb_.get(), rc, "saving a reducer checkpoint");
        break;
      }
      case Request::Kind::kScrub: {
        // Quarantined bytes that mention any needle (erasure: the person's id and name).
        std::int64_t removed = 0;
        Status rs;
        for (const std::string& n : r.needles) {
          if (n.empty()) continue;
          sql::Stmt st(wdb_.get(),
                       "DELETE FROM quarantine WHERE instr(raw, ?) > 0 OR "
                       "instr(reason, ?) > 0 OR instr(source, ?) > 0");
          st.bind_blob(1, n);
          st.bind(2, n);
          st.bind(3, n);
          int rc = st.step();
          if (rc != SQLITE_DONE) {
            rs = sql::error_status(wdb_.get(), rc, "scrubbing the quarantine");
            break;
          }
          removed += sqlite3_changes(wdb_.get());
        }
        if (rs.ok()) (*seqs)[i].push_back(removed);
        (*results)[i] = rs;
        if (rs.ok() && removed > 0) truncate_wal_ = true;
        break;
      }
      case Request::Kind::kShred: {
        auto& st = del_key_;
        st.reset();
        st.bind(1, r.a);
        int rc = st.step();
        if (rc == SQLITE_DONE) {
          wkeys_.erase(r.a);
          shredded->push_back(r.a);
          (*results)[i] = sqlite3_changes(wdb_.get())
                              ? Status::Ok()
                              : Status::NotFound("no key for subject " + r.a);
        } else {
          (*results)[i] = sql::error_status(wdb_.get(), rc, "destroying a key");
        }
        break;
      }
      case Request::Kind::kCheckpoint: {
        const size_t before = committed->size();
        (*results)[i] = last_is_checkpoint_ ? Status::Ok() : append_checkpoint_locked(committed);
        if ((*results)[i].ok() && committed->size() > before)
          (*seqs)[i].push_back(committed->back()->seq);
        break;
      }
    }
  }
  // Periodic signed checkpoint, in the same transaction as the events it covers.
  if (key_ && opts_.checkpoint_every > 0 && !last_is_checkpoint_ &&
      (next_seq_ - 1) - last_checkpoint_head_ >= opts_.checkpoint_every) {
    s = append_checkpoint_locked(committed);
    if (!s.ok()) {
      run(rollback_, "rolling back");
      restore();
      return s;
    }
  }
  s = run(commit_, "committing");
  if (!s.ok()) {
    run(rollback_, "rolling back");
    restore();
    return s.with_context("committing appends");
  }
  return Status::Ok();
}

// *payload_text holds the plaintext payload's JSON; when the type has personal fields present,
// it is replaced by the JSON with those fields sealed.
Result<std::string> EventLog::Impl::writer_key(const std::string& subject,
                                               std::vector<std::string>* new_keys) {
  if (auto it = wkeys_.find(subject); it != wkeys_.end()) return it->second;
  std::string key;
  sel_key_.reset();
  sel_key_.bind(1, subject);
  if (sel_key_.step() == SQLITE_ROW) {
    key = sel_key_.col_blob(0);
  } else {
    key = crypto::random_bytes(32);
    ins_key_.reset();
    ins_key_.bind(1, subject);
    ins_key_.bind_blob(2, key);
    ins_key_.bind(3, now_micros());
    int rc = ins_key_.step();
    if (rc != SQLITE_DONE) {
      sel_key_.reset();
      return sql::error_status(wdb_.get(), rc, "creating a personal-data key");
    }
    if (new_keys) new_keys->push_back(subject);
  }
  sel_key_.reset();
  wkeys_[subject] = key;
  return key;
}

Status EventLog::Impl::seal_personal(const Event& e, std::string* payload_text,
                                     std::vector<std::string>* new_keys) {
  const EventType* t = cat_.find(e.type, e.schema_version);
  if (!t || t->personal.empty()) return Status::Ok();
  bool any = false;
  for (const auto& f : t->personal) any = any || e.payload.contains(f);
  if (!any) return Status::Ok();
  const std::string subject = subject_of(e);
  nlohmann::json stored = e.payload;
  for (size_t i = 0; i < t->personal.size(); ++i) {
    const std::string& f = t->personal[i];
    auto it = stored.find(f);
    if (it == stored.end()) continue;
    const std::string scope = i < t->personal_scope.size() ? t->personal_scope[i] : "";
    const std::string field_subject = scoped_subject(subject, scope, e.occurred_at);
    auto key = writer_key(field_subject, new_keys);
    if (!key.ok()) return key.status();
    std::string sealed = crypto::seal(*key, *dump_json(*it), e.id + "/" + f);
    *it = {{"$enc", crypto::to_base64(sealed)}, {"subject", field_subject}};
  }
  *payload_text = *dump_json(stored);  // valid: the plaintext was checked on append
  return Status::Ok();
}

Status EventLog::Impl::insert_event(Event& e, std::string payload_text,
                                    std::vector<std::int64_t>* seqs,
                                    std::vector<EventPtr>* committed,
                                    std::vector<std::string>* new_keys) {
  if (e.id.empty()) e.id = new_uuid_v7();
  auto idb = uuid_to_bytes(e.id);
  if (!idb.ok()) return idb.status();
  e.seq = next_seq_;
  last_recorded_ = std::max(last_recorded_, now_micros());
  e.recorded_at = last_recorded_;
  Status s = seal_personal(e, &payload_text, new_keys);
  if (!s.ok()) return s;
  std::string caused = caused_by_text(e.caused_by);
  std::string hash = crypto::sha256(prev_hash_, canonical_envelope(e, payload_text));

  auto& st = ins_event_;
  st.reset();
  st.bind(1, e.seq);
  st.bind_blob_static(2, *idb);
  st.bind_static(3, to_string(e.mode));
  st.bind_static(4, e.type);
  st.bind(5, static_cast<std::int64_t>(e.schema_version));
  st.bind_static(6, e.source);
  st.bind_static(7, e.session);
  if (e.user_id)
    st.bind_static(8, *e.user_id);
  else
    st.bind_null(8);
  st.bind(9, e.occurred_at);
  st.bind(10, e.recorded_at);
  st.bind_static(11, caused);
  st.bind_static(12, payload_text);
  st.bind_blob_static(13, hash);
  int rc = st.step();
  st.reset();
  if (rc != SQLITE_DONE) return sql::error_status(wdb_.get(), rc, "appending " + e.type);
  if (sqlite3_changes(wdb_.get()) == 0) {
    // The id is already in the log: idempotent, answer with the original seq.
    sel_seq_by_id_.reset();
    sel_seq_by_id_.bind_blob(1, *idb);
    if (sel_seq_by_id_.step() != SQLITE_ROW)
      return Status::IoError("id conflict but no row for " + e.id);
    seqs->push_back(sel_seq_by_id_.col_int(0));
    sel_seq_by_id_.reset();
    return Status::Ok();
  }
  prev_hash_ = std::move(hash);
  e.hash = crypto::to_hex(prev_hash_);
  seqs->push_back(e.seq);
  ++next_seq_;
  last_is_checkpoint_ = e.type == kLogCheckpoint;
  committed->push_back(std::make_shared<const Event>(std::move(e)));  // e is not read again
  return Status::Ok();
}

Status EventLog::Impl::append_checkpoint_locked(std::vector<EventPtr>* committed) {
  if (!key_) return Status::Unavailable("no signing key");
  Event cp;
  cp.type = kLogCheckpoint;
  cp.source = "log";
  cp.session = "log";
  cp.occurred_at = std::max(last_recorded_, now_micros());
  LogCheckpoint body;
  body.head_seq = next_seq_ - 1;
  body.head_hash = crypto::to_hex(prev_hash_);
  body.signature = crypto::to_hex(key_->sign(checkpoint_message(body.head_seq, body.head_hash)));
  body.key_id = key_->key_id();
  cp.payload = body;
  std::vector<std::int64_t> seqs;
  std::vector<std::string> keys;
  Status s = insert_event(cp, *dump_json(cp.payload), &seqs, committed, &keys);
  if (s.ok()) last_checkpoint_head_ = body.head_seq;
  return s;
}

void EventLog::Impl::close() {
  {
    std::lock_guard<std::mutex> l(qmu_);
    if (closed_) return;
    if (!opts_.read_only && writer_.joinable()) {
      // The final checkpoint goes last, behind everything already queued.
      Request r;
      r.kind = Request::Kind::kCheckpoint;
      queued_events_ += 1;
      queue_.push_back(std::move(r));
    }
    stopping_ = true;
  }
  q_nonempty_.notify_all();
  q_space_.notify_all();
  if (writer_.joinable()) writer_.join();
  {
    std::lock_guard<std::mutex> l(qmu_);
    closed_ = true;
  }
  if (!opts_.read_only && wdb_.get()) {
    sqlite3_wal_checkpoint_v2(wdb_.get(), nullptr, SQLITE_CHECKPOINT_PASSIVE, nullptr, nullptr);
    wdb_.exec("PRAGMA optimize");
  }
  std::vector<std::shared_ptr<Subscription::State>> subs;
  {
    std::lock_guard<std::mutex> l(smu_);
    for (auto& w : subs_)
      if (auto s = w.lock()) subs.push_back(s);
    subs_.clear();
  }
  for (auto& s : subs) {
    std::function<void()> fn;
    {
      std::lock_guard<std::mutex> l(s->mu);
      s->closed = true;
      fn = s->notify;
    }
    s->cv.notify_all();
    if (fn) fn();
  }
  {
    std::lock_guard<std::mutex> l(rmu_);
    readers_open_ -= readers_.size();
    readers_.clear();
  }
  wdb_ = sql::Db();
  if (lock_fd_ >= 0) {
    ::close(lock_fd_);
    lock_fd_ = -1;
  }
}

// ---------------------------------------------------------------------------------------------
// Readers.

Result<sql::Db*> EventLog::Impl::acquire_reader() {
  {
    std::lock_guard<std::mutex> l(rmu_);
    if (!readers_.empty()) {
      sql::Db* db = readers_.back().release();
      readers_.pop_back();
      return db;
    }
  }
  auto db = sql::Db::open(opts_.path, true, false);
  if (!db.ok()) return db.status();
  auto* p = new sql::Db(std::move(db.value()));
  p->exec("PRAGMA cache_size=-" + std::to_string(kReaderCacheKiB));
  ++readers_open_;
  return p;
}

void EventLog::Impl::release_reader(sql::Db* db) {
  std::lock_guard<std::mutex> l(rmu_);
  if (readers_.size() < 8) {
    readers_.emplace_back(db);
  } else {
    delete db;
    --readers_open_;
  }
}

Result<std::string> EventLog::Impl::subject_key(sql::Db* db, const std::string& subject) {
  {
    std::lock_guard<std::mutex> l(kmu_);
    if (auto it = rkeys_.find(subject); it != rkeys_.end()) return it->second;
  }
  sql::Stmt st(db->get(), "SELECT key FROM subject_keys WHERE subject = ?");
  st.bind(1, subject);
  if (st.step() != SQLITE_ROW) return Status::NotFound("no key for " + subject);
  std::string key = st.col_blob(0);
  std::lock_guard<std::mutex> l(kmu_);
  rkeys_[subject] = key;
  return key;
}

void EventLog::Impl::decrypt(Event* e, sql::Db* db) {
  const EventType* t = cat_.find(e->type, e->schema_version);
  if (!t || t->personal.empty()) return;
  for (const auto& f : t->personal) {
    auto it = e->payload.find(f);
    if (it == e->payload.end() || !it->is_object() || !it->contains("$enc")) continue;
    auto key = subject_key(db, it->value("subject", ""));
    if (!key.ok()) {
      *it = {{"$erased", true}};
      continue;
    }
    auto sealed = crypto::from_base64(it->value("$enc", ""));
    auto plain = sealed.ok() ? crypto::open(*key, *sealed, e->id + "/" + f)
                             : Result<std::string>(sealed.status());
    if (!plain.ok()) {
      *it = {{"$unreadable", plain.status().message()}};
      continue;
    }
    try {
      *it = nlohmann::json::parse(*plain);
    } catch (const nlohmann::json::exception&) {
      *it = {{"$unreadable", "decrypted field is not JSON"}};
    }
  }
}

Result<std::vector<Event>> EventLog::Impl::read(const Query& q) {
  std::string sql = std::string("SELECT ") + sql::kEventColumns + " FROM events WHERE seq > ?";
  if (q.to_seq > 0) sql += " AND seq <= ?";
  if (!q.types.empty()) {
    sql += " AND (";
    for (size_t i = 0; i < q.types.size(); ++i) {
      if (i) sql += " OR ";
      const auto& t = q.types[i];
      sql += (!t.empty() && t.back() == '*') ? "(type >= ? AND type < ?)" : "type = ?";
    }
    sql += ")";
  }
  if (q.user) sql += " AND user_id = ?";
  if (q.from) sql += " AND occurred_at >= ?";
  if (q.to) sql += " AND occurred_at < ?";
  sql += " ORDER BY seq LIMIT ?";

  auto dbr = acquire_reader();
  if (!dbr.ok()) return dbr.status();
  sql::Db* db = *dbr;
  struct Release {
    Impl* self;
    sql::Db* db;
    ~Release() { self->release_reader(db); }
  } release{this, db};

  sql::Stmt st(db->get(), sql);
  if (!st.ok()) return Status::Corruption("reading events: " + st.prepare_error());
  int i = 1;
  st.bind(i++, q.after);
  if (q.to_seq > 0) st.bind(i++, q.to_seq);
  for (const auto& t : q.types) {
    if (!t.empty() && t.back() == '*') {
      std::string prefix = t.substr(0, t.size() - 1);
      std::string upper = prefix;
      if (!upper.empty())
        upper.back() = static_cast<char>(upper.back() + 1);
      else
        upper = "\x7f";
      st.bind(i++, prefix);
      st.bind(i++, upper);
    } else {
      st.bind(i++, t);
    }
  }
  if (q.user) st.bind(i++, *q.user);
  if (q.from) st.bind(i++, *q.from);
  if (q.to) st.bind(i++, *q.to);
  st.bind(i++, static_cast<std::int64_t>(q.limit));

  std::vector<Event> out;
  out.reserve(std::min<size_t>(q.limit, 4096));
  int rc;
  while ((rc = st.step()) == SQLITE_ROW) {
    Event e;
    if (std::string bad = sql::read_envelope(st, &e); !bad.empty())
      return Status::Corruption("event " + std::to_string(e.seq) + ": " + bad);
    const char* caused = reinterpret_cast<const char*>(sqlite3_column_text(st.get(), 10));
    const char* payload = reinterpret_cast<const char*>(sqlite3_column_text(st.get(), 11));
    try {
      if (caused && !(caused[0] == '[' && caused[1] == ']'))
        e.caused_by = nlohmann::json::parse(caused).get<std::vector<std::int64_t>>();
      e.payload = nlohmann::json::parse(payload, payload + sqlite3_column_bytes(st.get(), 11));
    } catch (const nlohmann::json::exception& ex) {
      return Status::Corruption("event " + std::to_string(e.seq) +
                                " does not decode: " + ex.what());
    }
    e.hash = crypto::to_hex(st.col_blob(12));
    if (q.decrypt) decrypt(&e, db);
    if (const EventType* t = cat_.latest(e.type); t && e.schema_version < t->version) {
      Status us = cat_.upgrade(&e);
      if (!us.ok()) return us.with_context("event " + std::to_string(e.seq));
    }
    out.push_back(std::move(e));
  }
  if (rc != SQLITE_DONE) return sql::error_status(db->get(), rc, "reading events");
  return out;
}

// ---------------------------------------------------------------------------------------------
// Subscriptions.

std::shared_ptr<Subscription::State> EventLog::Impl::add_subscription(const SubscribeOptions& o) {
  auto s = std::make_shared<Subscription::State>();
  s->opts = o;
  s->last = o.after;
  s->capacity = std::max<size_t>(opts_.subscription_buffer, 1);
  std::lock_guard<std::mutex> l(smu_);
  subs_.erase(std::remove_if(subs_.begin(), subs_.end(), [](auto& w) { return w.expired(); }),
              subs_.end());
  subs_.push_back(s);
  bool closed;
  {
    std::lock_guard<std::mutex> q(qmu_);
    closed = closed_;
  }
  if (closed) s->closed = true;
  return s;
}

void EventLog::Impl::notify_subscribers(const std::vector<EventPtr>& committed) {
  std::vector<std::shared_ptr<Subscription::State>> subs;
  {
    std::lock_guard<std::mutex> l(smu_);
    subs.reserve(subs_.size());
    for (auto& w : subs_)
      if (auto s = w.lock()) subs.push_back(std::move(s));
  }
  for (auto& s : subs) {
    std::function<void()> fn;
    bool any = false;
    {
      std::lock_guard<std::mutex> l(s->mu);
      if (s->closed || !s->armed) continue;
      for (const auto& e : committed) {
        if (!s->matches(*e)) continue;
        if (s->overflowed) break;
        if (s->buffer.size() >= s->capacity) {
          s->overflowed = true;
          any = true;
          break;
        }
        s->buffer.push_back(e);
        any = true;
      }
      if (any) fn = s->notify;
    }
    if (any) {
      s->cv.notify_all();
      if (fn) fn();
    }
  }
}

Subscription::~Subscription() { close(); }

void Subscription::set_notify(std::function<void()> fn) {
  std::lock_guard<std::mutex> l(state_->mu);
  state_->notify = std::move(fn);
}

void Subscription::close() {
  {
    std::lock_guard<std::mutex> l(state_->mu);
    state_->closed = true;
    state_->notify = nullptr;
    state_->buffer.clear();
  }
  state_->cv.notify_all();
}

std::int64_t Subscription::last_delivered() const {
  std::lock_guard<std::mutex> l(state_->mu);
  return state_->last;
}

bool Subscription::catching_up() const {
  std::lock_guard<std::mutex> l(state_->mu);
  return !state_->live;
}

Result<std::vector<EventPtr>> Subscription::next(size_t max, std::chrono::milliseconds timeout) {
  State& s = *state_;
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  max = std::max<size_t>(max, 1);
  std::unique_lock<std::mutex> l(s.mu);
  for (;;) {
    if (s.closed) return Status::Unavailable("subscription closed");
    if (s.live) {
      if (s.overflowed) {
        if (s.opts.fail_when_behind)
          return Status::Busy("subscriber fell more than " + std::to_string(s.capacity) +
                              " events behind");
        s.live = false;  // catch up from the file again
        continue;
      }
      std::vector<EventPtr> out;
      while (!s.buffer.empty() && out.size() < max) {
        EventPtr e = std::move(s.buffer.front());
        s.buffer.pop_front();
        if (e->seq <= s.last) continue;
        s.last = e->seq;
        out.push_back(std::move(e));
      }
      if (!out.empty()) return out;
      if (std::chrono::steady_clock::now() >= deadline) return out;
      s.cv.wait_until(l, deadline);
      continue;
    }
    // Catching up. Arm the live buffer before reading, so that an event is either committed
    // before the read (and read) or notified after arming (and buffered).
    if (!s.armed || s.overflowed) {
      s.buffer.clear();
      s.overflowed = false;
      s.armed = true;
    }
    auto log = s.log.lock();
    if (!log) return Status::Unavailable("the event log is closed");
    Query q;
    q.after = s.last;
    q.limit = max;
    q.types = s.opts.types;
    q.user = s.opts.user;
    l.unlock();
    auto page = log->read(q);
    l.lock();
    if (!page.ok()) return page.status();
    if (s.closed) return Status::Unavailable("subscription closed");
    if (!page->empty()) {
      std::vector<EventPtr> out;
      out.reserve(page->size());
      for (auto& e : *page) out.push_back(std::make_shared<const Event>(std::move(e)));
      s.last = out.back()->seq;
      return out;
    }
    if (s.overflowed) continue;  // re-arm and read again
    s.live = true;               // everything after s.last is in the buffer from here on
  }
}

// ---------------------------------------------------------------------------------------------
// EventLog.

EventLog::EventLog(const LogOptions& options, const Catalogue& catalogue)
    : options_(options),
      catalogue_(catalogue),
      impl_(std::make_shared<Impl>(this, options, catalogue)) {}

EventLog::~EventLog() { close(); }

Result<std::unique_ptr<EventLog>> EventLog::open(const LogOptions& options,
                                                 const Catalogue& catalogue) {
  std::unique_ptr<EventLog> log(new EventLog(options, catalogue));
  Status s = log->impl_->open();
  if (!s.ok()) {
    log->impl_->closed_ = true;
    if (log->impl_->lock_fd_ >= 0) ::close(log->impl_->lock_fd_);
    log->impl_->lock_fd_ = -1;
    return s;
  }
  if (!options.read_only) log->impl_->start_writer();
  return log;
}

void EventLog::close() {
  if (impl_) impl_->close();
}

// Validates every event and serialises its payload, on the caller's thread (the single writer
// thread then only hashes and inserts). Invalid UTF-8 anywhere is refused here: it could neither
// be serialised nor hashed.
static Status validate_batch(const Catalogue& cat, const std::vector<Event>& batch,
                             std::vector<std::string>* payload_texts) {
  payload_texts->clear();
  payload_texts->reserve(batch.size());
  for (size_t i = 0; i < batch.size(); ++i) {
    const Event& e = batch[i];
    Status s = validate_envelope_text(e);
    if (s.ok()) s = cat.validate(e);
    if (s.ok()) {
      auto text = dump_json(e.payload);
      if (text)
        payload_texts->push_back(std::move(*text));
      else
        s = Status::InvalidArgument("payload holds a string that is not valid UTF-8", "/payload");
    }
    if (!s.ok())
      return batch.size() > 1
                 ? s.with_context("event " + std::to_string(i), "/" + std::to_string(i))
                 : s;
  }
  return Status::Ok();
}

Result<AppendResult> EventLog::append(std::vector<Event> batch) {
  if (options_.read_only) return Status::Unavailable("the log is open read-only");
  Request r;
  Status s = validate_batch(catalogue_, batch, &r.payload_texts);
  if (!s.ok()) return s;
  if (batch.empty()) return AppendResult{};
  auto p = std::make_shared<std::promise<Result<AppendResult>>>();
  auto f = p->get_future();
  r.kind = Request::Kind::kAppend;
  r.events = std::move(batch);
  r.done = [p](Result<AppendResult> res) { p->set_value(std::move(res)); };
  s = impl_->enqueue(std::move(r), true);
  if (!s.ok()) return s;
  return f.get();
}

Status EventLog::append_async(std::vector<Event> batch, AppendCallback done) {
  if (options_.read_only) return Status::Unavailable("the log is open read-only");
  Request r;
  Status s = validate_batch(catalogue_, batch, &r.payload_texts);
  if (!s.ok()) return s;
  if (batch.empty()) {
    done(AppendResult{});
    return Status::Ok();
  }
  r.kind = Request::Kind::kAppend;
  r.events = std::move(batch);
  r.done = std::move(done);
  return impl_->enqueue(std::move(r), false);
}

Result<std::vector<Event>> EventLog::read(const Query& q) const { return impl_->read(q); }

Result<Event> EventLog::get(std::int64_t seq) const {
  Query q;
  q.after = seq - 1;
  q.to_seq = seq;
  q.limit = 1;
  auto r = impl_->read(q);
  if (!r.ok()) return r.status();
  if (r->empty()) return Status::NotFound("no event with seq " + std::to_string(seq));
  return std::move(r->front());
}

std::unique_ptr<Subscription> EventLog::subscribe(const SubscribeOptions& options) {
  auto state = impl_->add_subscription(options);
  state->log = impl_;
  return std::unique_ptr<Subscription>(new Subscription(std::move(state)));
}

std::string EventLog::head_hash() const { return impl_->head_hash_hex(); }

static Status run_sync(EventLog::Impl& impl, Request r) {
  auto p = std::make_shared<std::promise<Status>>();
  auto f = p->get_future();
  r.done_status = [p](Status s) { p->set_value(std::move(s)); };
  Status s = impl.enqueue(std::move(r), true);
  if (!s.ok()) return s;
  return f.get();
}

Result<std::int64_t> EventLog::checkpoint() {
  if (options_.read_only) return Status::Unavailable("the log is open read-only");
  auto p = std::make_shared<std::promise<Result<AppendResult>>>();
  auto f = p->get_future();
  Request r;
  r.kind = Request::Kind::kCheckpoint;
  r.done = [p](Result<AppendResult> res) { p->set_value(std::move(res)); };
  Status s = impl_->enqueue(std::move(r), true);
  if (!s.ok()) return s;
  auto res = f.get();
  if (!res.ok()) return res.status();
  return res->seqs.empty() ? last_seq() : res->seqs.front();
}

Status EventLog::shred_key(const std::string& subject) {
  if (options_.read_only) return Status::Unavailable("the log is open read-only");
  Request r;
  r.kind = Request::Kind::kShred;
  r.a = subject;
  return run_sync(*impl_, std::move(r));
}

Result<std::vector<SubjectKey>> EventLog::subjects(const std::string& prefix) const {
  auto db = impl_->acquire_reader();
  if (!db.ok()) return db.status();
  std::vector<SubjectKey> out;
  {
    sql::Stmt st((*db)->get(),
                 "SELECT subject, created_at FROM subject_keys WHERE substr(subject, 1, ?) = ? "
                 "ORDER BY subject");
    st.bind(1, static_cast<std::int64_t>(prefix.size()));
    st.bind(2, prefix);
    while (st.step() == SQLITE_ROW) out.push_back({st.col_text(0), st.col_int(1)});
  }
  impl_->release_reader(*db);
  return out;
}

Result<std::int64_t> EventLog::scrub_quarantine(const std::vector<std::string>& needles) {
  if (options_.read_only) return Status::Unavailable("the log is open read-only");
  auto p = std::make_shared<std::promise<Result<AppendResult>>>();
  auto f = p->get_future();
  Request r;
  r.kind = Request::Kind::kScrub;
  r.needles = needles;
  r.done = [p](Result<AppendResult> res) { p->set_value(std::move(res)); };
  Status s = impl_->enqueue(std::move(r), true);
  if (!s.ok()) return s;
  auto res = f.get();
  if (!res.ok()) return res.status();
  return res->seqs.empty() ? 0 : res->seqs.front();
}

Status EventLog::rotate_checkpoint_key() {
  Status s = shred_key(kCheckpointSubject);
  return s.code() == Status::Code::kNotFound ? Status::Ok() : s;
}

bool EventLog::has_key(const std::string& subject) const {
  auto db = impl_->acquire_reader();
  if (!db.ok()) return false;
  sql::Stmt st((*db)->get(), "SELECT 1 FROM subject_keys WHERE subject = ?");
  st.bind(1, subject);
  bool found = st.step() == SQLITE_ROW;
  impl_->release_reader(*db);
  return found;
}

Status EventLog::quarantine(const std::string& source, const std::string& reason,
                            const std::string& raw) {
  if (options_.read_only) return Status::Unavailable("the log is open read-only");
  Request r;
  r.kind = Request::Kind::kQuarantine;
  r.a = source;
  r.b = reason;
  r.c = raw;
  return run_sync(*impl_, std::move(r));
}

Result<std::vector<QuarantineEntry>> EventLog::read_quarantine(std::int64_t after,
                                                               size_t limit) const {
  auto db = impl_->acquire_reader();
  if (!db.ok()) return db.status();
  std::vector<QuarantineEntry> out;
  {
    sql::Stmt st((*db)->get(),
                 "SELECT id, received_at, source, reason, raw FROM quarantine WHERE id > ? ORDER "
                 "BY id LIMIT ?");
    st.bind(1, after);
    st.bind(2, static_cast<std::int64_t>(limit));
    while (st.step() == SQLITE_ROW)
      out.push_back({st.col_int(0), st.col_int(1), st.col_text(2), st.col_text(3), st.col_blob(4)});
  }
  impl_->release_reader(*db);
  return out;
}

Status EventLog::save_reducer_checkpoint(const ReducerCheckpoint& cp) {
  if (options_.read_only) return Status::Unavailable("the log is open read-only");
  auto state = dump_json(cp.state);
  if (!state)
    return Status::InvalidArgument("state of reducer " + cp.name + " holds invalid UTF-8");
  Request r;
  r.kind = Request::Kind::kSaveCheckpoint;
  r.checkpoint = cp;
  r.a = std::move(*state);
  return run_sync(*impl_, std::move(r));
}

Result<std::optional<ReducerCheckpoint>> EventLog::load_reducer_checkpoint(
    const std::string& name) const {
  auto db = impl_->acquire_reader();
  if (!db.ok()) return db.status();
  std::optional<ReducerCheckpoint> out;
  Status err;
  {
    sql::Stmt st((*db)->get(),
                 "SELECT version, last_seq, state FROM reducer_checkpoints WHERE name = ?");
    st.bind(1, name);
    if (st.step() == SQLITE_ROW) {
      ReducerCheckpoint cp;
      cp.name = name;
      cp.version = static_cast<int>(st.col_int(0));
      cp.last_seq = st.col_int(1);
      try {
        cp.state = nlohmann::json::parse(st.col_text(2));
        // Sealed at rest (kCheckpointSubject): open it; a checkpoint whose key was destroyed
        // (erasure rotates it) is as good as none, and the reducer rebuilds from the log.
        bool usable = true;
        if (cp.state.is_object() && cp.state.contains("$enc") && cp.state.size() == 2) {
          auto key = impl_->subject_key(*db, kCheckpointSubject);
          auto sealed = crypto::from_base64(cp.state.value("$enc", ""));
          auto plain = key.ok() && sealed.ok()
                           ? crypto::open(*key, *sealed, "checkpoint/" + name)
                           : Result<std::string>(Status::NotFound("no checkpoint key"));
          usable = plain.ok();
          if (usable) cp.state = nlohmann::json::parse(*plain);
        }
        if (usable) out = std::move(cp);
      } catch (const nlohmann::json::exception& e) {
        err = Status::Corruption("checkpoint of " + name + " is not JSON: " + e.what());
      }
    }
  }
  impl_->release_reader(*db);
  if (!err.ok()) return err;
  return out;
}

EventLog::Stats EventLog::stats() const {
  Stats s;
  s.transactions = impl_->transactions_.load();
  s.events = impl_->events_.load();
  s.readers = impl_->readers_open_.load();
  s.writer_cache_bytes = impl_->writer_cache_bytes_.load(std::memory_order_relaxed);
  // A read-only log's own connection keeps SQLite's default cache (2000 KiB).
  s.cache_limit_bytes =
      ((impl_->opts_.read_only ? 2000 : kWriterCacheKiB) + s.readers * kReaderCacheKiB) * 1024;
  std::lock_guard<std::mutex> l(impl_->qmu_);
  s.queued = impl_->queued_events_;
  return s;
}

}  // namespace hri
