#include "perception/vision/depth_heads.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <opencv2/imgproc.hpp>

namespace hri {

namespace {

double median_of(std::vector<std::uint16_t>& v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2] / 1000.0;
}

}  // namespace

std::vector<DepthHead> find_depth_heads(const Frame& f, const DepthHeadOptions& o) {
  std::vector<DepthHead> found;
  const int w = f.width(), h = f.height();
  if (f.depth_mm.size() != static_cast<std::size_t>(w) * h || o.grid < 1) return found;
  const int g = o.grid, gw = w / g, gh = h / g;
  // The sampled depth (mm) and, per slice, its mask.
  cv::Mat d(gh, gw, CV_16U);
  for (int y = 0; y < gh; ++y) {
    const std::uint16_t* src = f.depth_mm.data() + static_cast<std::size_t>(y * g + g / 2) * w;
    std::uint16_t* dst = d.ptr<std::uint16_t>(y);
    for (int x = 0; x < gw; ++x) dst[x] = src[x * g + g / 2];
  }
  const double fx = f.camera.fx / g, fy = f.camera.fy / g;  // focal lengths in grid cells
  struct Scored {
    DepthHead head;
    double off_centre;  // |depth - slice centre|, metres
  };
  std::vector<Scored> all;
  cv::Mat in_slice, nearer, joined, labels, stats, centroids;
  const cv::Mat close_kernel = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3));
  for (double near = o.min_depth_m - o.slice_m / 2; near + o.slice_m / 2 <= o.max_depth_m;
       near += o.slice_step_m) {
    const double far = near + o.slice_m, centre = near + o.slice_m / 2;
    const int lo = std::max(1, static_cast<int>(near * 1000)), hi = static_cast<int>(far * 1000);
    cv::inRange(d, cv::Scalar(lo), cv::Scalar(hi), in_slice);
    // A silhouette holds at least a head and shoulders: ~0.3 x 0.3 m, half filled.
    const double cells_per_m = fx / centre;
    const int min_area = std::max(6, static_cast<int>(0.5 * 0.3 * 0.3 * cells_per_m * cells_per_m));
    if (cv::countNonZero(in_slice) < min_area) continue;  // no silhouette can be in this slice
    // Whatever is in front of the slice (a hand, an arm across the neck) may hide part of a
    // silhouette without cutting it: such samples join regions but are never measured.
    cv::inRange(d, cv::Scalar(1), cv::Scalar(lo - 1), nearer);
    cv::bitwise_or(in_slice, nearer, joined);
    cv::morphologyEx(joined, joined, cv::MORPH_CLOSE, close_kernel);
    const int n = cv::connectedComponentsWithStats(joined, labels, stats, centroids, 8, CV_32S);
    std::vector<int> area(static_cast<std::size_t>(n), 0);  // in-slice samples per region
    for (int y = 0; y < gh; ++y) {
      const int* lab = labels.ptr<int>(y);
      const std::uint8_t* in = in_slice.ptr<std::uint8_t>(y);
      for (int x = 0; x < gw; ++x)
        if (in[x]) area[lab[x]]++;
    }
    for (int l = 1; l < n; ++l) {
      if (area[l] < min_area) continue;
      const int left = stats.at<int>(l, cv::CC_STAT_LEFT);
      const int width = stats.at<int>(l, cv::CC_STAT_WIDTH);
      const int top_row = stats.at<int>(l, cv::CC_STAT_TOP);
      const int bottom_row = top_row + stats.at<int>(l, cv::CC_STAT_HEIGHT);
      // A sample of this silhouette in the slice (measured) or in front of it (passable).
      auto member = [&](int x, int y) {
        return x >= 0 && y >= 0 && x < gw && y < gh && labels.at<int>(y, x) == l &&
               in_slice.at<std::uint8_t>(y, x);
      };
      auto hidden = [&](int x, int y) {
        return x >= 0 && y >= 0 && x < gw && y < gh && labels.at<int>(y, x) == l &&
               !in_slice.at<std::uint8_t>(y, x);
      };
      std::vector<int> top(static_cast<std::size_t>(width), INT_MAX);
      for (int y = top_row; y < bottom_row; ++y)
        for (int x = left; x < left + width; ++x)
          if (top[x - left] == INT_MAX && member(x, y)) top[x - left] = y;
      const int half = std::max(1, static_cast<int>(0.5 * 0.18 * cells_per_m));
      for (int i = 0; i < width; ++i) {
        if (top[i] == INT_MAX || top[i] == 0) continue;
        bool peak = true;
        int plateau_end = i;
        for (int k = std::max(0, i - half); k <= std::min(width - 1, i + half) && peak; ++k)
          peak = top[k] >= top[i];
        if (!peak) continue;
        // One candidate per plateau: its middle column; skip the plateau's other columns.
        while (plateau_end + 1 < width && top[plateau_end + 1] == top[i]) ++plateau_end;
        if (i > 0 && top[i - 1] == top[i]) continue;
        const int xc = left + (i + plateau_end) / 2, yt = top[i];
        i = plateau_end;
        // The head's depth: the silhouette's samples in its rows, around its column.
        std::vector<std::uint16_t> zs;
        const int rows = std::max(2, static_cast<int>(o.head_height_m * fy / centre));
        for (int y = yt; y < std::min(gh, yt + rows); ++y)
          for (int x = std::max(0, xc - half); x <= std::min(gw - 1, xc + half); ++x)
            if (member(x, y)) zs.push_back(d.at<std::uint16_t>(y, x));
        const double z = median_of(zs);
        if (z < o.min_depth_m || z > o.max_depth_m) continue;
        const double cpm = fx / z;  // grid cells per metre at the head
        // Width half a head below the top: join the row's members across small gaps.
        const int ym = yt + static_cast<int>(0.5 * o.head_height_m * fy / z + 0.5);
        const int gap = std::max(1, static_cast<int>(o.max_gap_m * cpm + 0.5));
        int seed = -1;
        for (int k = 0; k <= half && seed < 0; ++k) {
          if (member(xc - k, ym) || hidden(xc - k, ym))
            seed = xc - k;
          else if (member(xc + k, ym) || hidden(xc + k, ym))
            seed = xc + k;
        }
        if (seed < 0) continue;
        // a..b: the head's own samples; ra..rb: the run including what hides part of it.
        int a = INT_MAX, b = INT_MIN, ra = seed, rb = seed;
        for (int step : {-1, 1})
          for (int x = seed, miss = 0; x >= 0 && x < gw && miss <= gap; x += step) {
            const bool in = member(x, ym), behind = !in && hidden(x, ym);
            if (in) {
              a = std::min(a, x);
              b = std::max(b, x);
            }
            if (in || behind) {
              ra = std::min(ra, x);
              rb = std::max(rb, x);
              miss = 0;
            } else {
              ++miss;
            }
          }
        if (a > b) continue;
        // The outline at mid-height must be the head's own on at least one side (a hand may hide
        // the other): a strip of wall between two nearer things is not a head.
        if (a - ra > gap && rb - b > gap) continue;
        // Where something nearer hides one side, the head's width is only bounded: at least what
        // is visible, at most the run including what hides it; its centre is then taken a
        // typical head's half width (typical_head_m) in from the visible side.
        const bool hidden_left = a - ra > gap, hidden_right = rb - b > gap;
        const double head_m = (b - a + 1) / cpm, run_m = (rb - ra + 1) / cpm;
        const bool occluded = hidden_left || hidden_right;
        if (head_m > o.max_head_width_m || (occluded ? run_m : head_m) < o.min_head_width_m)
          continue;
        const double width_cells = std::min<double>(
            rb - ra + 1, std::max<double>(b - a + 1, occluded ? o.typical_head_m * cpm : 0));
        const double hc = hidden_right  ? a + (width_cells - 1) / 2.0
                          : hidden_left ? b - (width_cells - 1) / 2.0
                                        : (a + b) / 2.0;
        // Shoulders: the silhouette's span lower down, within a window around the head.
        const int ys = yt + static_cast<int>(o.shoulder_drop_m * fy / z + 0.5);
        if (ys >= gh) continue;  // cannot tell a head from a raised forearm
        const int win = static_cast<int>(o.shoulder_window_m * cpm + 0.5);
        int sa = INT_MAX, sb = INT_MIN;
        for (int x = std::max(0, static_cast<int>(hc) - win);
             x <= std::min(gw - 1, static_cast<int>(hc) + win); ++x)
          if (member(x, ys)) {
            sa = std::min(sa, x);
            sb = std::max(sb, x);
          }
        if (sa > sb) continue;
        const double shoulder_m = (sb - sa + 1) / cpm;
        if (shoulder_m < o.shoulder_ratio * width_cells / cpm || shoulder_m < o.min_shoulder_m)
          continue;
        DepthHead head;
        head.top_u = (hc + 0.5) * g;
        head.top_v = yt * g;
        head.width_px = width_cells * g;
        head.depth_m = z;
        head.width_m = width_cells / cpm;
        head.shoulder_m = shoulder_m;
        head.slice_near_m = near;
        all.push_back({head, std::abs(z - centre)});
      }
    }
  }
  std::stable_sort(all.begin(), all.end(),
                   [](const Scored& a, const Scored& b) { return a.off_centre < b.off_centre; });
  for (const auto& s : all) {
    const Vec3 p = f.camera.unproject(s.head.top_u, s.head.top_v, s.head.depth_m);
    bool same = false;
    for (const auto& k : found)
      same = same || norm(p - f.camera.unproject(k.top_u, k.top_v, k.depth_m)) < o.same_head_m;
    if (!same) found.push_back(s.head);
  }
  std::sort(found.begin(), found.end(),
            [](const DepthHead& a, const DepthHead& b) { return a.depth_m < b.depth_m; });
  return found;
}

}  // namespace hri
