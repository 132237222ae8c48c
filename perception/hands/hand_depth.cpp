// Thesis 4.2.1: the hand is the nearest band of depth with enough points (hand_depth.h).
#include "perception/hands/hand_depth.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace hri {

Result<HandDetection> detect_hand_by_depth(const Frame& frame, const HandDepthOptions& options) {
  const int width = frame.width(), height = frame.height();
  if (width <= 0 || height <= 0)
    return Status::InvalidArgument("hand by depth: frame size " + std::to_string(width) + "x" +
                                   std::to_string(height) + " is not positive");
  if (frame.depth_mm.size() != static_cast<std::size_t>(width) * height)
    return Status::InvalidArgument(
        "hand by depth: frame has " + std::to_string(frame.depth_mm.size()) +
        " depth values, its camera is " + std::to_string(width) + "x" + std::to_string(height));
  if (!(options.thickness_m > 0) || !(options.min_depth_m < options.max_depth_m) ||
      options.min_depth_m < 0 || options.min_area_m2 < 0)
    return Status::InvalidArgument(
        "hand by depth: options need thickness_m > 0, 0 <= min_depth_m < max_depth_m, "
        "min_area_m2 >= 0");

  int x0 = 0, y0 = 0, x1 = width, y1 = height;  // [x0, x1) x [y0, y1)
  if (options.roi.w > 0 && options.roi.h > 0) {
    x0 = std::max(0, static_cast<int>(std::floor(options.roi.x)));
    y0 = std::max(0, static_cast<int>(std::floor(options.roi.y)));
    x1 = std::min(width, static_cast<int>(std::ceil(options.roi.x + options.roi.w)));
    y1 = std::min(height, static_cast<int>(std::ceil(options.roi.y + options.roi.h)));
    if (x0 >= x1 || y0 >= y1)
      return Status::InvalidArgument("hand by depth: region of interest misses the " +
                                     std::to_string(width) + "x" + std::to_string(height) +
                                     " frame");
  }

  // Depths in whole millimetres, as the frame stores them; the histogram has one bin per mm.
  const int lo = static_cast<int>(std::ceil(options.min_depth_m * 1000));
  const int hi = std::min(65535, static_cast<int>(std::floor(options.max_depth_m * 1000)));
  const int t_mm = static_cast<int>(std::lround(options.thickness_m * 1000));
  HandDetection out;
  if (lo > hi) return out;
  const int bins = hi - lo + 1;
  // prefix[i] = number of points with depth < lo + i.
  std::vector<int> prefix(static_cast<std::size_t>(bins) + 1, 0);
  for (int y = y0; y < y1; ++y) {
    const std::uint16_t* row = frame.depth_mm.data() + static_cast<std::size_t>(y) * width;
    for (int x = x0; x < x1; ++x) {
      const int d = row[x];
      if (d >= lo && d <= hi) ++prefix[static_cast<std::size_t>(d - lo) + 1];
    }
  }
  for (int i = 0; i < bins; ++i) prefix[i + 1] += prefix[i];
  const auto count = [&](int from, int to) {  // points with from <= depth <= to, mm
    from = std::max(from, lo);
    to = std::min(to, hi);
    return from > to ? 0 : prefix[to - lo + 1] - prefix[from - lo];
  };
  const double fxfy = frame.camera.fx * frame.camera.fy;

  // 4.1 / 4.2: d_min, its band's count N; a band too small is S1 and is skipped as a whole.
  int d_min = lo;
  int band_n = 0;
  for (;;) {
    // The smallest depth >= d_min with a point: the first i with prefix[i+1] > prefix[d_min-lo].
    const int before = prefix[d_min - lo];
    if (before == prefix[bins]) return out;  // no points left
    const auto it = std::upper_bound(prefix.begin() + (d_min - lo) + 1, prefix.end(), before);
    d_min = lo + static_cast<int>(it - prefix.begin()) - 1;
    band_n = count(d_min, d_min + t_mm);
    const double d_m = d_min / 1000.0;
    const double need =
        std::max<double>(options.min_points, options.min_area_m2 * fxfy / (d_m * d_m));
    if (band_n >= need) break;
    ++out.rejected_bands;
    d_min += t_mm + 1;
    if (d_min > hi) return out;
  }

  // The hand's points: mean position (unprojected) and pixel box.
  const int d_max = std::min(d_min + t_mm, hi);
  double sx = 0, sy = 0, sz = 0, su = 0, sv = 0;
  int n = 0, bx0 = x1, by0 = y1, bx1 = x0 - 1, by1 = y0 - 1;
  for (int y = y0; y < y1; ++y) {
    const std::uint16_t* row = frame.depth_mm.data() + static_cast<std::size_t>(y) * width;
    for (int x = x0; x < x1; ++x) {
      const int d = row[x];
      if (d < d_min || d > d_max) continue;
      const Vec3 p = frame.camera.unproject(x, y, d / 1000.0);
      sx += p.x, sy += p.y, sz += p.z, su += x, sv += y;
      ++n;
      bx0 = std::min(bx0, x), bx1 = std::max(bx1, x);
      by0 = std::min(by0, y), by1 = std::max(by1, y);
    }
  }
  if (n != band_n)  // the histogram and this pass read the same pixels
    throw std::logic_error("hand by depth: band count mismatch");
  out.found = true;
  out.points = n;
  out.depth_m = d_min / 1000.0;
  out.camera_position = {sx / n, sy / n, sz / n};
  out.u = su / n, out.v = sv / n;
  out.box = {static_cast<double>(bx0), static_cast<double>(by0), static_cast<double>(bx1 - bx0 + 1),
             static_cast<double>(by1 - by0 + 1)};
  return out;
}

}  // namespace hri
