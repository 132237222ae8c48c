// bench_motion: cost of one push into the FSM motion recogniser
// (perception/hands/motion_gestures.h) for 5 and 50 definitions x 2 hands, against a baseline in
// the same run that only computes the normalised distance of the position to every state of every
// definition.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

#include "perception/hands/motion_gestures.h"
#include "tests/bench/bench_stats.h"

using namespace hri;

namespace {

using hri::bench::median;

std::vector<TimedPosition> track(int n) {
  std::vector<TimedPosition> t;
  for (int i = 0; i < n; ++i) {  // rest, wave, rest, pick up ... repeating every 6 s
    const double s = (i % 180) / 30.0;
    Vec3 p{0.1, 1.2, -2.0};
    if (s > 1 && s < 3) p.x += 0.12 * std::sin(2 * M_PI * (s - 1) / 0.8);
    if (s > 4 && s < 5) p.y += 0.4 * (s - 4);
    if (s >= 5) p.y += 0.4;
    t.push_back({static_cast<std::int64_t>(i) * 33333, p});
  }
  return t;
}

}  // namespace

int main() {
  const auto positions = track(30 * 600);  // 10 minutes at 30 fps
  for (int copies : {1, 10}) {
    std::vector<GestureDefinition> defs;
    for (int c = 0; c < copies; ++c)
      for (auto d : builtin_gesture_definitions()) {
        d.name += c ? "_" + std::to_string(c) : "";
        defs.push_back(d);
      }
    // The built-in file has 6 definitions (two wave variants); 5 and 50 are asked for.
    defs.resize(copies == 1 ? 5 : 50, defs.back());
    std::vector<double> fsm, base;
    double sink = 0;
    for (int rep = 0; rep < 5; ++rep) {
      MotionGestureRecognizer left(HandSide::kLeft), right(HandSide::kRight);
      if (!left.set_definitions(defs).ok() || !right.set_definitions(defs).ok()) return 1;
      auto t0 = std::chrono::steady_clock::now();
      int found = 0;
      for (const auto& p : positions) {
        found += left.push(p.time_us, p.position_m, true).has_value();
        found += right.push(p.time_us, p.position_m, true).has_value();
      }
      auto t1 = std::chrono::steady_clock::now();
      for (const auto& p : positions)
        for (int hand = 0; hand < 2; ++hand)
          for (const auto& d : defs)
            for (const auto& s : d.states) {
              const Vec3 q = p.position_m - s.centre_m;
              sink += (q.x * q.x) / (s.threshold_m.x * s.threshold_m.x) +
                          (q.y * q.y) / (s.threshold_m.y * s.threshold_m.y) +
                          (q.z * q.z) / (s.threshold_m.z * s.threshold_m.z) <
                      1.0;
            }
      auto t2 = std::chrono::steady_clock::now();
      const double pushes = 2.0 * positions.size();
      fsm.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count() / pushes);
      base.push_back(std::chrono::duration<double, std::micro>(t2 - t1).count() / pushes);
      sink += found;
    }
    std::printf(
        "bench_motion: definitions=%zu hands=2 us_per_push=%.3f pushes_per_s=%.0f "
        "baseline_us=%.4f ratio=%.1f (sink %g)\n",
        defs.size(), median(fsm), 1e6 / median(fsm), median(base), median(fsm) / median(base),
        sink > 0 ? 1.0 : 0.0);
  }
  return 0;
}
