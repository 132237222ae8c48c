// bench_loop: the whole loop (issue 12 "Performance of the whole"), on this machine, with the
// simulator at 30 fps in real time.
//
//   frame     the perception pipeline as `hri serve` runs it (Perception: face tracking,
//             presence, both hands with postures and motion gestures, pointing, attention) on one
//             thread over `demo_point_cup`, in process; each frame's cost from FrameTiming (the
//             simulator's rendering is not in it). Goals: p50 <= 10 ms, p99 <= 33 ms. Baseline
//             in the same run: the simulator rendering one frame (the source's own cost, which
//             a Kinect does not have).
//   decision  the real `hri serve --source sim:demo_which_cup` with the reference navigation
//             client (api/nav_client.h) in this process: the robot asks which cup, the person
//             points, and the latency runs from the frame at which the pointing gesture ended
//             (pointing.vector output_at: the group is final there) to the fusion.result that
//             decided on it (its recorded_at). Goal <= 50 ms. The server's own frame p50/p99
//             (/health, 2 s windows, everything else running) are printed too.
//   stop      `sim:demo_stop`: the person shows the stop hand (and says "stop") while a command
//             runs; from the trigger's append to the command.stop's arrival at the navigation
//             client. Goal <= 20 ms p99 (bench_stop measures the p99 over many rounds; this is
//             the figure through the whole live loop, one per run).
//   soak      with --soak S: `sim:demo` looping for S seconds (600 for the 10 minutes);
//             the server's CPU (utime + stime from /proc) and RSS every 10 s, and the growth of
//             RSS between the first and the last minute.
//
//   build/tests/bench/bench_loop [--runs N] [--soak S [--only-soak]] [--quick]
// --quick: one run of each, 300 frames for `frame`, no soak.
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <fstream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "api/nav_client.h"
#include "perception/event_sink.h"
#include "perception/pipeline.h"
#include "perception/sim/sim_source.h"
#include "perception/source_kinds.h"
#include "tests/bench/bench_stats.h"
#include "tests/integration/sim_session.h"
#include "tests/support/api_client.h"
#include "tests/test_util.h"

using namespace hri;
using bench::Clock;
using json = nlohmann::json;

namespace {

struct Proc {
  double cpu_s = 0;  // utime + stime
  long rss_kb = 0;
};

Proc proc_of(pid_t pid) {
  Proc p;
  std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
  std::string s((std::istreambuf_iterator<char>(stat)), std::istreambuf_iterator<char>());
  const auto close = s.rfind(')');
  if (close != std::string::npos) {
    std::istringstream in(s.substr(close + 2));
    std::string f;
    std::vector<std::string> fields;
    while (in >> f) fields.push_back(f);
    // After the name: state(0) ... utime(11) stime(12).
    if (fields.size() > 12)
      p.cpu_s = (std::stod(fields[11]) + std::stod(fields[12])) /
                static_cast<double>(sysconf(_SC_CLK_TCK));
  }
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(status, line))
    if (line.rfind("VmRSS:", 0) == 0) p.rss_kb = std::atol(line.c_str() + 6);
  return p;
}

json get(std::uint16_t port, const std::string& target) {
  auto r = test::http_request("127.0.0.1", port, "GET", target, "");
  if (r.status != 200) return nullptr;
  return json::parse(r.body, nullptr, false);
}

// The in-process pipeline on the simulator in real time: each frame's cost.
void frame_case(int frames) {
  // Baseline: the simulator rendering a frame, unpaced, on this thread.
  std::vector<double> render_ms;
  {
    SourceOptions so;
    so.realtime = false;
    so.fast_speech = true;
    auto src = open_sim_source("demo_point_cup", so);
    if (!src.ok()) {
      std::printf("frame: %s\n", src.status().to_string().c_str());
      return;
    }
    for (int i = 0; i < 60; ++i) {
      const double c0 = bench::cpu_ms();
      auto f = (*src)->next(std::chrono::milliseconds(1000));
      if (!f.ok()) break;
      render_ms.push_back(bench::cpu_ms() - c0);
    }
  }
  SourceOptions so;
  so.realtime = true;
  so.fast_speech = true;
  auto src = open_sim_source("demo_point_cup", so);
  if (!src.ok()) return;
  MemorySink sink;
  PerceptionOptions po;
  std::mutex mu;
  std::vector<FrameTiming> timings;
  po.on_frame_timing = [&](const FrameTiming& t) {
    std::lock_guard lock(mu);
    timings.push_back(t);
  };
  auto p = Perception::create(std::move(*src), sink, po);
  if (!p.ok()) {
    std::printf("frame: %s\n", p.status().to_string().c_str());
    return;
  }
  (*p)->start();
  const auto t0 = Clock::now();
  for (;;) {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    std::lock_guard lock(mu);
    if (static_cast<int>(timings.size()) >= frames || (*p)->finished()) break;
  }
  const double wall_s = bench::ms_since(t0) / 1e3;
  (*p)->stop();
  std::vector<double> total, face, hands, pointing, attention;
  for (const auto& t : timings) {
    total.push_back(t.total_ms);
    face.push_back(t.face_ms);
    hands.push_back(t.hands_ms);
    pointing.push_back(t.pointing_ms);
    attention.push_back(t.attention_ms);
  }
  const double base = bench::median(render_ms);
  std::printf(
      "frame: %zu frames in %.1f s (%.1f fps), one perception thread, demo_point_cup\n"
      "frame: whole frame p50 %.2f ms, p99 %.2f ms, max %.2f ms (goals: p50 <= 10, p99 <= 33)\n"
      "frame: stage medians: face %.2f, hands+postures %.2f, pointing %.3f, attention %.3f ms\n"
      "frame: stage p99s: face %.2f, hands+postures %.2f, pointing %.3f, attention %.3f ms\n"
      "frame: baseline, the simulator rendering one frame: median %.2f ms (perception p50 = "
      "%.2fx it)\n",
      timings.size(), wall_s, timings.size() / wall_s, bench::percentile(total, 50),
      bench::percentile(total, 99), bench::percentile(total, 100), bench::median(face),
      bench::median(hands), bench::median(pointing), bench::median(attention),
      bench::percentile(face, 99), bench::percentile(hands, 99), bench::percentile(pointing, 99),
      bench::percentile(attention, 99), base, base > 0 ? bench::percentile(total, 50) / base : 0.0);
}

// Waits until `type` has an event (or the deadline); samples /health's frame costs meanwhile.
json wait_for(test::SimSession& s, const std::string& type, std::chrono::seconds timeout,
              std::vector<double>* p50s, std::vector<double>* p99s) {
  const auto deadline = Clock::now() + timeout;
  while (Clock::now() < deadline) {
    if (p50s) {
      json h = get(s.port(), "/api/v1/health");
      if (h.is_object() && h["sensor"].is_object() && h["sensor"].value("frame_p99_ms", 0.0) > 0) {
        p50s->push_back(h["sensor"]["frame_p50_ms"]);
        p99s->push_back(h["sensor"]["frame_p99_ms"]);
      }
    }
    json e = s.events(type);
    if (!e.empty()) return e;
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
  return json::array();
}

void decision_case(int runs) {
  std::vector<double> latency, p50s, p99s;
  for (int r = 0; r < runs; ++r) {
    test::SimSession s("demo_which_cup", std::chrono::milliseconds(400));
    json issued = wait_for(s, "command.issued", std::chrono::seconds(60), &p50s, &p99s);
    if (issued.empty()) {
      std::printf("decision: run %d: no command was issued\n", r + 1);
      continue;
    }
    // The pointing vectors and the fusion.result caused by one of them.
    std::map<std::int64_t, std::int64_t> output_at;  // vector seq -> output_at
    for (const auto& v : s.events("pointing.vector"))
      output_at[v["seq"].get<std::int64_t>()] = v["payload"]["output_at"].get<std::int64_t>();
    for (const auto& f : s.events("fusion.result")) {
      std::int64_t at = 0;
      for (const auto& c : f["caused_by"])
        if (auto it = output_at.find(c.get<std::int64_t>()); it != output_at.end())
          at = std::max(at, it->second);
      if (at == 0) continue;
      const double ms = (f["recorded_at"].get<std::int64_t>() - at) / 1000.0;
      latency.push_back(ms);
      std::printf("decision: run %d: pointing ended -> fusion.result %.1f ms\n", r + 1, ms);
      break;
    }
  }
  std::printf(
      "decision: pointing gesture final -> fusion.result: median %.1f ms, max %.1f ms over %zu "
      "runs (goal <= 50)\n"
      "decision: the server's frame cost meanwhile (2 s windows): p50 median %.2f ms, p99 worst "
      "%.2f ms\n",
      bench::median(latency), bench::percentile(latency, 100), latency.size(), bench::median(p50s),
      bench::percentile(p99s, 100));
}

void stop_case(int runs) {
  std::vector<double> latency, stream;
  for (int r = 0; r < runs; ++r) {
    test::SimSession s("demo_stop", std::chrono::milliseconds(2000));
    json stops = wait_for(s, "command.stop", std::chrono::seconds(60), nullptr, nullptr);
    if (stops.empty()) {
      std::printf("stop: run %d: no stop\n", r + 1);
      continue;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    const json& stop = stops[0];
    const std::string mode = stop["payload"]["mode"];
    const std::int64_t stop_seq = stop["seq"];
    std::int64_t trigger = 0;
    for (const auto& t : s.events(mode == "speech" ? "speech.utterance" : "gesture.posture"))
      if (t["seq"].get<std::int64_t>() < stop_seq) trigger = t["recorded_at"].get<std::int64_t>();
    for (const auto& d : s.deliveries())
      if (d.type == "command.stop") {
        latency.push_back((d.received_at_us - trigger) / 1000.0);
        stream.push_back((d.received_at_us - stop["recorded_at"].get<std::int64_t>()) / 1000.0);
        std::printf("stop: run %d (%s): trigger logged -> navigation client %.1f ms\n", r + 1,
                    mode.c_str(), latency.back());
        break;
      }
  }
  std::printf(
      "stop: trigger logged -> command.stop at the navigation client: median %.1f ms, max %.1f ms "
      "over %zu runs (of which command.stop logged -> client: median %.1f ms)\n",
      bench::median(latency), bench::percentile(latency, 100), latency.size(),
      bench::median(stream));
}

void soak_case(int seconds) {
  test::SimSession s("demo", std::chrono::milliseconds(400), /*loop=*/true);
  const pid_t pid = s.server().pid();
  std::vector<Proc> samples;
  std::vector<double> at_s;
  const auto t0 = Clock::now();
  for (;;) {
    samples.push_back(proc_of(pid));
    at_s.push_back(bench::ms_since(t0) / 1e3);
    std::printf("soak: %5.0f s  cpu %.1f s  rss %ld kB\n", at_s.back(), samples.back().cpu_s,
                samples.back().rss_kb);
    std::fflush(stdout);
    if (at_s.back() >= seconds) break;
    std::this_thread::sleep_for(std::chrono::seconds(10));
  }
  const std::size_t n = samples.size();
  const std::size_t minute = std::min<std::size_t>(6, n / 2);  // 6 samples: a minute
  double first = 0, last = 0;
  for (std::size_t i = 0; i < minute; ++i) first += samples[i].rss_kb / double(minute);
  for (std::size_t i = n - minute; i < n; ++i) last += samples[i].rss_kb / double(minute);
  const double cpu = (samples.back().cpu_s - samples.front().cpu_s) / (at_s.back() - at_s.front());
  std::printf(
      "soak: %d s of sim:demo looping: server CPU %.0f%% of one core on average; RSS first "
      "minute %.1f MB, last minute %.1f MB (growth %.1f MB, %.1f%%)\n",
      seconds, cpu * 100, first / 1024, last / 1024, (last - first) / 1024,
      first > 0 ? (last - first) / first * 100 : 0.0);
  const auto commands = s.events("command.done").size();
  std::printf("soak: %zu commands done by the navigation client meanwhile\n", commands);
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 3, soak = 0, frames = 900;
  bool only_soak = false;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--runs") && i + 1 < argc) {
      runs = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--soak") && i + 1 < argc) {
      soak = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--only-soak")) {
      only_soak = true;
    } else if (!std::strcmp(argv[i], "--quick")) {
      runs = 1, soak = 0, frames = 300;
    } else {
      std::printf("usage: bench_loop [--runs N] [--soak S [--only-soak]] [--quick]\n");
      return std::strcmp(argv[i], "--help") ? 2 : 0;
    }
  }
  if (!only_soak) {
    frame_case(frames);
    decision_case(runs);
    stop_case(runs);
  }
  if (soak > 0) soak_case(soak);
  return 0;
}
