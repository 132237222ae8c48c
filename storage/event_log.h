// The append-only event log: a SQLite file in WAL mode (layout: migrations/0001_create_events.sql).
//
// One writer thread owns the write connection. Producers on any thread hand it batches through a
// bounded queue; the writer commits many batches in one transaction (group commit, with
// synchronous=FULL) and acknowledges each batch with its seqs only after that transaction
// commits. A batch is atomic: it is appended whole or not at all, and a failing batch does not
// take the others of its group with it (each batch runs in its own SAVEPOINT).
//
// Each stored event carries the chain hash SHA-256(previous hash || canonical envelope), from a
// fixed genesis. Every `checkpoint_every` events and at close the log appends a log.checkpoint
// signed with the server's Ed25519 key. Personal payload fields (the catalogue's "x-personal") are
// encrypted with the subject's own key (AES-256-GCM) before hashing; shred_key() destroys the key.
//
// Thread-safety: every public method may be called from any thread, unless it says otherwise.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "storage/events/catalogue.h"
#include "storage/events/event.h"
#include "storage/events/status.h"

namespace hri {

class Subscription;

struct LogOptions {
  std::string path = "var/hri.db";  // SQLite file; its folder is created if missing
  std::string signing_key_path;     // Ed25519 private key (PEM); default: path + ".signing-key"
  bool create_signing_key = true;   // make the key pair if the key file is missing
  size_t queue_capacity = 100000;   // events waiting for the writer before appends block/Busy
  size_t max_group_events = 10000;  // events committed in one transaction at most
  std::int64_t checkpoint_every =
      10000;  // append a signed log.checkpoint every N events (0: only at close)
  size_t subscription_buffer = 10000;  // live events buffered per subscription
  bool read_only = false;              // open for reading only (verify, export source): no writer
};

// A filter over the log; every set field must match.
struct Query {
  std::int64_t after = 0;           // seq > after
  std::int64_t to_seq = 0;          // seq <= to_seq (0: no bound)
  size_t limit = 1000;              // at most this many events
  std::vector<std::string> types;   // any of these types (empty: all); "speech.*" matches a prefix
  std::optional<std::string> user;  // user_id equals
  std::optional<Micros> from;       // occurred_at >= from
  std::optional<Micros> to;         // occurred_at < to
  bool decrypt = true;  // decrypt personal fields (erased subjects read as {"$erased":true})
};

// The log trusts its callers: refusing derived types from outside is the API's job.
struct AppendResult {
  std::vector<std::int64_t> seqs;  // one per event, in order; a repeated id gives the original seq
};
using AppendCallback = std::function<void(Result<AppendResult>)>;

struct ReducerCheckpoint {
  std::string name;
  int version = 0;
  std::int64_t last_seq = 0;  // last event applied to `state`
  nlohmann::json state;
};

struct SubjectKey {
  std::string subject;
  Micros created_at = 0;
};

struct QuarantineEntry {
  std::int64_t id = 0;
  Micros received_at = 0;
  std::string source;
  std::string reason;
  std::string raw;  // the bytes as received
};

class EventLog {
 public:
  // Opens (creating if needed) the log: applies migrations, loads the chain head, starts the
  // writer. Fails with NotSupported for a database written by a newer binary, Corruption for a
  // file that is not an hri log.
  static Result<std::unique_ptr<EventLog>> open(const LogOptions& options,
                                                const Catalogue& catalogue = Catalogue::builtin());
  ~EventLog();  // close()
  EventLog(const EventLog&) = delete;
  EventLog& operator=(const EventLog&) = delete;

  // Validates every event against the catalogue, then blocks until the batch's transaction has
  // committed (or failed). Blocks while the queue is full (back-pressure). Empty ids are filled
  // with new time-ordered UUIDs.
  Result<AppendResult> append(std::vector<Event> batch);
  // Same, without blocking: `done` runs on the writer thread after commit (keep it short).
  // Returns Busy at once if the queue is full, InvalidArgument if validation fails (then `done`
  // is not called).
  Status append_async(std::vector<Event> batch, AppendCallback done);

  // Events matching `q`, in seq order.
  Result<std::vector<Event>> read(const Query& q) const;
  // One event by seq.
  Result<Event> get(std::int64_t seq) const;

  // Stored events after `after`, then live ones, in seq order, with no gap and no duplicate.
  struct SubscribeOptions {
    std::int64_t after = 0;
    std::vector<std::string> types;  // as Query::types
    std::optional<std::string> user;
    // What happens when the consumer falls `subscription_buffer` events behind live:
    // catch up from the file again (internal consumers), or fail with Busy (network clients).
    bool fail_when_behind = false;
  };
  std::unique_ptr<Subscription> subscribe(const SubscribeOptions& options);

  std::int64_t last_seq() const { return last_seq_.load(std::memory_order_acquire); }
  std::string head_hash() const;
  const LogOptions& options() const { return options_; }
  const Catalogue& catalogue() const { return catalogue_; }
  // Hex id of the signing key (first 16 hex digits of SHA-256 of the raw public key) and the
  // public key itself (raw 32 bytes, hex), or empty for a read-only log.
  std::string signing_key_id() const { return key_id_; }
  std::string public_key_hex() const { return public_key_hex_; }

  // Appends a signed log.checkpoint of the current head now (also done every
  // checkpoint_every events and at close).
  Result<std::int64_t> checkpoint();

  // Destroys the subject's personal-data key (secure_delete, WAL checkpointed). Events stay and
  // verify; their personal fields read as {"$erased": true} from then on.
  Status shred_key(const std::string& subject);
  bool has_key(const std::string& subject) const;
  // The personal-data keys whose subject starts with `prefix` ("" all), by subject: a person's
  // own key is their user id, scoped keys are "<user>/<scope>/<YYYY-MM-DD>" (catalogue.h).
  Result<std::vector<SubjectKey>> subjects(const std::string& prefix) const;
  // Deletes every quarantined entry whose bytes, reason or source contain one of `needles`
  // (erasure: the person's id and name), with secure_delete and the WAL checkpointed. Returns how
  // many went.
  Result<std::int64_t> scrub_quarantine(const std::vector<std::string>& needles);
  // Destroys the key that seals reducer checkpoints at rest: every saved checkpoint becomes
  // unreadable (a reducer without one rebuilds from the log) until the next save, which makes a
  // new key. Erasure calls it once the reducers have dropped the person, then saves afresh.
  Status rotate_checkpoint_key();

  // Stores bytes that failed to parse or validate, with the reason (STYLE "never drop data").
  Status quarantine(const std::string& source, const std::string& reason, const std::string& raw);
  Result<std::vector<QuarantineEntry>> read_quarantine(std::int64_t after, size_t limit) const;

  // Reducer checkpoints (outside the chain: they are derivable state).
  Status save_reducer_checkpoint(const ReducerCheckpoint& cp);
  Result<std::optional<ReducerCheckpoint>> load_reducer_checkpoint(const std::string& name) const;

  // Drains the queue, appends a final log.checkpoint (unless read-only or nothing changed),
  // stops the writer and closes every subscription. Idempotent. After close, appends fail with
  // Unavailable.
  void close();

  // SQLite page cache bounds (PRAGMA cache_size): the write connection's, and each read
  // connection's (at most 8 idle ones are kept, plus those in use at the moment).
  static constexpr std::uint64_t kWriterCacheKiB = 16000;
  static constexpr std::uint64_t kReaderCacheKiB = 4000;

  struct Stats {
    std::uint64_t transactions = 0;
    std::uint64_t events = 0;
    std::uint64_t queued = 0;
    std::uint64_t readers = 0;             // read connections open (idle and in use)
    std::uint64_t writer_cache_bytes = 0;  // the write connection's page cache, after its last
                                           // transaction (bound: kWriterCacheKiB)
    std::uint64_t cache_limit_bytes = 0;   // the page caches' bound over every open connection
  };
  Stats stats() const;

  class Impl;

 private:
  EventLog(const LogOptions& options, const Catalogue& catalogue);
  LogOptions options_;
  const Catalogue& catalogue_;
  std::atomic<std::int64_t> last_seq_{0};
  std::string key_id_;
  std::string public_key_hex_;
  std::shared_ptr<Impl> impl_;  // shared with subscriptions, which may outlive the log
  friend class Subscription;
};

// Delivers the events of one subscription in seq order. One consumer thread at a time calls
// next()/poll(); set_notify() and close() may be called from any thread.
class Subscription {
 public:
  ~Subscription();

  // Up to `max` events after the last one delivered; waits up to `timeout` when none is ready.
  // An empty vector means the timeout passed. Fails with Busy when the subscription fell behind
  // and fail_when_behind was set, Unavailable when it or the log was closed.
  Result<std::vector<EventPtr>> next(size_t max, std::chrono::milliseconds timeout);
  // next() without waiting.
  Result<std::vector<EventPtr>> poll(size_t max) { return next(max, std::chrono::milliseconds(0)); }

  // `fn` runs (on the writer thread, or the caller of close) whenever new events may be ready,
  // so an event loop can schedule a poll(). Keep it short and non-blocking.
  void set_notify(std::function<void()> fn);
  void close();

  std::int64_t last_delivered() const;
  // True while events are read from the file rather than from the live buffer.
  bool catching_up() const;

  struct State;

 private:
  friend class EventLog;
  explicit Subscription(std::shared_ptr<State> state) : state_(std::move(state)) {}
  std::shared_ptr<State> state_;
};

}  // namespace hri
