// bench_postures: cost of one posture per hand on real NTU frames (segment, forearm, rectify,
// shape, match 20 templates), thread CPU time, medians over the frames. Baselines in the same
// run: the segmentation-to-shape part alone, and OpenCV's cv::distanceTransform (DIST_L1 would
// be city-block; DIST_C 3x3 with the 3-4 mask is what we compute) against ours on one shape.
#include <algorithm>
#include <cstdio>
#include <ctime>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "perception/hands/hand_depth.h"
#include "perception/hands/postures.h"
#include "perception/vision/ntu_dataset.h"
#include "tests/bench/bench_stats.h"

using namespace hri;

namespace {
using hri::bench::cpu_ms;
using hri::bench::median;
}  // namespace

int main() {
  cv::setNumThreads(1);
  const std::string root = HRI_SOURCE_DIR "/../shared/data/ntu-kinect-hand-gestures";
  auto cases = list_ntu_cases(root);
  if (!cases.ok()) {
    std::printf("bench_postures: skipped, no NTU data (%s)\n", cases.status().message().c_str());
    return 0;
  }
  std::vector<Frame> frames;
  std::vector<HandObservation> hands;
  std::vector<PostureTemplate> templates;
  for (std::size_t i = 0; i < cases->size() && frames.size() < 60; i += 5) {
    auto f = load_ntu_frame((*cases)[i]);
    if (!f.ok()) continue;
    auto h = detect_hand_by_depth(*f);
    if (!h.ok() || !h->found) continue;
    frames.push_back(std::move(*f));
    hands.push_back({h->u, h->v, h->depth_m});
  }
  for (std::size_t i = 0; i < frames.size() && templates.size() < 20; i += 3) {
    auto t = make_posture_template(frames[i], hands[i], "t" + std::to_string(i), "", "");
    if (t.ok()) templates.push_back(*t);
  }
  PostureRecognizer rec;
  if (!rec.set_templates(templates).ok() || templates.size() < 20) {
    std::printf("bench_postures: could not make 20 templates\n");
    return 1;
  }
  std::vector<double> full, shape_only, ours_dt, cv_dt;
  std::vector<std::uint8_t> edges;
  for (int rep = 0; rep < 3; ++rep)
    for (std::size_t i = 0; i < frames.size(); ++i) {
      double t0 = cpu_ms();
      auto r = rec.recognize(frames[i], hands[i]);
      full.push_back(cpu_ms() - t0);
      t0 = cpu_ms();
      auto s = extract_posture_shape(frames[i], hands[i]);
      shape_only.push_back(cpu_ms() - t0);
      if (s.ok() && s->found) edges = s->shape.edges;
      if (!r.ok()) return 1;
    }
  cv::Mat inv(kPostureHeight, kPostureWidth, CV_8U);
  for (int i = 0; i < kPostureWidth * kPostureHeight; ++i) inv.data[i] = edges[i] ? 0 : 255;
  for (int k = 0; k < 200; ++k) {
    double t0 = cpu_ms();
    auto d = distance_transform_34(edges, kPostureWidth, kPostureHeight);
    ours_dt.push_back(cpu_ms() - t0);
    cv::Mat out;
    t0 = cpu_ms();
    cv::distanceTransform(inv, out, cv::DIST_C, 3, CV_32F);  // 3x3 chamfer mask
    cv_dt.push_back(cpu_ms() - t0);
  }
  std::printf("bench_postures: %zu NTU frames x3, 20 templates, one thread\n", frames.size());
  std::printf("  posture per hand (segment..match 20)  median %.3f ms\n", median(full));
  std::printf("  segmentation..shape alone (baseline)   median %.3f ms  (matching adds %.3f)\n",
              median(shape_only), median(full) - median(shape_only));
  std::printf("  3-4 DT 96x128 ours                     median %.4f ms\n", median(ours_dt));
  std::printf("  cv::distanceTransform 3x3 (baseline)   median %.4f ms  ratio ours/cv %.2f\n",
              median(cv_dt), median(ours_dt) / std::max(1e-9, median(cv_dt)));
  std::printf(
      "bench_postures: posture_ms=%.3f baseline_shape_ms=%.3f dt_ms=%.4f cv_dt_ms=%.4f "
      "ratio_dt=%.2f\n",
      median(full), median(shape_only), median(ours_dt), median(cv_dt),
      median(ours_dt) / std::max(1e-9, median(cv_dt)));
  return 0;
}
