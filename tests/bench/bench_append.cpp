// bench_append: durable appends through EventLog::append against raw SQLite doing the same
// inserts (same table, indexes and triggers from the real migrations, same pragmas, same
// transaction sizes, same id/hash/payload shapes), measured in the same run.
//
// Rows, per payload size (~100 B and ~1 KB of payload JSON):
//   raw sqlite     one BEGIN IMMEDIATE … COMMIT per `batch` plain INSERTs, on the caller thread
//   log cp=0       one EventLog::append(batch) at a time from one thread; checkpoint_every=0, so
//                  no signed log.checkpoint is written during the run (baseline-comparable)
//   log cp=10000   the same with the default checkpoint_every=10000
//   log threads=T  T caller threads each appending single events (batch 1) at once, showing what
//                  group commit makes of many small synchronous appends
// Each repetition uses a fresh database in a fresh temp folder; open, migrations and close are
// outside the timed region, and so is building the events (producer work).
#include <atomic>
#include <latch>
#include <memory>
#include <thread>

#include "storage/event_log.h"
#include "tests/bench/raw_sqlite.h"
#include "tests/bench/storage_bench_util.h"

namespace hri::bench {
namespace {

constexpr char kUsage[] =
    "usage: bench_append [--quick] [--events N] [--reps N] [--batches L] [--payloads L]\n"
    "                    [--threads L]\n"
    "  --quick       a tenth of the events and the ~100 B payload only (a smoke run)\n"
    "  --events N    events per repetition at every batch size (default: 2000, 10000, 20000,\n"
    "                50000 for batch 1, 10, 100, 1000; 2000 for the threaded rows)\n"
    "  --reps N      repetitions per point (default 5; the median is reported)\n"
    "  --budget S    stop a repetition's timed loop after S seconds (default 0.8), so that a\n"
    "                slow disk cannot stretch the run; figures use the events appended\n"
    "  --batches L   events per append, comma-separated (default 1,10,100,1000)\n"
    "  --payloads L  payload JSON sizes in bytes (default 100,1000)\n"
    "  --threads L   caller-thread counts for the group-commit rows (default 4,16; 0: none)\n";

constexpr std::int64_t kDefaultCheckpointEvery = 10000;

// Each timed region stops early after this many seconds (--budget), keeping the program bounded
// when fsync is slow; per-event figures then come from the events it did append.
double g_budget_s = 0.8;

struct Run {
  double seconds = 0;        // wall time of the timed region
  std::uint64_t events = 0;  // events appended in it
  std::uint64_t transactions = 0;
};

// One point of the table: every repetition's run.
struct Point {
  std::string label;
  size_t payload = 0;
  size_t batch = 0;
  int threads = 1;
  std::int64_t checkpoint_every = -1;  // -1: raw SQLite
  std::vector<Run> runs;

  std::vector<double> us_per_event() const {
    std::vector<double> v;
    for (const auto& r : runs) v.push_back(r.seconds * 1e6 / static_cast<double>(r.events));
    return v;
  }
  double median_us() const { return spread(us_per_event()).median; }
  double median_eps() const { return 1e6 / median_us(); }
};

// Raw SQLite: the same rows the log writes, without validation, JSON, hashing or the writer
// thread. Payload text is serialised before the clock starts; ids are generated in the loop, as
// the log generates them on its writer thread.
Run run_raw(size_t payload, size_t batch, size_t events) {
  test::TempDir dir;
  RawEventTable table(dir.file("raw.db"));
  std::vector<std::string> payloads;
  std::vector<std::string> hashes;
  payloads.reserve(events);
  hashes.reserve(events);
  for (size_t i = 0; i < events; ++i) {
    payloads.push_back(payload_of_size(static_cast<std::int64_t>(i), payload).dump());
    hashes.push_back(fake_hash(i));
  }
  Run run;
  settle_disk();
  const auto t0 = Clock::now();
  size_t i = 0;
  while (i < events && seconds_between(t0, Clock::now()) < g_budget_s) {
    table.begin();
    for (size_t k = 0; k < batch && i < events; ++k, ++i)
      table.insert(static_cast<std::int64_t>(i), payloads[i], hashes[i]);
    table.commit();
    ++run.transactions;
  }
  run.seconds = seconds_between(t0, Clock::now());
  run.events = i;
  return run;
}

std::unique_ptr<EventLog> open_log(const test::TempDir& dir, std::int64_t checkpoint_every) {
  LogOptions o;
  o.path = dir.file("log.db");
  o.checkpoint_every = checkpoint_every;
  auto log = EventLog::open(o, test::catalogue());
  check(log.status(), "opening the log");
  return std::move(log.value());
}

// One thread, one EventLog::append(batch) after another.
Run run_log(size_t payload, size_t batch, size_t events, std::int64_t checkpoint_every) {
  test::TempDir dir;
  auto log = open_log(dir, checkpoint_every);
  std::vector<std::vector<Event>> batches;
  for (size_t i = 0; i < events;) {
    std::vector<Event> b;
    for (size_t k = 0; k < batch && i < events; ++k, ++i)
      b.push_back(bench_event(static_cast<std::int64_t>(i), payload));
    batches.push_back(std::move(b));
  }
  const auto before = log->stats();
  Run run;
  settle_disk();
  const auto t0 = Clock::now();
  for (auto& b : batches) {
    if (seconds_between(t0, Clock::now()) >= g_budget_s) break;
    const size_t n = b.size();
    auto r = log->append(std::move(b));
    check(r.status(), "append");
    if (r->seqs.size() != n) check(Status::Corruption("append returned too few seqs"), "append");
    run.events += n;
  }
  run.seconds = seconds_between(t0, Clock::now());
  run.transactions = log->stats().transactions - before.transactions;
  log->close();
  return run;
}

// `threads` callers, each appending its share of single events synchronously, all at once.
Run run_log_threads(size_t payload, int threads, size_t events, std::int64_t checkpoint_every) {
  test::TempDir dir;
  auto log = open_log(dir, checkpoint_every);
  std::vector<std::vector<Event>> per_thread(threads);
  for (size_t i = 0; i < events; ++i)
    per_thread[i % threads].push_back(bench_event(static_cast<std::int64_t>(i), payload));
  const auto before = log->stats();
  settle_disk();
  std::latch ready(threads + 1);
  std::atomic<bool> go{false};
  std::atomic<std::uint64_t> appended{0};
  Clock::time_point t0;  // written before `go`, read after it
  std::vector<std::thread> callers;
  for (int t = 0; t < threads; ++t) {
    callers.emplace_back([&, t] {
      ready.count_down();
      while (!go.load(std::memory_order_acquire)) std::this_thread::yield();
      for (auto& e : per_thread[t]) {
        if (seconds_between(t0, Clock::now()) >= g_budget_s) break;
        auto r = log->append({std::move(e)});
        check(r.status(), "append");
        appended.fetch_add(1, std::memory_order_relaxed);
      }
    });
  }
  ready.arrive_and_wait();
  Run run;
  t0 = Clock::now();
  go.store(true, std::memory_order_release);
  for (auto& c : callers) c.join();
  run.seconds = seconds_between(t0, Clock::now());
  run.events = appended.load();
  run.transactions = log->stats().transactions - before.transactions;
  log->close();
  return run;
}

void print_header() {
  std::printf("%-7s %-5s %-7s %-14s %7s %6s  %-30s %10s  %-22s\n", "payload", "batch", "threads",
              "variant", "events", "ev/tx", "us/event median [min..max]", "events/s",
              "log/raw median [min..max]");
}

void print_row(const Point& p, const Point* raw) {
  std::vector<double> us = p.us_per_event();
  std::uint64_t ev = 0, tx = 0;
  for (const auto& r : p.runs) {
    ev += r.events;
    tx += r.transactions;
  }
  std::vector<double> counts;
  for (const auto& r : p.runs) counts.push_back(static_cast<double>(r.events));
  const double median_events = spread(counts).median;
  std::string ratio = "-";
  if (raw && raw != &p) {
    std::vector<double> paired;
    std::vector<double> raw_us = raw->us_per_event();
    for (size_t i = 0; i < us.size() && i < raw_us.size(); ++i) paired.push_back(us[i] / raw_us[i]);
    Spread s = spread(paired);
    s.median = p.median_us() / raw->median_us();
    ratio = fmt_spread(s, "%.2f");
  }
  std::printf("%-7zu %-5zu %-7d %-14s %7llu %6.1f  %-30s %10.0f  %-22s\n", p.payload, p.batch,
              p.threads, p.label.c_str(), static_cast<unsigned long long>(median_events),
              tx ? static_cast<double>(ev) / static_cast<double>(tx) : 0.0,
              fmt_spread(spread(us), "%.2f").c_str(), p.median_eps(), ratio.c_str());
  std::fflush(stdout);
}

void print_summary(const Point& p, const Point& raw) {
  std::printf(
      "bench_append: payload=%zu batch=%zu threads=%d checkpoint_every=%lld log_eps=%.0f "
      "raw_eps=%.0f ratio=%.2f\n",
      p.payload, p.batch, p.threads, static_cast<long long>(p.checkpoint_every), p.median_eps(),
      raw.median_eps(), p.median_us() / raw.median_us());
}

int run_main(int argc, char** argv) {
  Flags flags(argc, argv, {"quick", "events", "reps", "budget", "batches", "payloads", "threads"},
              kUsage);
  const bool quick = flags.has("quick");
  const int reps = static_cast<int>(std::max<std::int64_t>(1, flags.get_int("reps", 5)));
  const std::int64_t fixed_events = flags.get_int("events", 0);
  g_budget_s = flags.get_double("budget", g_budget_s);
  std::vector<size_t> batches, payloads;
  std::vector<int> thread_counts;
  for (auto b : flags.get_list("batches", {1, 10, 100, 1000}))
    if (b > 0) batches.push_back(static_cast<size_t>(b));
  for (auto p : flags.get_list("payloads", quick ? std::vector<std::int64_t>{100}
                                                 : std::vector<std::int64_t>{100, 1000}))
    payloads.push_back(static_cast<size_t>(p));
  for (auto t : flags.get_list("threads", {4, 16}))
    if (t > 0) thread_counts.push_back(static_cast<int>(t));
  auto events_for = [&](size_t batch) -> size_t {
    if (fixed_events > 0) {
      size_t n = static_cast<size_t>(fixed_events);
      return std::max(batch, (n + batch - 1) / batch * batch);
    }
    size_t n = batch == 1 ? 2000 : batch == 10 ? 10000 : batch == 100 ? 20000 : 50000;
    return quick ? std::max(batch, n / 10) : n;
  };
  const size_t thread_events =
      fixed_events > 0 ? static_cast<size_t>(fixed_events) : (quick ? 500 : 2000);

  std::printf(
      "bench_append: durable appends (WAL, synchronous=FULL), %d repetitions per point, a\n"
      "fresh database in %s each time. us/event is wall time of the timed loop / events;\n"
      "log/raw is the ratio of medians, [min..max] over repetition pairs run back to back.\n"
      "cp=0: LogOptions.checkpoint_every=0 (no signed checkpoint during the run, the\n"
      "baseline-comparable row); cp=10000 is the default. threads=T rows: T callers appending\n"
      "single events at once; their raw row is one row per transaction (a raw connection cannot\n"
      "group-commit across callers). events: median appended per repetition, whose timed loop\n"
      "stops after %.2f s (--budget). SQLite %s.\n\n",
      reps, std::getenv("TMPDIR") ? std::getenv("TMPDIR") : "/tmp", g_budget_s,
      sqlite3_libversion());
  print_header();

  struct Summary {
    Point log;
    Point raw;
  };
  std::vector<Summary> summaries;
  for (size_t payload : payloads) {
    for (size_t batch : batches) {
      const size_t events = events_for(batch);
      Point raw{"raw sqlite", payload, batch, 1, -1, {}};
      Point log0{"log cp=0", payload, batch, 1, 0, {}};
      Point logd{"log cp=10000", payload, batch, 1, kDefaultCheckpointEvery, {}};
      // Interleaved, so that a slow spell of the machine hits every variant alike.
      for (int r = 0; r < reps; ++r) {
        raw.runs.push_back(run_raw(payload, batch, events));
        log0.runs.push_back(run_log(payload, batch, events, 0));
        logd.runs.push_back(run_log(payload, batch, events, kDefaultCheckpointEvery));
      }
      print_row(raw, nullptr);
      print_row(log0, &raw);
      print_row(logd, &raw);
      summaries.push_back({log0, raw});
      summaries.push_back({logd, raw});
    }
    for (int threads : thread_counts) {
      Point raw{"raw sqlite", payload, 1, 1, -1, {}};
      Point logt{"log cp=0", payload, 1, threads, 0, {}};
      for (int r = 0; r < reps; ++r) {
        raw.runs.push_back(run_raw(payload, 1, thread_events));
        logt.runs.push_back(run_log_threads(payload, threads, thread_events, 0));
      }
      print_row(logt, &raw);
      summaries.push_back({logt, raw});
    }
    std::printf("\n");
  }

  std::printf("goals (log cp=0 vs raw, one caller thread):\n");
  for (const auto& s : summaries) {
    if (s.log.threads != 1 || s.log.checkpoint_every != 0) continue;
    const double ratio = s.log.median_us() / s.raw.median_us();
    std::printf("  payload=%-4zu batch=%-4zu ratio %.2f <= 1.50: %s\n", s.log.payload, s.log.batch,
                ratio, ratio <= 1.5 ? "met" : "MISSED");
    if (s.log.batch == 100)
      std::printf("  payload=%-4zu batch=%-4zu %.0f events/s >= 100000: %s\n", s.log.payload,
                  s.log.batch, s.log.median_eps(), s.log.median_eps() >= 100000 ? "met" : "MISSED");
  }
  std::printf("\n");
  for (const auto& s : summaries) print_summary(s.log, s.raw);
  return 0;
}

}  // namespace
}  // namespace hri::bench

int main(int argc, char** argv) { return hri::bench::run_main(argc, argv); }
