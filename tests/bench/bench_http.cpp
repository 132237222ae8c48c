// POST /api/v1/events over loopback in batches of 100 (goal: >= 50k events/s), against a
// baseline measured in the same run: the same batches appended through EventLog::append directly
// by the same number of threads, so the ratio is what HTTP, JSON parsing and validation cost.
//
//   build/tests/bench/bench_http [--seconds S] [--clients N] [--reps R]
#include <atomic>
#include <chrono>
#include <cstring>
#include <functional>
#include <thread>

#include "tests/bench/bench_util.h"
#include "tests/support/api_client.h"

using namespace hri;
using Clock = std::chrono::steady_clock;

namespace {

struct Args {
  double seconds = 3;
  int clients = 4;
  int reps = 5;
  int batch = 100;
};

// Runs `client(c)` — one batch per call — on a.clients threads for a.seconds; events/s.
double events_per_second(const Args& a, const std::function<void(int)>& client) {
  std::atomic<bool> stop{false};
  std::atomic<std::int64_t> events{0};
  std::vector<std::thread> ts;
  for (int c = 0; c < a.clients; ++c) {
    ts.emplace_back([&, c] {
      while (!stop) {
        client(c);
        events += a.batch;
      }
    });
  }
  auto t0 = Clock::now();
  std::this_thread::sleep_for(std::chrono::duration<double>(a.seconds));
  stop = true;
  for (auto& t : ts) t.join();
  double secs = std::chrono::duration<double>(Clock::now() - t0).count();
  return static_cast<double>(events.load()) / secs;
}

double run_http(const Args& a) {
  bench::Stack stack(2);
  std::vector<std::unique_ptr<test::HttpConnection>> conns;
  for (int c = 0; c < a.clients; ++c)
    conns.push_back(std::make_unique<test::HttpConnection>("127.0.0.1", stack.api->port()));
  std::vector<std::int64_t> next(a.clients, 0);
  return events_per_second(a, [&](int c) {
    std::string body = "[";
    for (int k = 0; k < a.batch; ++k)
      body += (k ? "," : "") + bench::sample_body(c * 100000000LL + next[c]++, now_micros(), 60);
    body += "]";
    auto r =
        conns[c]->request("POST", "/api/v1/events", body, {{"Content-Type", "application/json"}});
    if (r.status != 201) {
      std::fprintf(stderr, "POST failed: %d %s\n", r.status, r.body.c_str());
      std::exit(1);
    }
  });
}

double run_direct(const Args& a) {
  bench::Stack stack(1);
  std::vector<std::int64_t> next(a.clients, 0);
  return events_per_second(a, [&](int c) {
    std::vector<Event> batch;
    for (int k = 0; k < a.batch; ++k) {
      Event e = test::sample(c * 100000000LL + next[c]++, now_micros());
      e.source = "bench";
      e.session = "bench";
      e.payload["text"] = std::string(60, 'x');
      batch.push_back(std::move(e));
    }
    if (!stack.log->append(std::move(batch)).ok()) std::exit(1);
  });
}

}  // namespace

int main(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--seconds") && i + 1 < argc)
      a.seconds = std::atof(argv[++i]);
    else if (!std::strcmp(argv[i], "--clients") && i + 1 < argc)
      a.clients = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--reps") && i + 1 < argc)
      a.reps = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--quick")) {
      a.seconds = 1;
      a.reps = 3;
    } else {
      std::fprintf(stderr, "usage: bench_http [--seconds S] [--clients N] [--reps R] [--quick]\n");
      return 2;
    }
  }
  std::vector<double> http, direct;
  std::printf("POST /api/v1/events, batches of %d, %d keep-alive clients, %.1f s per run\n",
              a.batch, a.clients, a.seconds);
  std::printf("%-4s %14s %14s\n", "rep", "http ev/s", "direct ev/s");
  for (int r = 0; r < a.reps; ++r) {
    direct.push_back(run_direct(a));
    http.push_back(run_http(a));
    std::printf("%-4d %14.0f %14.0f\n", r + 1, http.back(), direct.back());
    std::fflush(stdout);
  }
  double h = bench::median(http), d = bench::median(direct);
  std::printf(
      "median: http %.0f ev/s (min %.0f, max %.0f), direct EventLog::append %.0f ev/s; http/direct "
      "= %.2f\n",
      h, *std::min_element(http.begin(), http.end()), *std::max_element(http.begin(), http.end()),
      d, h / d);
  std::printf(
      "bench_http: batch=%d clients=%d http_eps=%.0f direct_eps=%.0f ratio=%.2f goal_eps=50000 "
      "%s\n",
      a.batch, a.clients, h, d, h / d, h >= 50000 ? "met" : "missed");
  return 0;
}
