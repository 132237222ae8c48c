// bench_stop: how fast a stop reaches the navigation stack (issue 7: p99 from the stop input's
// append to its delivery on the navigation WebSocket ≤ 20 ms).
//
// In process: a real log in a temp folder, the reducer host running every reducer `hri serve`
// runs (make_reducers), and the API server on a loopback port. Each round first has a command
// running ("turn left" → command.issued, received on the command stream), then appends an
// utterance whose only "stop" the recogniser rejected at confidence 0.1 and times, from just
// before EventLog::append (which returns after the commit), to
//   stop:     the command.stop on WS /api/v1/commands/stream (input append → reducer host →
//             dialogue → derived append → commit → stream), the figure the issue asks for;
//   baseline: the utterance itself on WS /api/v1/stream (append → commit → stream, no reducer),
//             measured in the same round, so the ratio says what the reducer hop costs.
//
//   build/tests/bench/bench_stop [--rounds N] [--quick]
#include <chrono>
#include <cstring>
#include <thread>

#include "server/config.h"
#include "server/reducers.h"
#include "storage/events/speech_events.h"
#include "storage/reducer_host.h"
#include "tests/bench/bench_util.h"
#include "tests/support/api_client.h"

using namespace hri;
using bench::Clock;

namespace {

Event utterance(const std::string& word, double confidence, bool rejected) {
  const Micros now = now_micros();
  SpeechUtterance u;
  SpokenWordEvent w{word, confidence, now - 400000, now - 100000};
  (rejected ? u.rejected : u.words).push_back(w);
  u.start = now - 500000;
  u.end = now;
  u.source = "external";
  Event e;
  e.type = kSpeechUtterance;
  e.source = "bench";
  e.session = "bench";
  e.occurred_at = u.start;
  e.payload = u;
  return e;
}

Event turn_left() {
  Event e = utterance("turn", 0.9, false);
  auto u = e.payload.get<SpeechUtterance>();
  u.words.push_back({"left", 0.9, u.words[0].end, u.words[0].end + 200000});
  e.payload = u;
  return e;
}

// Reads until a message of `type` arrives; false after `timeout`.
bool wait_for(test::WsClient& ws, const std::string& type, std::chrono::milliseconds timeout) {
  const auto until = Clock::now() + timeout;
  while (Clock::now() < until) {
    auto m = ws.read(std::chrono::milliseconds(100));
    if (m && m->find("\"type\":\"" + type + "\"") != std::string::npos) return true;
  }
  return false;
}

}  // namespace

int main(int argc, char** argv) {
  int rounds = 300;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--rounds") && i + 1 < argc)
      rounds = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--quick"))
      rounds = 30;
    else {
      std::fprintf(stderr, "usage: bench_stop [--rounds N] [--quick]\n");
      return 2;
    }
  }
  bench::Stack stack(2);
  ReducerHostOptions ho;
  ReducerHost host(*stack.log, ho);
  for (auto& r : make_reducers(Config{})) host.add(std::move(r));
  if (Status s = host.start(); !s.ok()) {
    std::fprintf(stderr, "bench_stop: %s\n", s.to_string().c_str());
    return 1;
  }
  const auto port = stack.api->port();
  const std::string after = std::to_string(stack.log->last_seq());
  test::WsClient commands("127.0.0.1", port, "/api/v1/commands/stream?after=" + after);
  test::WsClient inputs("127.0.0.1", port, "/api/v1/stream?type=speech.utterance&after=" + after);

  std::vector<double> stop_ms, base_ms;
  for (int r = 0; r < rounds; ++r) {
    auto issued = stack.log->append({turn_left()});
    if (!issued.ok() || !wait_for(commands, "command.issued", std::chrono::seconds(5)) ||
        !wait_for(inputs, "speech.utterance", std::chrono::seconds(5))) {
      std::fprintf(stderr, "bench_stop: round %d: no command to stop\n", r);
      return 1;
    }
    const Event stop = utterance("stop", 0.1, true);
    const auto t0 = Clock::now();
    auto appended = stack.log->append({stop});
    if (!appended.ok()) {
      std::fprintf(stderr, "bench_stop: %s\n", appended.status().to_string().c_str());
      return 1;
    }
    // Both streams are read on this thread; whichever delivers first is timed first.
    bool got_stop = false, got_input = false;
    const auto until = Clock::now() + std::chrono::seconds(5);
    while ((!got_stop || !got_input) && Clock::now() < until) {
      if (!got_stop) {
        auto m = commands.read(std::chrono::milliseconds(got_input ? 100 : 1));
        if (m && m->find("\"type\":\"command.stop\"") != std::string::npos) {
          stop_ms.push_back(bench::ms_since(t0));
          got_stop = true;
        }
      }
      if (!got_input) {
        auto m = inputs.read(std::chrono::milliseconds(got_stop ? 100 : 1));
        if (m && m->find("\"type\":\"speech.utterance\"") != std::string::npos) {
          base_ms.push_back(bench::ms_since(t0));
          got_input = true;
        }
      }
    }
    if (!got_stop) {
      std::fprintf(stderr, "bench_stop: round %d: no command.stop within 5 s\n", r);
      return 1;
    }
  }
  host.stop();
  const double p50 = bench::median(stop_ms), p99 = bench::percentile(stop_ms, 99);
  const double b50 = bench::median(base_ms), b99 = bench::percentile(base_ms, 99);
  std::printf("rounds %d (a command running in each)\n", rounds);
  std::printf(
      "stop input append -> command.stop on /api/v1/commands/stream: p50 %.2f ms  p99 %.2f "
      "ms  max %.2f ms\n",
      p50, p99, bench::percentile(stop_ms, 100));
  std::printf(
      "baseline: the same input on /api/v1/stream (no reducer):     p50 %.2f ms  p99 %.2f "
      "ms  max %.2f ms\n",
      b50, b99, bench::percentile(base_ms, 100));
  std::printf("ratio stop/baseline: p50 %.2f  p99 %.2f\n", b50 > 0 ? p50 / b50 : 0,
              b99 > 0 ? p99 / b99 : 0);
  std::printf("bench_stop: p99=%.2fms goal<=20ms %s\n", p99, p99 <= 20 ? "met" : "NOT met");
  return 0;
}
