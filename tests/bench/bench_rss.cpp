// Memory of `hri serve` over a large log (goal: RSS <= 100 MB with 10M events). Fills a log with
// N events through EventLog::append, starts the real server on it, lets the reducer host replay
// the whole log into its projection, pages through GET /events, catches a WebSocket stream up
// over the last 50k events, then reads VmRSS and VmHWM (peak) from /proc.
//
//   build/tests/bench/bench_rss [--events N] [--keep DIR]
#include <chrono>
#include <cstring>
#include <fstream>
#include <thread>

#include "tests/bench/bench_util.h"
#include "tests/integration/hri_process.h"
#include "tests/support/api_client.h"

using namespace hri;
using Clock = std::chrono::steady_clock;

namespace {

long status_kb(pid_t pid, const char* key) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind(key, 0) == 0) return std::atol(line.c_str() + std::strlen(key));
  return -1;
}

}  // namespace

int main(int argc, char** argv) {
  std::int64_t events = 10'000'000;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--events") && i + 1 < argc)
      events = std::atoll(argv[++i]);
    else if (!std::strcmp(argv[i], "--quick"))
      events = 500'000;
    else {
      std::fprintf(stderr, "usage: bench_rss [--events N] [--quick]\n");
      return 2;
    }
  }
  test::TempDir dir;
  const std::string db = dir.file("big.db");
  auto t0 = Clock::now();
  {
    LogOptions o;
    o.path = db;
    auto log = EventLog::open(o, test::catalogue());
    if (!log.ok()) {
      std::fprintf(stderr, "%s\n", log.status().to_string().c_str());
      return 1;
    }
    const std::int64_t kBatch = 1000;
    for (std::int64_t n = 0; n < events; n += kBatch) {
      std::vector<Event> b;
      b.reserve(kBatch);
      for (std::int64_t k = n; k < n + kBatch && k < events; ++k) {
        Event e = test::sample(k, 1'700'000'000'000'000 + k * 1000);
        e.payload["text"] = "utterance " + std::to_string(k % 977);
        b.push_back(std::move(e));
      }
      if (!(*log)->append(std::move(b)).ok()) return 1;
      if ((n / kBatch) % 1000 == 0)
        std::fprintf(stderr, "fill: %lld / %lld events\n", static_cast<long long>(n),
                     static_cast<long long>(events));
    }
  }
  double fill_s = std::chrono::duration<double>(Clock::now() - t0).count();
  std::printf("filled %lld events in %.1f s (%.0f ev/s), file %.0f MB\n",
              static_cast<long long>(events), fill_s, static_cast<double>(events) / fill_s,
              static_cast<double>(std::filesystem::file_size(db)) / 1e6);

  test::HriServer server({"--db", db, "--schema-dir", test::schema_dir()});
  const auto port = server.port();
  long rss_start = status_kb(server.pid(), "VmRSS:");
  // The reducer host replays the whole log into event_counts (no checkpoint yet).
  auto r0 = Clock::now();
  std::int64_t target = events;
  for (;;) {
    auto r = test::http_request("127.0.0.1", port, "GET", "/api/v1/projections/event_counts");
    auto j = nlohmann::json::parse(r.body);
    if (j.value("applied_seq", 0) >= target) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  double replay_s = std::chrono::duration<double>(Clock::now() - r0).count();
  long rss_replayed = status_kb(server.pid(), "VmRSS:");
  // Page through the first 200k events, and some deep pages.
  for (std::int64_t after = 0; after < 200'000; after += 10'000)
    test::http_request("127.0.0.1", port, "GET",
                       "/api/v1/events?limit=10000&after=" + std::to_string(after));
  for (std::int64_t after = events / 2; after < events / 2 + 100'000; after += 10'000)
    test::http_request(
        "127.0.0.1", port, "GET",
        "/api/v1/events?limit=10000&type=test.sample&after=" + std::to_string(after));
  {
    test::WsClient ws(
        "127.0.0.1", port,
        "/api/v1/stream?after=" + std::to_string(std::max<std::int64_t>(0, events - 50'000)));
    for (int i = 0; i < 50'000; ++i)
      if (!ws.read(std::chrono::seconds(10))) break;
  }
  long rss_end = status_kb(server.pid(), "VmRSS:");
  long hwm = status_kb(server.pid(), "VmHWM:");
  server.stop_with(SIGTERM);
  std::printf(
      "hri serve RSS: start %.1f MB, after replaying %lld events into event_counts (%.1f s, %.0f "
      "ev/s) %.1f MB, "
      "after paging and a 50k-event stream catch-up %.1f MB; peak %.1f MB\n",
      rss_start / 1024.0, static_cast<long long>(events), replay_s,
      static_cast<double>(events) / replay_s, rss_replayed / 1024.0, rss_end / 1024.0,
      hwm / 1024.0);
  std::printf("bench_rss: events=%lld rss_mb=%.1f peak_mb=%.1f replay_eps=%.0f goal_mb=100 %s\n",
              static_cast<long long>(events), rss_end / 1024.0, hwm / 1024.0,
              static_cast<double>(events) / replay_s, hwm / 1024.0 <= 100 ? "met" : "missed");
  return 0;
}
