// Helpers shared by the vision tests: real NTU frames, and scenes made from them (a person seen
// from behind).
#pragma once

#include <catch2/catch.hpp>
#include <filesystem>
#include <opencv2/imgproc.hpp>
#include <string>

#include "perception/vision/depth_heads.h"
#include "perception/vision/ntu_dataset.h"

namespace hri::test {

inline const std::string kNtu = HRI_SOURCE_DIR "/../shared/data/ntu-kinect-hand-gestures";

inline bool have_ntu() {
  if (std::filesystem::exists(kNtu + "/Image")) return true;
  WARN("skipped: " << kNtu << " is absent (../shared/data not installed)");
  return false;
}

// "P1/G1/1" as a registered Frame.
inline Frame ntu(const std::string& rel) {
  NtuCase c;
  c.image_path = kNtu + "/Image/" + rel + ".jpg";
  c.depth_path = kNtu + "/Depth/" + rel + ".txt.gz";
  auto f = load_ntu_frame(c);
  REQUIRE(f.ok());
  return std::move(f.value());
}

// The person seen from behind: every pixel of the head (from its top down to the shoulders, at
// the head's depth or without a reading, within 0.15 m of its centre) takes the colour of the hair
// at the top of the head, with the image's own texture kept (the grey level's deviation from its
// local mean is added back, so the cascades see hair-like texture, not a flat patch). REQUIREs a
// depth head in the frame.
inline Frame back_of_head(const Frame& f) {
  const auto heads = find_depth_heads(f);
  REQUIRE_FALSE(heads.empty());
  const DepthHead& h = heads.front();
  const double px_per_m = f.camera.fx / h.depth_m;
  const int x0 = static_cast<int>(h.top_u - 0.15 * px_per_m);
  const int x1 = static_cast<int>(h.top_u + 0.15 * px_per_m);
  const int y0 = static_cast<int>(h.top_v), y1 = static_cast<int>(h.top_v + 0.27 * px_per_m);
  // The hair colour: the median of each channel over the top 0.03 m of the head.
  std::vector<int> ch[3];
  for (int y = y0; y < y0 + static_cast<int>(0.03 * px_per_m); ++y)
    for (int x = static_cast<int>(h.top_u - 0.04 * px_per_m);
         x <= static_cast<int>(h.top_u + 0.04 * px_per_m); ++x)
      for (int k = 0; k < 3; ++k)
        ch[k].push_back(f.bgr[(static_cast<std::size_t>(y) * f.width() + x) * 3 + k]);
  int hair[3];
  for (int k = 0; k < 3; ++k) {
    REQUIRE_FALSE(ch[k].empty());
    std::nth_element(ch[k].begin(), ch[k].begin() + ch[k].size() / 2, ch[k].end());
    hair[k] = ch[k][ch[k].size() / 2];
  }
  cv::Mat grey, local;
  cv::cvtColor(cv::Mat(f.height(), f.width(), CV_8UC3, const_cast<std::uint8_t*>(f.bgr.data())),
               grey, cv::COLOR_BGR2GRAY);
  cv::blur(grey, local, cv::Size(7, 7));
  Frame g = f;
  const int z_mm = static_cast<int>(h.depth_m * 1000);
  for (int y = std::max(0, y0); y < std::min(f.height(), y1); ++y)
    for (int x = std::max(0, x0); x <= std::min(f.width() - 1, x1); ++x) {
      const int d = f.depth_at(x, y);
      if (d && std::abs(d - z_mm) > 150) continue;  // not the head (no reading: the head's hole)
      std::uint8_t* p = g.bgr.data() + (static_cast<std::size_t>(y) * f.width() + x) * 3;
      const int texture = grey.at<std::uint8_t>(y, x) - local.at<std::uint8_t>(y, x);
      for (int k = 0; k < 3; ++k)
        p[k] = static_cast<std::uint8_t>(std::clamp(hair[k] + texture, 0, 255));
    }
  return g;
}

}  // namespace hri::test
