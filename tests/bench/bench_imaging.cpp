// bench_imaging: what one 640x480 Kinect frame costs on one core, against the 33.3 ms a 30 fps
// stream allows.
//
// A synthetic scene in raw disparity (a wall at ~3.1 m, a floor, a person-sized box at 1.5 m,
// ±1 unit of noise, 3 % of pixels without a reading) goes through each step many times:
//   memcpy depth        copying the 600 KB depth image: the floor under any per-pixel pass
//   raw->mm             kinect_raw_to_mm through the 2048-entry table
//   raw->mm+register    DepthRegistration::apply_raw (conversion, registration, hole filling)
//   frame assembly      what the fakenect/kinect reader thread does per frame: the above plus
//                       RGB → BGR and the Frame's buffers
//   median 3x3 / 5x5    median_filter_depth
//   jump-edge           jump_edge_filter (85°) on the median-filtered image
//   clean_depth         range + median 3x3 + jump-edge, the default chain
// Then end to end: a 30 fps fakenect dump replayed through the real library and capture child,
// reporting the delivered frame rate and the CPU the parent and the child spent per frame.
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "perception/imaging.h"
#include "perception/source_kinds.h"
#include "tests/bench/bench_stats.h"
#include "tests/perception/sources/fakenect_dump.h"
#include "tests/test_util.h"

namespace hri::bench {
namespace {

constexpr char kUsage[] =
    "usage: bench_imaging [--quick] [--reps N] [--frames N]\n"
    "  --reps N     repetitions of each step (default 200; the median is reported)\n"
    "  --frames N   frames in the end-to-end fakenect replay (default 90, at 30 fps)\n"
    "  --quick      20 repetitions, 30 frames\n";

constexpr int W = 640, H = 480;

using hri::bench::median;

std::vector<std::uint16_t> scene_disparity(std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<std::uint16_t> d(W * H);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      int kd = 978;                                 // wall, ~3.1 m
      if (v > 330) kd = 978 - (v - 330) / 2;        // floor coming closer
      if (u > 260 && u < 380 && v > 120) kd = 858;  // a person at 1.5 m
      kd += static_cast<int>(rng() % 3) - 1;
      if (rng() % 100 < 3) kd = kKinectNoReading;
      d[static_cast<std::size_t>(v) * W + u] = static_cast<std::uint16_t>(kd);
    }
  return d;
}

double cpu_s(int who) {
  rusage r{};
  getrusage(who, &r);
  return r.ru_utime.tv_sec + r.ru_stime.tv_sec + 1e-6 * (r.ru_utime.tv_usec + r.ru_stime.tv_usec);
}

template <typename F>
void row(const char* name, int reps, F&& f) {
  f();  // warm up
  std::vector<double> ms;
  for (int i = 0; i < reps; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  const double med = median(ms);
  std::printf("%-20s %8.3f ms  [%.3f..%.3f]  %5.1f %% of a 30 fps frame\n", name, med,
              *std::min_element(ms.begin(), ms.end()), *std::max_element(ms.begin(), ms.end()),
              100.0 * med / 33.333);
  std::string key = name;
  std::replace(key.begin(), key.end(), ' ', '_');
  std::printf("bench_imaging: step=%s median_ms=%.3f\n", key.c_str(), med);
}

int run(int reps, int frames) {
  const auto raw = scene_disparity(1);
  const auto table = kinect_depth_table();
  const CameraModel colour;
  DepthRegistration reg(kinect_ir_camera(), colour, kinect_ir_to_colour());
  std::vector<std::uint16_t> mm(W * H), registered(W * H), copy(W * H), tmp(W * H);
  std::vector<std::uint8_t> rgb = test::pattern_rgb(7);

  std::printf("%d repetitions per step, one thread\n", reps);
  row("memcpy depth", reps, [&] { std::memcpy(copy.data(), raw.data(), raw.size() * 2); });
  row("raw->mm", reps, [&] { kinect_raw_to_mm(raw.data(), raw.size(), table, mm.data()); });
  row("raw->mm+register", reps, [&] { reg.apply_raw(raw.data(), table, registered.data()); });
  row("frame assembly", reps, [&] {
    Frame f;
    f.camera = colour;
    f.depth_mm.resize(W * H);
    f.bgr.resize(W * H * 3);
    reg.apply_raw(raw.data(), table, f.depth_mm.data());
    swap_red_blue(rgb.data(), f.bgr.data(), W * H);
  });
  row("median 3x3", reps, [&] { median_filter_depth(registered.data(), tmp.data(), W, H, 3); });
  row("median 5x5", reps, [&] { median_filter_depth(registered.data(), tmp.data(), W, H, 5); });
  median_filter_depth(registered.data(), tmp.data(), W, H, 3);
  std::size_t removed = 0;
  row("jump-edge", reps, [&] { removed = jump_edge_filter(tmp.data(), copy.data(), colour); });
  std::printf("  (jump-edge removed %zu of %d points)\n", removed, W * H);
  row("clean_depth", reps, [&] {
    std::vector<std::uint16_t> d = registered;
    clean_depth(d, colour);
  });

  // End to end through the real fakenect library: paced at 30 fps as recorded, then with every
  // line at the same recorded time, so fakenect never sleeps and the pipeline runs flat out.
  int failures = 0;
  for (const bool paced : {true, false}) {
    test::TempDir dir;
    std::vector<test::DumpFrame> dump;
    for (int i = 0; i < frames; ++i)
      dump.push_back(
          {1000.0 + (paced ? i / 30.0 : 0.0), scene_disparity(10 + i), test::pattern_rgb(i)});
    test::write_dump(dir.file("dump"), dump);
    SourceOptions o;
    o.helper_binary = HRI_BINARY;
    const double parent0 = cpu_s(RUSAGE_SELF), child0 = cpu_s(RUSAGE_CHILDREN);
    const auto t0 = std::chrono::steady_clock::now();
    int got = 0;
    std::int64_t first_us = 0, last_us = 0;
    {
      auto src = open_fakenect_source(dir.file("dump"), o);
      if (!src.ok()) {
        std::fprintf(stderr, "bench_imaging: %s\n", src.status().to_string().c_str());
        return 1;
      }
      for (;;) {
        auto f = (*src)->next(std::chrono::seconds(5));
        if (!f.ok()) break;
        if (got == 0) first_us = (*f)->time_us;
        last_us = (*f)->time_us;
        ++got;
      }
    }  // the child is reaped here, so RUSAGE_CHILDREN includes it
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double parent = 1000 * (cpu_s(RUSAGE_SELF) - parent0) / std::max(got, 1);
    const double child = 1000 * (cpu_s(RUSAGE_CHILDREN) - child0) / std::max(got, 1);
    const double fps = got > 1 ? (got - 1) / ((last_us - first_us) * 1e-6) : 0;
    const char* kind = paced ? "paced_30fps" : "unpaced";
    std::printf(
        "fakenect replay (%s): %d/%d frames in %.2f s, %.1f fps by capture time; CPU per "
        "frame: parent %.2f ms (reader thread: protocol, conversion, registration), child "
        "%.2f ms\n",
        kind, got, frames, wall, fps, parent, child);
    std::printf(
        "bench_imaging: fakenect=%s frames=%d/%d fps=%.1f parent_cpu_ms_per_frame=%.2f "
        "child_cpu_ms_per_frame=%.2f\n",
        kind, got, frames, fps, parent, child);
    failures += got != frames;
  }
  return failures == 0 ? 0 : 1;
}

}  // namespace
}  // namespace hri::bench

int main(int argc, char** argv) {
  int reps = 200, frames = 90;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--quick") {
      reps = 20;
      frames = 30;
    } else if (a == "--reps" && i + 1 < argc) {
      reps = std::max(1, std::atoi(argv[++i]));
    } else if (a == "--frames" && i + 1 < argc) {
      frames = std::max(2, std::atoi(argv[++i]));
    } else {
      std::fputs(hri::bench::kUsage, a == "--help" ? stdout : stderr);
      return a == "--help" ? 0 : 2;
    }
  }
  return hri::bench::run(reps, frames);
}
