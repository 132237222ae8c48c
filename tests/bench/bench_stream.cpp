// WebSocket fan-out: 50 subscribers on /api/v1/stream while a producer POSTs single events at
// a steady 300 events/s; latency from the POST being issued to each delivery (goal: p99 <= 20 ms).
//
//   build/tests/bench/bench_stream [--seconds S] [--subscribers N] [--rate R]
#include <atomic>
#include <chrono>
#include <cstring>
#include <mutex>
#include <thread>

#include "tests/bench/bench_util.h"
#include "tests/support/api_client.h"

using namespace hri;
using Clock = std::chrono::steady_clock;

int main(int argc, char** argv) {
  double seconds = 10;
  int subscribers = 50;
  double rate = 300;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--seconds") && i + 1 < argc)
      seconds = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--subscribers") && i + 1 < argc)
      subscribers = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--rate") && i + 1 < argc)
      rate = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--quick"))
      seconds = 3;
    else {
      std::fprintf(stderr,
                   "usage: bench_stream [--seconds S] [--subscribers N] [--rate R] [--quick]\n");
      return 2;
    }
  }
  bench::Stack stack(2);
  const auto port = stack.api->port();
  const std::int64_t total = static_cast<std::int64_t>(seconds * rate);

  // Each subscriber records now - occurred_at; occurred_at is the producer's wall clock at issue.
  std::mutex mu;
  std::vector<double> lat_ms;
  std::atomic<int> ready{0};
  std::atomic<std::int64_t> received{0};
  std::vector<std::thread> subs;
  std::atomic<bool> failed{false};
  for (int s = 0; s < subscribers; ++s) {
    subs.emplace_back([&] {
      std::vector<double> mine;
      mine.reserve(static_cast<size_t>(total));
      try {
        test::WsClient ws(
            "127.0.0.1", port,
            "/api/v1/stream?type=test.sample&after=" + std::to_string(stack.log->last_seq()));
        ++ready;
        for (std::int64_t got = 0; got < total;) {
          auto m = ws.read(std::chrono::seconds(10));
          if (!m) {
            failed = true;
            break;
          }
          Micros now = now_micros();
          auto e = nlohmann::json::parse(*m);
          mine.push_back(static_cast<double>(now - e["occurred_at"].get<Micros>()) / 1000.0);
          ++got;
          ++received;
        }
      } catch (const std::exception& ex) {
        std::fprintf(stderr, "subscriber: %s\n", ex.what());
        failed = true;
      }
      std::lock_guard<std::mutex> l(mu);
      lat_ms.insert(lat_ms.end(), mine.begin(), mine.end());
    });
  }
  while (ready < subscribers && !failed) std::this_thread::sleep_for(std::chrono::milliseconds(5));

  test::HttpConnection conn("127.0.0.1", port);
  std::vector<double> post_ms;
  const auto period = std::chrono::duration<double>(1.0 / rate);
  auto next = Clock::now();
  for (std::int64_t n = 0; n < total; ++n) {
    std::this_thread::sleep_until(next);
    next += std::chrono::duration_cast<Clock::duration>(period);
    auto t0 = Clock::now();
    auto r = conn.request("POST", "/api/v1/events", bench::sample_body(n, now_micros(), 60));
    post_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    if (r.status != 201) {
      std::fprintf(stderr, "POST failed: %d %s\n", r.status, r.body.c_str());
      return 1;
    }
  }
  for (auto& t : subs) t.join();
  if (failed) std::fprintf(stderr, "warning: some subscribers did not receive every event\n");
  std::printf("%d subscribers, %.0f events/s for %.0f s: %lld deliveries of %lld expected\n",
              subscribers, rate, seconds, static_cast<long long>(received.load()),
              static_cast<long long>(total * subscribers));
  std::printf("append->delivery ms: p50 %.2f  p90 %.2f  p99 %.2f  p99.9 %.2f  max %.2f\n",
              bench::percentile(lat_ms, 50), bench::percentile(lat_ms, 90),
              bench::percentile(lat_ms, 99), bench::percentile(lat_ms, 99.9),
              bench::percentile(lat_ms, 100));
  std::printf("POST round trip ms (baseline, same run): p50 %.2f  p99 %.2f\n",
              bench::percentile(post_ms, 50), bench::percentile(post_ms, 99));
  double p99 = bench::percentile(lat_ms, 99);
  std::printf(
      "bench_stream: subscribers=%d rate=%.0f p50_ms=%.2f p99_ms=%.2f post_p99_ms=%.2f "
      "goal_p99_ms=20 %s\n",
      subscribers, rate, bench::percentile(lat_ms, 50), p99, bench::percentile(post_ms, 99),
      p99 <= 20 && !failed ? "met" : "missed");
  return failed ? 1 : 0;
}
