// bench_latency: append → acknowledge latency under a steady offered load.
//
// Open loop: a pacing thread issues one single-event EventLog::append_async every 1/rate seconds
// on a fixed schedule, whether or not earlier appends have been acknowledged. Latency runs from
// the event's scheduled time (so a pacer that falls behind is charged, not hidden: no
// coordinated omission) to its callback on the writer thread, which runs only after the
// transaction holding the event has committed with synchronous=FULL.
//
// For context each repetition also times single-row commits of raw SQLite (same table and
// pragmas, closed loop, one after another): the fsync floor under any acknowledgement. On a
// disk shared with other work that floor moves, so it is measured next to every log run.
//
// Each repetition uses a fresh log (default LogOptions: checkpoint_every=10000, so a signed
// checkpoint falls inside a 10 s run) in a fresh temp folder.
#include <atomic>
#include <cmath>
#include <memory>
#include <thread>

#include "storage/event_log.h"
#include "tests/bench/raw_sqlite.h"
#include "tests/bench/storage_bench_util.h"

namespace hri::bench {
namespace {

constexpr char kUsage[] =
    "usage: bench_latency [--quick] [--seconds S] [--rate R] [--reps N] [--payload B]\n"
    "                     [--checkpoint-every N]\n"
    "  --quick               2 s per repetition (a smoke run)\n"
    "  --seconds S           length of each repetition (default 10)\n"
    "  --rate R              offered load, events/s (default 1000)\n"
    "  --reps N              repetitions (default 5; the median of each percentile is reported)\n"
    "  --payload B           payload JSON size in bytes (default 100)\n"
    "  --checkpoint-every N  LogOptions.checkpoint_every (default 10000, the library default)\n";

constexpr size_t kRawCommits = 1000;       // raw single-row commits timed per repetition
constexpr double kRawBudgetSeconds = 2.0;  // ... or fewer, when fsync is slow

struct Percentiles {
  double p50 = 0, p90 = 0, p99 = 0, p999 = 0, max = 0;  // ms
};

Percentiles percentiles(std::vector<double> ms) {
  std::sort(ms.begin(), ms.end());
  return {quantile(ms, 0.50), quantile(ms, 0.90), quantile(ms, 0.99), quantile(ms, 0.999),
          ms.empty() ? 0 : ms.back()};
}

struct Run {
  std::vector<double> latency_ms;  // scheduled time → callback, acknowledged events only
  double max_issue_lag_ms = 0;     // worst lateness of the pacer against its schedule
  size_t rejected = 0;             // append_async answered Busy or failed
  size_t failed = 0;               // callback reported an error
  double achieved_rate = 0;        // acknowledged events / elapsed seconds
  std::uint64_t transactions = 0;
};

// Durations of `commits` raw single-row transactions (ms), or fewer if `budget_s` runs out.
std::vector<double> raw_commit_ms(size_t commits, size_t payload, double budget_s) {
  test::TempDir dir;
  RawEventTable table(dir.file("raw.db"));
  const std::string text = payload_of_size(0, payload).dump();
  const std::string hash = fake_hash(0);
  std::vector<double> out;
  settle_disk();
  const auto start = Clock::now();
  for (size_t i = 0; i < commits && seconds_between(start, Clock::now()) < budget_s; ++i) {
    const auto t0 = Clock::now();
    table.begin();
    table.insert(static_cast<std::int64_t>(i), text, hash);
    table.commit();
    out.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
  }
  return out;
}

Run run_once(double seconds, double rate, size_t payload, std::int64_t checkpoint_every) {
  test::TempDir dir;
  LogOptions o;
  o.path = dir.file("log.db");
  o.checkpoint_every = checkpoint_every;
  auto opened = EventLog::open(o, test::catalogue());
  check(opened.status(), "opening the log");
  std::unique_ptr<EventLog> log = std::move(opened.value());

  const size_t n = static_cast<size_t>(seconds * rate);
  std::vector<Event> events;
  events.reserve(n);
  for (size_t i = 0; i < n; ++i)
    events.push_back(bench_event(static_cast<std::int64_t>(i), payload));
  // Written by the writer thread's callbacks, read after `acked` says they are all done.
  std::vector<double> latency(n, std::nan(""));
  std::atomic<size_t> acked{0};
  std::atomic<size_t> failed{0};

  Run run;
  const auto before = log->stats();
  settle_disk();
  const auto start = Clock::now() + std::chrono::milliseconds(20);
  size_t issued = 0;
  std::thread pacer([&] {
    for (size_t i = 0; i < n; ++i) {
      const auto scheduled =
          start + std::chrono::duration_cast<Clock::duration>(
                      std::chrono::duration<double>(static_cast<double>(i) / rate));
      std::this_thread::sleep_until(scheduled);
      const double lag =
          std::chrono::duration<double, std::milli>(Clock::now() - scheduled).count();
      run.max_issue_lag_ms = std::max(run.max_issue_lag_ms, lag);
      std::vector<Event> one;
      one.push_back(std::move(events[i]));
      Status s = log->append_async(std::move(one), [&, i, scheduled](Result<AppendResult> r) {
        if (r.ok()) {
          latency[i] = std::chrono::duration<double, std::milli>(Clock::now() - scheduled).count();
        } else {
          failed.fetch_add(1, std::memory_order_relaxed);
        }
        acked.fetch_add(1, std::memory_order_release);
      });
      if (s.ok())
        ++issued;
      else
        ++run.rejected;
    }
  });
  pacer.join();
  while (acked.load(std::memory_order_acquire) < issued)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  const double elapsed = seconds_between(start, Clock::now());
  run.transactions = log->stats().transactions - before.transactions;
  log->close();

  for (double l : latency)
    if (!std::isnan(l)) run.latency_ms.push_back(l);
  run.failed = failed.load();
  run.achieved_rate = static_cast<double>(run.latency_ms.size()) / elapsed;
  return run;
}

int run_main(int argc, char** argv) {
  Flags flags(argc, argv, {"quick", "seconds", "rate", "reps", "payload", "checkpoint-every"},
              kUsage);
  const double seconds = flags.get_double("seconds", flags.has("quick") ? 2 : 10);
  const double rate = flags.get_double("rate", 1000);
  const int reps = static_cast<int>(std::max<std::int64_t>(1, flags.get_int("reps", 5)));
  const size_t payload = static_cast<size_t>(flags.get_int("payload", 100));
  const std::int64_t checkpoint_every = flags.get_int("checkpoint-every", 10000);

  std::printf(
      "bench_latency: open-loop single-event append_async at %.0f events/s for %.1f s,\n"
      "%d repetitions, payload %zu B, checkpoint_every=%lld, fresh log in %s each time.\n"
      "Latency = scheduled issue time -> acknowledgement callback (after durable commit).\n\n",
      rate, seconds, reps, payload, static_cast<long long>(checkpoint_every),
      std::getenv("TMPDIR") ? std::getenv("TMPDIR") : "/tmp");
  std::printf("%-4s %8s %8s %8s %8s %8s %8s %7s %8s %10s %8s | %-9s %8s %8s\n", "rep", "acked",
              "p50 ms", "p90 ms", "p99 ms", "p99.9 ms", "max ms", "ev/tx", "rate/s", "pacer lag",
              "rejected", "raw: tx", "p50 ms", "p99 ms");

  std::vector<double> p50, p90, p99, p999, pmax;
  std::vector<double> pooled, raw_p50, raw_p99;
  for (int r = 0; r < reps; ++r) {
    std::vector<double> raw = raw_commit_ms(kRawCommits, payload, kRawBudgetSeconds);
    std::sort(raw.begin(), raw.end());
    raw_p50.push_back(quantile(raw, 0.5));
    raw_p99.push_back(quantile(raw, 0.99));
    Run run = run_once(seconds, rate, payload, checkpoint_every);
    Percentiles p = percentiles(run.latency_ms);
    p50.push_back(p.p50);
    p90.push_back(p.p90);
    p99.push_back(p.p99);
    p999.push_back(p.p999);
    pmax.push_back(p.max);
    pooled.insert(pooled.end(), run.latency_ms.begin(), run.latency_ms.end());
    std::printf(
        "%-4d %8zu %8.3f %8.3f %8.3f %8.3f %8.3f %7.2f %8.0f %7.3f ms %8zu | %-9zu %8.3f %8.3f\n",
        r + 1, run.latency_ms.size(), p.p50, p.p90, p.p99, p.p999, p.max,
        run.transactions
            ? static_cast<double>(run.latency_ms.size()) / static_cast<double>(run.transactions)
            : 0.0,
        run.achieved_rate, run.max_issue_lag_ms, run.rejected + run.failed, raw.size(),
        raw_p50.back(), raw_p99.back());
    std::fflush(stdout);
  }
  Percentiles all = percentiles(pooled);
  std::printf("\n%-22s %-28s %s\n", "percentile", "median [min..max] over reps", "pooled");
  const std::pair<const char*, std::pair<const std::vector<double>*, double>> rows[] = {
      {"p50 ms", {&p50, all.p50}},
      {"p90 ms", {&p90, all.p90}},
      {"p99 ms", {&p99, all.p99}},
      {"p99.9 ms", {&p999, all.p999}},
      {"max ms", {&pmax, all.max}}};
  for (const auto& [name, v] : rows)
    std::printf("%-22s %-28s %.3f\n", name, fmt_spread(spread(*v.first), "%.3f").c_str(), v.second);
  std::printf("%-22s %-28s\n", "raw commit p50 ms", fmt_spread(spread(raw_p50), "%.3f").c_str());
  std::printf("%-22s %-28s\n", "raw commit p99 ms", fmt_spread(spread(raw_p99), "%.3f").c_str());
  const double p99_median = spread(p99).median;
  std::printf("\ngoal: p99 %.3f ms <= 5 ms: %s\n\n", p99_median,
              p99_median <= 5.0 ? "met" : "MISSED");
  std::printf(
      "bench_latency: rate=%.0f seconds=%.1f payload=%zu p50_ms=%.3f p90_ms=%.3f p99_ms=%.3f "
      "p999_ms=%.3f max_ms=%.3f raw_commit_p50_ms=%.3f raw_commit_p99_ms=%.3f\n",
      rate, seconds, payload, spread(p50).median, spread(p90).median, p99_median,
      spread(p999).median, spread(pmax).median, spread(raw_p50).median, spread(raw_p99).median);
  return 0;
}

}  // namespace
}  // namespace hri::bench

int main(int argc, char** argv) { return hri::bench::run_main(argc, argv); }
