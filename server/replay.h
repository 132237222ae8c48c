// Replay of a recorded log (issue 7 "Provenance and replay"; server/README.md "Replay"): re-derive
// every decision from the recorded inputs with the reducers `hri serve` runs and compare each one
// byte for byte with what was recorded.
//
// The log (a SQLite log or a file written by `hri export`, which is a SQLite log of a seq range)
// is first copied into a scratch folder with SQLite's VACUUM INTO, a consistent snapshot even of
// a log a running server is writing; the original is only read. The reducers then run from the
// first event of the copy with ReducerHostOptions{append_derived=false, emit_ticks=false,
// resume=false}: they see the recorded log exactly as the live ones did (inputs, clock.ticks and
// the recorded derived events, in seq order). Every re-derived event is matched by its
// deterministic id with the recorded event of that id and compared on type, schema_version,
// source, mode, session, occurred_at, caused_by, user_id and the canonical JSON of the decrypted
// payload (sealed personal fields carry random nonces, so plaintext is compared).
//
// Decisions are the recorded derived events (source "reducer:…") with seq in [from, to]; a
// re-derived event with no recorded counterpart anywhere in the log counts when the event that
// caused it has its seq in [from, to]. A recorded decision whose personal fields read as erased,
// or that was caused (directly or through other derived events) by an event whose personal fields
// read as erased, counts as erased, never as a difference (DESIGN "Personal data").
//
// Thread: replay_log() runs on the caller's thread and may be called from several threads at once
// (each call has its own scratch copy); `progress` is called on that thread.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "api/replay.h"
#include "server/config.h"
#include "storage/chain.h"
#include "storage/events/catalogue.h"
#include "storage/events/event.h"
#include "storage/events/reducer.h"
#include "storage/events/status.h"

namespace hri {

// Builds the reducers to replay with (make_reducers by default; tests inject their own).
using ReducerFactory = std::function<std::vector<std::unique_ptr<Reducer>>(const Config&)>;

struct ReplayOptions {
  std::int64_t from_seq = 0;  // first seq whose decisions count (0: the first event of the file)
  std::int64_t to_seq = 0;    // last seq whose decisions count (0: the last event of the file)
  Config cfg;                 // the configuration the reducers are built from
  ReducerFactory reducers;    // unset: make_reducers
  const Catalogue* catalogue = nullptr;  // event types (unset: Catalogue::builtin())
  std::string scratch_dir;  // where the scratch copy goes (unset: $TMPDIR or /tmp); removed after
  bool verify = false;      // also run verify_log over the copy (ReplayReport::verify)
  size_t max_differences = 1000;              // differences kept in the report (all are counted)
  const std::atomic<bool>* cancel = nullptr;  // set: the replay stops soon with Unavailable
};

struct ReplayProgress {
  std::int64_t applied = 0;  // events applied to the reducers so far
  std::int64_t total = 0;    // events the replay applies (the file's events up to to_seq)
  std::int64_t seq = 0;      // seq of the last event applied
};

// One decision that was not re-derived as recorded.
struct ReplayDifference {
  enum class Kind { kDiffer, kMissing, kExtra };
  Kind kind = Kind::kDiffer;
  std::int64_t seq = 0;  // the recorded event's seq (kExtra: the seq of the event that caused it)
  std::string type;
  std::string id;
  std::vector<std::string> fields;  // envelope fields that differ ("payload", "caused_by", …)
  std::optional<Event> recorded;    // absent for kExtra
  std::optional<Event> replayed;    // absent for kMissing
};
std::string_view to_string(ReplayDifference::Kind k);  // "differ" | "missing" | "extra"

struct ReplayReport {
  std::string path;  // what was replayed
  std::string kind;  // "log" or "export" (an `hri export` file: its range is `exported_range`)
  std::string exported_range;  // "FROM..TO" of an export, else empty
  std::int64_t first_seq = 0;  // first event of the file
  std::int64_t last_seq = 0;   // last event of the file
  std::int64_t from_seq = 0;   // the range whose decisions were compared
  std::int64_t to_seq = 0;
  std::int64_t events = 0;            // events applied
  std::int64_t decisions = 0;         // recorded decisions in range, plus extras
  std::int64_t same = 0;              // re-derived byte for byte
  std::int64_t differ = 0;            // re-derived with another content
  std::int64_t missing = 0;           // recorded, not re-derived
  std::int64_t extra = 0;             // re-derived, not recorded
  std::int64_t erased = 0;            // recorded with erased personal data or an erased cause
  std::vector<std::string> reducers;  // names, in the order they ran
  std::vector<ReplayDifference> differences;  // at most max_differences, in seq order
  std::optional<VerifyReport> verify;         // when ReplayOptions::verify
  double seconds = 0;                         // wall time of the whole replay

  std::int64_t mismatches() const { return differ + missing + extra; }  // the "M differ"
};

// Replays the log or export file at `path`. Fails (Status) when the file is missing or not an hri
// log (naming it), when the range is outside the file's events, or when the scratch copy cannot
// be written; a replay that finds differences is a success with a report that says so.
Result<ReplayReport> replay_log(const std::string& path, const ReplayOptions& options,
                                const std::function<void(const ReplayProgress&)>& progress = {});

// JSON forms for the CLI's --json and the API. An event keeps its envelope (payload decrypted).
nlohmann::json to_json(const ReplayDifference& d);
nlohmann::json to_json(const ReplayReport& r);
nlohmann::json to_json(const VerifyReport& v);

// "field: recorded → replayed" lines of what differs, each side cut to `width` characters.
std::vector<std::string> describe_difference(const ReplayDifference& d, size_t width = 60);

class EventLog;
class ReducerHost;

// The replay API's jobs (api/replay.h): one worker thread runs them one at a time, in order; at
// most `max_queued` wait behind the running one (more: Busy). A live-log job waits (up to 5 s)
// for the live reducers to catch up with the log, so decisions still being derived are not
// reported as extra, then replays a snapshot copy of the log file. An upload is written to a
// scratch file first. The last `keep` finished jobs are kept in memory.
//
// Thread: every method from any thread. `log` and `host` must outlive it; call stop() (or
// destroy it) before they stop.
class ReplayJobs final : public ReplayService {
 public:
  ReplayJobs(Config cfg, const Catalogue& catalogue, EventLog& log, ReducerHost* host,
             size_t max_queued = 4, size_t keep = 20);
  ~ReplayJobs() override;  // stop()

  Result<nlohmann::json> start(ReplayJobRequest request) override;
  Result<nlohmann::json> job(const std::string& id) const override;
  nlohmann::json jobs() const override;
  Result<std::shared_ptr<ReplayFeed>> watch(const std::string& id) override;

  // Cancels the running job, fails the queued ones, joins the worker. Idempotent.
  void stop();

  struct Job;

 private:
  void loop();
  void run(Job& job);
  void wait_for_live_reducers();
  nlohmann::json job_json(const Job& j, bool with_result) const;  // under mu_
  void broadcast(Job& j, const std::string& message);             // under mu_

  const Config cfg_;
  const Catalogue& catalogue_;
  EventLog& log_;
  ReducerHost* host_;
  const size_t max_queued_, keep_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::map<std::string, std::unique_ptr<Job>> jobs_;  // GUARDED_BY(mu_)
  std::deque<std::string> queue_;                     // GUARDED_BY(mu_) ids waiting
  std::deque<std::string> finished_;                  // GUARDED_BY(mu_) ids, oldest first
  bool stopping_ = false;                             // GUARDED_BY(mu_)
  std::atomic<bool> cancel_{false};
  std::thread worker_;
};

}  // namespace hri
