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
//             every 10 s the server's CPU (utime + stime from /proc), RSS, and from /health
//             `memory` glibc's heap in use and free chunks, SQLite's memory and the log's write
//             connection's page cache with its bound; every minute each reducer's snapshot size.
//             Then RSS at 60/300/600 s/end (medians of the minute around) and the slopes (MB/min,
//             Theil-Sen and least squares) over the second half, split into the program's own
//             heap, SQLite (and SQLite less that cache), glibc's free chunks and what lies outside
//             the heap, and a verdict: PLATEAU or GROWTH against --soak-limit (0.05 MB/min).
//
//   build/tests/bench/bench_loop [--runs N] [--soak S [--only-soak] [--soak-limit MB_PER_MIN]]
//                                [--quick]
// --quick: one run of each, 300 frames for `frame`, no soak.
#include <unistd.h>

#include <chrono>
#include <cmath>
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
// Returns {p50, p99} of the whole frame (ms), or {-1, -1} when it could not run.
std::pair<double, double> frame_case(int frames) {
  // Baseline: the simulator rendering a frame, unpaced, on this thread.
  std::vector<double> render_ms;
  {
    SourceOptions so;
    so.realtime = false;
    so.fast_speech = true;
    auto src = open_sim_source("demo_point_cup", so);
    if (!src.ok()) {
      std::printf("frame: %s\n", src.status().to_string().c_str());
      return {-1, -1};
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
  if (!src.ok()) return {-1, -1};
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
    return {-1, -1};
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
  return {bench::percentile(total, 50), bench::percentile(total, 99)};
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

// Returns the median latency (ms), -1 when no run decided.
double decision_case(int runs) {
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
  return latency.empty() ? -1 : bench::median(latency);
}

// Returns the worst latency (ms), -1 when no run stopped.
double stop_case(int runs) {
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
  return latency.empty() ? -1 : bench::percentile(latency, 100);
}

// One soak sample: the process from /proc, the server's own view from /health `memory`.
struct SoakSample {
  double at_s = 0;
  Proc proc;
  double heap_mb = 0, heap_free_mb = 0, sqlite_mb = 0;
  double writer_cache_mb = 0, writer_limit_mb = 0;  // the log's write connection's page cache
  std::int64_t last_seq = 0;
  double rss_mb() const { return proc.rss_kb / 1024.0; }
  // RSS = heap in use (the program's own + SQLite's) + glibc's free chunks + what is outside the
  // heap (code and files mapped, thread stacks, other mappings).
  double own_heap_mb() const { return heap_mb - sqlite_mb; }
  double outside_heap_mb() const { return rss_mb() - heap_mb - heap_free_mb; }
};

double mb(double bytes) { return bytes / (1024.0 * 1024.0); }

// Median of `value` over the samples within 30 s of `t` (a minute around it); 0 for none.
template <typename F>
double median_near(const std::vector<SoakSample>& v, double t, F value) {
  std::vector<double> xs;
  for (const auto& s : v)
    if (std::abs(s.at_s - t) <= 30) xs.push_back(value(s));
  return bench::median(xs);
}

struct Slopes {
  double theil_sen = 0, least_squares = 0;  // MB/min
};

// Per-minute slopes of `value` over the samples at or after `from_s`.
template <typename F>
Slopes slopes_after(const std::vector<SoakSample>& v, double from_s, F value) {
  std::vector<double> x, y;
  for (const auto& s : v)
    if (s.at_s >= from_s) x.push_back(s.at_s / 60), y.push_back(value(s));
  return {bench::theil_sen_slope(x, y), bench::ls_slope(x, y)};
}

// --soak: the looping demo for `seconds`; a sample every 10 s, the reducers' state sizes (their
// snapshots' JSON) every minute. The verdict comes from the second half (the first is warm-up:
// the scene's objects and people appear, the recogniser loads, buffers reach their working
// size). SQLite's write connection keeps the pages it wrote in its page cache, which therefore
// grows with the log up to its bound (cache_size, EventLog::kWriterCacheKiB): that growth is a
// cache filling, not a leak, so the verdict asks that (1) what is not SQLite's (heap less
// SQLite's memory, RSS less SQLite's memory) has a slope <= `limit_mb_min`, and (2) SQLite's
// memory beyond that cache has one too; it says how far the cache is from its bound, i.e. how
// much RSS may still rise.
void soak_case(int seconds, double limit_mb_min) {
  test::SimSession s("demo", std::chrono::milliseconds(400), /*loop=*/true);
  const pid_t pid = s.server().pid();
  std::vector<SoakSample> samples;
  std::map<std::string, std::vector<std::pair<double, double>>> states;  // name -> (min, bytes)
  std::vector<std::string> names;
  if (json p = get(s.port(), "/api/v1/projections"); p.is_object())
    for (const auto& n : p["projections"]) names.push_back(n.get<std::string>());
  const auto t0 = Clock::now();
  for (int tick = 0;; ++tick) {
    SoakSample x;
    x.proc = proc_of(pid);
    x.at_s = bench::ms_since(t0) / 1e3;
    const json h = get(s.port(), "/api/v1/health");
    if (h.is_object() && h["memory"].is_object()) {
      const json& m = h["memory"];
      x.heap_mb = mb(m.value("heap_in_use_bytes", 0.0));
      x.heap_free_mb = mb(m.value("heap_free_bytes", 0.0));
      x.sqlite_mb = mb(m.value("sqlite_memory_used_bytes", 0.0));
      x.writer_cache_mb = mb(m.value("sqlite_writer_cache_bytes", 0.0));
      x.writer_limit_mb = mb(m.value("sqlite_writer_cache_limit_bytes", 0.0));
      x.last_seq = h.value("last_seq", std::int64_t{0});
    }
    samples.push_back(x);
    std::printf(
        "soak: %5.0f s  cpu %6.1f s  rss %6.1f MB  heap in use %6.1f MB (free chunks %5.1f)  "
        "sqlite %5.1f MB (writer cache %5.1f of %4.1f)  events %lld\n",
        x.at_s, x.proc.cpu_s, x.rss_mb(), x.heap_mb, x.heap_free_mb, x.sqlite_mb, x.writer_cache_mb,
        x.writer_limit_mb, static_cast<long long>(x.last_seq));
    if (tick % 6 == 0) {
      std::string line = "soak: state bytes:";
      for (const auto& n : names) {
        auto r = test::http_request("127.0.0.1", s.port(), "GET", "/api/v1/projections/" + n, "");
        if (r.status != 200) continue;
        states[n].emplace_back(x.at_s / 60, static_cast<double>(r.body.size()));
        line += " " + n + " " + std::to_string(r.body.size());
      }
      std::printf("%s\n", line.c_str());
    }
    std::fflush(stdout);
    if (x.at_s >= seconds) break;
    std::this_thread::sleep_for(std::chrono::seconds(10));
  }
  const SoakSample& last = samples.back();
  const double end_s = last.at_s, from_s = end_s / 2;
  const double cpu = (last.proc.cpu_s - samples.front().proc.cpu_s) / (end_s - samples[0].at_s);
  const auto rss = [](const SoakSample& x) { return x.rss_mb(); };
  const auto heap = [](const SoakSample& x) { return x.heap_mb; };
  const auto sqlite = [](const SoakSample& x) { return x.sqlite_mb; };
  const auto own = [](const SoakSample& x) { return x.own_heap_mb(); };
  const auto outside = [](const SoakSample& x) { return x.outside_heap_mb(); };
  const auto free_chunks = [](const SoakSample& x) { return x.heap_free_mb; };
  const auto sqlite_rest = [](const SoakSample& x) { return x.sqlite_mb - x.writer_cache_mb; };
  const Slopes s_rss = slopes_after(samples, from_s, rss),
               s_heap = slopes_after(samples, from_s, heap),
               s_sqlite = slopes_after(samples, from_s, sqlite),
               s_own = slopes_after(samples, from_s, own),
               s_outside = slopes_after(samples, from_s, outside),
               s_free = slopes_after(samples, from_s, free_chunks),
               s_rest = slopes_after(samples, from_s, sqlite_rest);
  // Whether the writer's cache was at its bound over the whole window (5% short counts: pages
  // come and go as transactions need them).
  bool cache_full = true;
  for (const auto& x : samples)
    if (x.at_s >= from_s &&
        (x.writer_limit_mb <= 0 || x.writer_cache_mb < 0.95 * x.writer_limit_mb))
      cache_full = false;
  std::printf("soak: %d s of sim:demo looping, %lld events; server CPU %.0f%% of one core\n",
              seconds, static_cast<long long>(last.last_seq), cpu * 100);
  std::printf(
      "soak: RSS (median of the minute around): 60 s %.1f MB, 300 s %.1f MB, 600 s %.1f MB, end "
      "(%.0f s) %.1f MB\n",
      median_near(samples, 60, rss), median_near(samples, 300, rss), median_near(samples, 600, rss),
      end_s, median_near(samples, end_s, rss));
  std::printf(
      "soak: heap in use 60 s %.1f MB, end %.1f MB (glibc's free chunks at the end %.1f MB); "
      "sqlite 60 s %.1f MB, end %.1f MB, of which the write connection's page cache %.1f MB "
      "(bound %.1f MB)\n",
      median_near(samples, 60, heap), median_near(samples, end_s, heap), last.heap_free_mb,
      median_near(samples, 60, sqlite), median_near(samples, end_s, sqlite), last.writer_cache_mb,
      last.writer_limit_mb);
  const auto row = [](const char* what, const Slopes& sl) {
    std::printf("soak:   %-34s %+7.3f  [%+7.3f]\n", what, sl.theil_sen, sl.least_squares);
  };
  std::printf("soak: slopes after warm-up (%.0f..%.0f s), MB/min, Theil-Sen [least squares]:\n",
              from_s, end_s);
  row("RSS", s_rss);
  row("  heap in use", s_heap);
  row("    the program's own (less sqlite)", s_own);
  row("    sqlite", s_sqlite);
  row("      less the writer's page cache", s_rest);
  row("  glibc's free chunks", s_free);
  row("  outside the heap", s_outside);
  std::string grown;
  for (const auto& [n, v] : states) {
    std::vector<double> x, y;
    for (const auto& [m, b] : v)
      if (m * 60 >= from_s) x.push_back(m), y.push_back(b);
    const double slope = bench::theil_sen_slope(x, y);
    std::printf("soak: state %-18s %8.0f bytes at the end, %+8.0f bytes/min after warm-up\n",
                n.c_str(), v.back().second, slope);
    if (slope > 16) grown += (grown.empty() ? "" : ", ") + n;  // 16 B/min: a counter's digits
  }
  // With the cache at its bound, RSS itself must be flat. While it fills, the rest must be: the
  // program's own heap, SQLite beyond that cache, and what lies outside the heap (glibc's free
  // chunks and per-allocation overhead ride along with the cache, ~6% of it here).
  const bool rest_flat = s_own.theil_sen <= limit_mb_min && s_rest.theil_sen <= limit_mb_min &&
                         s_outside.theil_sen <= limit_mb_min;
  const bool flat = rest_flat && (!cache_full || s_rss.theil_sen <= limit_mb_min);
  const double headroom = std::max(0.0, last.writer_limit_mb - last.writer_cache_mb);
  if (cache_full) {
    std::printf(
        "soak: verdict: %s: the writer's page cache was at its bound (%.1f MB) all through "
        "%.0f..%.0f s, and RSS grew %+.3f MB/min then (limit %.2f)%s\n",
        flat ? "PLATEAU" : "GROWTH", last.writer_limit_mb, from_s, end_s, s_rss.theil_sen,
        limit_mb_min,
        rest_flat ? ""
                  : "; the program's own heap, SQLite beyond the cache or "
                    "what lies outside the heap grew");
  } else {
    std::printf(
        "soak: verdict: %s (cache still filling): the program's own heap, SQLite beyond the "
        "writer's page cache and what lies outside the heap grow %s %.2f MB/min; the cache "
        "holds %.1f of its %.1f MB bound, so RSS may rise about %.1f MB more (the cache plus "
        "glibc's overhead) and then stay\n",
        flat ? "PLATEAU" : "GROWTH", flat ? "at most" : "more than", limit_mb_min,
        last.writer_cache_mb, last.writer_limit_mb, headroom * 1.1);
  }
  if (!grown.empty()) std::printf("soak: reducer states still growing: %s\n", grown.c_str());
  const auto commands = s.events("command.done").size();
  std::printf("soak: %zu commands done by the navigation client meanwhile\n", commands);
  std::printf(
      "bench_loop: soak seconds=%d cpu_pct=%.0f rss_mb_60s=%.1f rss_mb_end=%.1f "
      "rss_mb_per_min=%.3f own_heap_mb_per_min=%.3f outside_heap_mb_per_min=%.3f "
      "heap_mb_end=%.1f sqlite_mb_end=%.1f writer_cache_mb=%.1f writer_cache_limit_mb=%.1f "
      "cache_full=%d verdict=%s\n",
      seconds, cpu * 100, median_near(samples, 60, rss), median_near(samples, end_s, rss),
      s_rss.theil_sen, s_own.theil_sen, s_outside.theil_sen, median_near(samples, end_s, heap),
      median_near(samples, end_s, sqlite), last.writer_cache_mb, last.writer_limit_mb,
      cache_full ? 1 : 0, flat ? "plateau" : "growth");
}

}  // namespace

int main(int argc, char** argv) {
  int runs = 3, soak = 0, frames = 900;
  double limit = 0.05;  // MB/min: 72 MB a day
  bool only_soak = false;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--runs") && i + 1 < argc) {
      runs = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--soak") && i + 1 < argc) {
      soak = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--soak-limit") && i + 1 < argc) {
      limit = std::atof(argv[++i]);
    } else if (!std::strcmp(argv[i], "--only-soak")) {
      only_soak = true;
    } else if (!std::strcmp(argv[i], "--quick")) {
      runs = 1, soak = 0, frames = 300;
    } else {
      std::printf(
          "usage: bench_loop [--runs N] [--soak S [--only-soak] [--soak-limit MB_PER_MIN]] "
          "[--quick]\n");
      return std::strcmp(argv[i], "--help") ? 2 : 0;
    }
  }
  if (!only_soak) {
    const auto [p50, p99] = frame_case(frames);
    const double decision = decision_case(runs);
    const double stop = stop_case(runs);
    const bool met = p50 >= 0 && p50 <= 10 && p99 <= 33 && decision >= 0 && decision <= 50 &&
                     stop >= 0 && stop <= 20;
    std::printf(
        "bench_loop: frame_p50_ms=%.2f frame_p99_ms=%.2f decision_ms=%.1f stop_max_ms=%.1f "
        "runs=%d goals=p50<=10,p99<=33,decision<=50,stop<=20 %s\n",
        p50, p99, decision, stop, runs, met ? "met" : "missed");
  }
  if (soak > 0) soak_case(soak, limit);
  return 0;
}
