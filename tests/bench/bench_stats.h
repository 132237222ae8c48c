// Timing and statistics helpers every benchmark uses (no library beyond the standard one, so
// the perception benchmarks include it without the API's): percentiles and medians, elapsed
// milliseconds (wall and this thread's CPU), and the --frames/--reps/--quick flags of the frame
// benchmarks.
#pragma once

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <vector>

namespace hri::bench {

using Clock = std::chrono::steady_clock;

// The p-th percentile (nearest rank); 0 for no values.
inline double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  size_t i = static_cast<size_t>(p / 100.0 * static_cast<double>(v.size() - 1) + 0.5);
  return v[std::min(i, v.size() - 1)];
}
inline double median(std::vector<double> v) { return percentile(std::move(v), 50); }

// Slope of y over x by least squares; 0 for fewer than two points or no spread in x.
inline double ls_slope(const std::vector<double>& x, const std::vector<double>& y) {
  const size_t n = std::min(x.size(), y.size());
  if (n < 2) return 0;
  double mx = 0, my = 0;
  for (size_t i = 0; i < n; ++i) mx += x[i] / n, my += y[i] / n;
  double sxy = 0, sxx = 0;
  for (size_t i = 0; i < n; ++i) sxy += (x[i] - mx) * (y[i] - my), sxx += (x[i] - mx) * (x[i] - mx);
  return sxx > 0 ? sxy / sxx : 0;
}

// Theil-Sen slope: the median of the slopes between every pair of points (robust to a few
// outliers, such as one sample taken while a burst was in flight); 0 for fewer than two points.
inline double theil_sen_slope(const std::vector<double>& x, const std::vector<double>& y) {
  const size_t n = std::min(x.size(), y.size());
  std::vector<double> slopes;
  for (size_t i = 0; i < n; ++i)
    for (size_t j = i + 1; j < n; ++j)
      if (x[j] != x[i]) slopes.push_back((y[j] - y[i]) / (x[j] - x[i]));
  if (slopes.empty()) return 0;
  std::sort(slopes.begin(), slopes.end());
  const size_t m = slopes.size();
  return m % 2 ? slopes[m / 2] : (slopes[m / 2 - 1] + slopes[m / 2]) / 2;
}

inline double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

// This thread's CPU time in milliseconds (immune to the other core's load).
inline double cpu_ms() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) * 1e3 + static_cast<double>(t.tv_nsec) / 1e6;
}

// Reads `--frames N`, `--reps N` and `--quick` (60 frames, 1 rep) into *frames and *reps.
// Returns -1 to go on, else the exit code (usage printed: 0 for --help, 2 for anything else).
inline int parse_frame_flags(int argc, char** argv, const char* name, int* frames, int* reps) {
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--frames") && i + 1 < argc) {
      *frames = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--reps") && i + 1 < argc) {
      *reps = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "--quick")) {
      *frames = 60, *reps = 1;
    } else {
      std::printf("usage: %s [--frames N] [--reps N] [--quick]\n", name);
      return std::strcmp(argv[i], "--help") ? 2 : 0;
    }
  }
  return -1;
}

}  // namespace hri::bench
