// bench_reduce: how fast a full log is read back and folded by a reducer (replay, restart
// without a checkpoint, rebuilding a projection).
//
// A log of N events is filled through EventLog::append (batches of 1000, default LogOptions, so
// it holds a signed log.checkpoint every 10000 events as a real log does) and reopened read-only.
// Each repetition then reads the whole log four ways:
//   sqlite scan         raw sqlite3: SELECT every column in seq order, touch each value (floor)
//   sqlite scan+parse   the same plus nlohmann::json::parse of each payload (decoding floor)
//   read+EventCounts    EventLog::read in pages of 4096 (as the reducer host pages), applying
//                       fusion's EventCounts to every event
//   run_until           ReducerHost::run_until over the same log, EventCounts registered,
//                       append_derived=false and resume=false
// Reads do not change the file, so the repetitions share one filled log (a fresh one per
// repetition would only repeat the fill); the file is in the OS page cache, as it is for a
// server that just wrote it.
#include <filesystem>
#include <memory>

#include "fusion/event_counts.h"
#include "storage/event_log.h"
#include "storage/reducer_host.h"
#include "tests/bench/raw_sqlite.h"
#include "tests/bench/storage_bench_util.h"

namespace hri::bench {
namespace {

constexpr char kUsage[] =
    "usage: bench_reduce [--quick] [--events N] [--reps N] [--payload B]\n"
    "  --quick       100000 events (a smoke run)\n"
    "  --events N    events in the log (default 1000000)\n"
    "  --reps N      repetitions of each read (default 5; the median is reported)\n"
    "  --payload B   payload JSON size in bytes (default 100)\n";

constexpr size_t kFillBatch = 1000;
constexpr size_t kPage = 4096;  // ReducerHost::run_until's page size

struct Method {
  std::string name;
  std::vector<double> eps;  // events/s, one per repetition
};

// Raw scan; returns the rows seen. With `parse`, decodes each payload as EventLog::read does.
std::int64_t sqlite_scan(const std::string& path, bool parse) {
  sqlite3* db = nullptr;
  sqlite_check(
      db, sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READONLY | SQLITE_OPEN_NOMUTEX, nullptr),
      "open");
  sqlite_check(db, sqlite3_exec(db, "PRAGMA cache_size=-4000", nullptr, nullptr, nullptr),
               "pragma");
  sqlite3_stmt* st = nullptr;
  sqlite_check(db,
               sqlite3_prepare_v2(db,
                                  "SELECT seq, id, mode, type, schema_version, source, session, "
                                  "user_id, occurred_at, recorded_at, caused_by, payload, hash "
                                  "FROM events WHERE seq > ? ORDER BY seq",
                                  -1, &st, nullptr),
               "prepare");
  sqlite3_bind_int64(st, 1, 0);
  std::int64_t rows = 0;
  std::uint64_t sink = 0;
  int rc;
  while ((rc = sqlite3_step(st)) == SQLITE_ROW) {
    ++rows;
    sink += static_cast<std::uint64_t>(sqlite3_column_int64(st, 0));
    for (int c = 1; c < 13; ++c) sink += static_cast<std::uint64_t>(sqlite3_column_bytes(st, c));
    if (parse) {
      const char* p = reinterpret_cast<const char*>(sqlite3_column_text(st, 11));
      nlohmann::json j = nlohmann::json::parse(p, p + sqlite3_column_bytes(st, 11));
      sink += j.size();
    }
  }
  sqlite_check(db, rc, "step");
  sqlite3_finalize(st);
  sqlite3_close_v2(db);
  if (sink == 0) std::printf("(empty)\n");  // keeps the touched values alive
  return rows;
}

// EventLog::read page by page, each event folded into EventCounts; returns events applied.
std::int64_t read_and_count(EventLog& log, std::int64_t last) {
  EventCounts counts;
  std::vector<Event> none;
  std::int64_t after = 0, applied = 0;
  while (after < last) {
    Query q;
    q.after = after;
    q.to_seq = last;
    q.limit = kPage;
    auto page = log.read(q);
    check(page.status(), "reading a page");
    if (page->empty()) break;
    for (const Event& e : *page) counts.apply(e, &none);
    applied += static_cast<std::int64_t>(page->size());
    after = page->back().seq;
  }
  const std::int64_t total = counts.snapshot().at("total").get<std::int64_t>();
  if (total != applied) check(Status::Corruption("EventCounts total disagrees"), "counting");
  return applied;
}

std::int64_t host_run_until(EventLog& log) {
  ReducerHostOptions o;
  o.append_derived = false;
  o.resume = false;
  o.emit_ticks = false;
  ReducerHost host(log, o);
  host.add(std::make_unique<EventCounts>());
  check(host.run_until(log.last_seq()), "ReducerHost::run_until");
  auto snap = host.snapshot("event_counts");
  check(snap.status(), "snapshot");
  return snap->at("state").at("total").get<std::int64_t>();
}

int run_main(int argc, char** argv) {
  Flags flags(argc, argv, {"quick", "events", "reps", "payload"}, kUsage);
  const size_t n =
      static_cast<size_t>(flags.get_int("events", flags.has("quick") ? 100000 : 1000000));
  const int reps = static_cast<int>(std::max<std::int64_t>(1, flags.get_int("reps", 5)));
  const size_t payload = static_cast<size_t>(flags.get_int("payload", 100));

  test::TempDir dir;
  const std::string path = dir.file("log.db");
  std::printf("bench_reduce: %zu events of %zu B payload in %s, %d repetitions per method.\n\n", n,
              payload, path.c_str(), reps);

  // Fill.
  std::int64_t last = 0;
  {
    LogOptions o;
    o.path = path;
    auto opened = EventLog::open(o, test::catalogue());
    check(opened.status(), "opening the log");
    auto log = std::move(opened.value());
    double build_s = 0, append_s = 0;
    for (size_t i = 0; i < n;) {
      const auto b0 = Clock::now();
      std::vector<Event> batch;
      batch.reserve(kFillBatch);
      for (size_t k = 0; k < kFillBatch && i < n; ++k, ++i)
        batch.push_back(bench_event(static_cast<std::int64_t>(i), payload));
      const auto b1 = Clock::now();
      check(log->append(std::move(batch)).status(), "filling the log");
      append_s += seconds_between(b1, Clock::now());
      build_s += seconds_between(b0, b1);
    }
    log->close();
    last = log->last_seq();
    std::printf(
        "fill: %zu events (+%lld log.checkpoint) appended in %.1f s (%.0f events/s; "
        "building the events took another %.1f s)\n",
        n, static_cast<long long>(last - static_cast<std::int64_t>(n)), append_s,
        static_cast<double>(n) / append_s, build_s);
    std::error_code ec;
    std::printf("file: %.1f MB\n\n",
                static_cast<double>(std::filesystem::file_size(path, ec)) / 1e6);
  }

  settle_disk();  // the fill's write-back would otherwise run under the reads
  LogOptions ro;
  ro.path = path;
  ro.read_only = true;
  auto opened = EventLog::open(ro, test::catalogue());
  check(opened.status(), "reopening the log read-only");
  auto log = std::move(opened.value());
  if (log->last_seq() != last) check(Status::Corruption("reopened log has another head"), "reopen");

  std::vector<Method> methods = {
      {"sqlite scan", {}}, {"sqlite scan+parse", {}}, {"read+EventCounts", {}}, {"run_until", {}}};
  for (int r = 0; r < reps; ++r) {
    for (size_t m = 0; m < methods.size(); ++m) {
      const auto t0 = Clock::now();
      std::int64_t seen = 0;
      switch (m) {
        case 0:
          seen = sqlite_scan(path, false);
          break;
        case 1:
          seen = sqlite_scan(path, true);
          break;
        case 2:
          seen = read_and_count(*log, last);
          break;
        case 3:
          seen = host_run_until(*log);
          break;
      }
      const double s = seconds_between(t0, Clock::now());
      if (seen != last) {
        std::fprintf(stderr, "error: %s saw %lld events, the log holds %lld\n",
                     methods[m].name.c_str(), static_cast<long long>(seen),
                     static_cast<long long>(last));
        return 1;
      }
      methods[m].eps.push_back(static_cast<double>(seen) / s);
    }
  }

  std::printf("%-20s %-36s %12s\n", "method", "events/s median [min..max]", "us/event");
  for (const auto& m : methods) {
    Spread s = spread(m.eps);
    std::printf("%-20s %-36s %12.3f\n", m.name.c_str(), fmt_spread(s, "%.0f").c_str(),
                1e6 / s.median);
  }
  const double read_eps = spread(methods[2].eps).median;
  const double host_eps = spread(methods[3].eps).median;
  std::printf(
      "\ngoals (>= 300000 events/s):\n  read+EventCounts %.0f: %s\n  run_until        %.0f: %s\n\n",
      read_eps, read_eps >= 300000 ? "met" : "MISSED", host_eps,
      host_eps >= 300000 ? "met" : "MISSED");
  const char* keys[] = {"sqlite_scan", "sqlite_scan_parse", "read_reduce", "run_until"};
  for (size_t m = 0; m < methods.size(); ++m)
    std::printf("bench_reduce: method=%s events=%lld eps=%.0f\n", keys[m],
                static_cast<long long>(last), spread(methods[m].eps).median);
  return 0;
}

}  // namespace
}  // namespace hri::bench

int main(int argc, char** argv) { return hri::bench::run_main(argc, argv); }
