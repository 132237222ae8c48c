// bench_sim: how fast the simulated scene renders (perception/sim), one core, 640x480.
//
// Times SimSource::next() (script step, ray-cast render, sensor model, truth JSON) frame by
// frame, unpaced, and prints the median per frame and the frames per second for:
//   alloc+clear   the baseline: allocating one frame's colour and depth buffers and writing
//                 every byte of them
//   empty room    a scenario with nobody in it (static scene copy + sensor model + truth)
//   one person    bundled "demo" while the person is in view (waving, pointing, standing)
//   two people    bundled "two_people" while both are in view
// Goal: one person >= 60 fps. Flags: --frames N (per case, default 300), --reps N (default 3).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <string>
#include <vector>

#include "perception/frame.h"
#include "perception/sim/sim_source.h"
#include "tests/bench/bench_stats.h"

namespace {

using hri::bench::Clock;

using hri::bench::median;

struct Case {
  std::string name;
  std::vector<double> per_rep_ms;  // median per frame of each repetition
};

// Runs `frames` timed calls of `step` after `skip` untimed ones; returns the median in ms.
double time_frames(const std::function<void()>& step, int skip, int frames) {
  for (int i = 0; i < skip; ++i) step();
  std::vector<double> ms;
  ms.reserve(frames);
  for (int i = 0; i < frames; ++i) {
    const auto t0 = Clock::now();
    step();
    ms.push_back(hri::bench::ms_since(t0));
  }
  return median(ms);
}

std::unique_ptr<hri::sim::SimSource> open(const std::string& name, bool loop) {
  hri::SourceOptions o;
  o.realtime = false;
  o.fast_speech = true;
  o.loop = loop;
  auto s = hri::sim::open_sim(name, o);
  if (!s.ok()) {
    std::fprintf(stderr, "bench_sim: %s\n", s.status().to_string().c_str());
    std::exit(1);
  }
  return std::move(s).value();
}

}  // namespace

int main(int argc, char** argv) {
  int frames = 300, reps = 3;
  if (int rc = hri::bench::parse_frame_flags(argc, argv, "bench_sim", &frames, &reps); rc >= 0)
    return rc;
  std::vector<Case> cases = {
      {"alloc+clear", {}}, {"empty room", {}}, {"one person", {}}, {"two people", {}}};
  // The empty room: the demo's room and camera with nobody in it.
  auto empty_scenario = hri::sim::load_scenario("demo");
  if (!empty_scenario.ok()) return 1;
  empty_scenario->people.clear();
  empty_scenario->script.clear();
  for (int r = 0; r < reps; ++r) {
    const hri::CameraModel cam;
    cases[0].per_rep_ms.push_back(time_frames(
        [&] {
          auto f = std::make_shared<hri::Frame>(hri::blank_frame(cam));
          // Touch every page (a fresh zeroed allocation is otherwise mapped lazily).
          std::fill(f->bgr.begin(), f->bgr.end(), std::uint8_t{1});
          std::fill(f->depth_mm.begin(), f->depth_mm.end(), std::uint16_t{1});
          if (f->bgr[f->bgr.size() / 2] != 1) std::abort();
        },
        5, frames));
    hri::SourceOptions o;
    o.realtime = false;
    o.loop = true;
    hri::sim::SimSource empty(*empty_scenario, o, "sim:empty");
    cases[1].per_rep_ms.push_back(
        time_frames([&] { (void)empty.next(std::chrono::milliseconds(100)); }, 5, frames));
    // Demo: the person is in view from about 4 s to 33 s.
    auto demo = open("demo", true);
    cases[2].per_rep_ms.push_back(time_frames(
        [&] { (void)demo->next(std::chrono::milliseconds(100)); }, 120, std::min(frames, 870)));
    auto two = open("two_people", true);
    cases[3].per_rep_ms.push_back(time_frames(
        [&] { (void)two->next(std::chrono::milliseconds(100)); }, 90, std::min(frames, 380)));
  }
  std::printf("%-12s %12s %18s %10s %12s\n", "case", "median ms", "[min..max]", "fps",
              "x baseline");
  const double base = median(cases[0].per_rep_ms);
  for (const Case& c : cases) {
    const double m = median(c.per_rep_ms);
    const auto [lo, hi] = std::minmax_element(c.per_rep_ms.begin(), c.per_rep_ms.end());
    std::printf("%-12s %12.3f   [%6.3f..%6.3f] %10.1f %12.1f\n", c.name.c_str(), m, *lo, *hi,
                1000.0 / m, m / base);
  }
  for (const Case& c : cases) {
    const double m = median(c.per_rep_ms);
    std::string key = c.name;
    std::replace(key.begin(), key.end(), ' ', '_');
    std::printf(
        "bench_sim: case=%s median_ms=%.3f fps=%.1f ratio_to_alloc=%.2f ratio_to_empty_room=%.2f\n",
        key.c_str(), m, 1000.0 / m, m / base, m / median(cases[1].per_rep_ms));
  }
  return 0;
}
