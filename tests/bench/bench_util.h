// Small helpers shared by the API benchmarks (percentiles and medians: bench_stats.h), a temp
// folder, and an in-process log + API server on an ephemeral loopback port.
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "api/api_server.h"
#include "storage/event_log.h"
#include "tests/bench/bench_stats.h"
#include "tests/test_util.h"

namespace hri::bench {

// A log on a fresh temp file with an API server in front of it (threads: API I/O threads).
struct Stack {
  explicit Stack(int threads = 2, size_t ws_queue_limit = 10000) {
    LogOptions o;
    o.path = dir.file("bench.db");
    o.subscription_buffer = ws_queue_limit;
    auto l = EventLog::open(o, test::catalogue());
    if (!l.ok()) throw std::runtime_error(l.status().to_string());
    log = std::move(l.value());
    ApiOptions a;
    a.port = 0;
    a.threads = threads;
    a.ws_queue_limit = ws_queue_limit;
    api = std::make_unique<ApiServer>(a, *log, nullptr);
    Status s = api->start();
    if (!s.ok()) throw std::runtime_error(s.to_string());
  }
  ~Stack() {
    api->stop();
    log->close();
  }
  test::TempDir dir;
  std::unique_ptr<EventLog> log;
  std::unique_ptr<ApiServer> api;
};

inline std::string sample_body(std::int64_t n, Micros at, size_t text_bytes) {
  nlohmann::json e = {{"type", "test.sample"},
                      {"occurred_at", at},
                      {"source", "bench"},
                      {"session", "bench"},
                      {"payload", {{"n", n}, {"text", std::string(text_bytes, 'x')}}}};
  return e.dump();
}

}  // namespace hri::bench
