// Private to perception/vision/*.cpp (includes OpenCV; never include it from a public header):
// cv::Mat views of a Frame and the per-box measurements the detector and the tracker share.
// Any thread; the functions only read their arguments.
#pragma once

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <string>

#include "perception/frame.h"
#include "perception/vision/face_detector.h"
#include "perception/vision/skin_model.h"
#include "storage/events/status.h"

namespace hri::vision {

// InvalidArgument unless the frame's buffers match its camera size (depth may be empty: no
// depth sensor).
inline Status check_frame(const Frame& f) {
  const std::size_t n = static_cast<std::size_t>(f.width()) * f.height();
  if (f.width() <= 0 || f.height() <= 0 || f.bgr.size() != n * 3)
    return Status::InvalidArgument("frame " + std::to_string(f.index) + ": colour buffer has " +
                                   std::to_string(f.bgr.size()) + " bytes, expected " +
                                   std::to_string(n * 3) + " for " + std::to_string(f.width()) +
                                   "x" + std::to_string(f.height()));
  if (!f.depth_mm.empty() && f.depth_mm.size() != n)
    return Status::InvalidArgument("frame " + std::to_string(f.index) + ": depth buffer has " +
                                   std::to_string(f.depth_mm.size()) + " values, expected " +
                                   std::to_string(n));
  return Status::Ok();
}

inline cv::Rect to_rect(const FaceBox& b) {
  return {static_cast<int>(std::lround(b.x)), static_cast<int>(std::lround(b.y)),
          static_cast<int>(std::lround(b.w)), static_cast<int>(std::lround(b.h))};
}

// Intersection over the smaller box.
inline double overlap_small(const FaceBox& a, const FaceBox& b) {
  const double ix = std::max(0.0, std::min(a.x + a.w, b.x + b.w) - std::max(a.x, b.x));
  const double iy = std::max(0.0, std::min(a.y + a.h, b.y + b.h) - std::max(a.y, b.y));
  const double small = std::min(a.w * a.h, b.w * b.h);
  return small > 0 ? ix * iy / small : 0;
}

// Views without copying (read-only by convention: the Frame is immutable).
inline cv::Mat bgr_mat(const Frame& f) {
  return cv::Mat(f.height(), f.width(), CV_8UC3, const_cast<std::uint8_t*>(f.bgr.data()));
}
inline cv::Mat depth_mat(const Frame& f) {
  return cv::Mat(f.height(), f.width(), CV_16U, const_cast<std::uint16_t*>(f.depth_mm.data()));
}

// Share of skin pixels (skin.is_skin) in r (clipped to the image); 0 for an empty box.
inline double skin_fraction(const SkinModel& skin, const Frame& f, cv::Rect r) {
  r &= cv::Rect(0, 0, f.width(), f.height());
  if (r.area() <= 0) return 0;
  std::int64_t n = 0;
  const std::size_t stride = static_cast<std::size_t>(f.width()) * 3;
  for (int y = r.y; y < r.y + r.height; ++y) {
    const std::uint8_t* p = f.bgr.data() + y * stride + static_cast<std::size_t>(r.x) * 3;
    for (int x = 0; x < r.width; ++x, p += 3) n += skin.is_skin(p[0], p[1], p[2]);
  }
  return static_cast<double>(n) / r.area();
}

// The central part of r: `share` of its width and height around its centre.
inline cv::Rect inner_rect(cv::Rect r, double share) {
  const int w = std::max(1, static_cast<int>(r.width * share + 0.5));
  const int h = std::max(1, static_cast<int>(r.height * share + 0.5));
  return {r.x + (r.width - w) / 2, r.y + (r.height - h) / 2, w, h};
}

// Median of the valid (non-zero) depth readings in r, in metres; 0 when the frame has no depth
// or fewer than min_valid_share of r's pixels have a reading.
inline double median_depth_m(const Frame& f, cv::Rect r, double min_valid_share = 0.1) {
  if (f.depth_mm.empty()) return 0;
  r &= cv::Rect(0, 0, f.width(), f.height());
  if (r.area() <= 0) return 0;
  std::vector<std::uint16_t> v;
  v.reserve(static_cast<std::size_t>(r.area()));
  for (int y = r.y; y < r.y + r.height; ++y) {
    const std::uint16_t* p = f.depth_mm.data() + static_cast<std::size_t>(y) * f.width() + r.x;
    for (int x = 0; x < r.width; ++x)
      if (p[x]) v.push_back(p[x]);
  }
  if (v.empty() || static_cast<double>(v.size()) < min_valid_share * r.area()) return 0;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2] / 1000.0;
}

}  // namespace hri::vision
