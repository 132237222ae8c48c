// bench_hands: cost of the two-hand particle filter (perception/hands/hand_tracker.h), one core,
// VGA simulated frames (bundled "hands_short_sleeves", rendered once before timing).
//
// Cases, median ms per frame over the frames (and the median of that over repetitions):
//   skin LUT frame  baseline: SkinModel::probability_map over the whole frame (what a per-frame
//                   colour map would cost; the tracker reads the LUT only at particle windows)
//   LK alone        baseline: cvtColor to grey + goodFeaturesToTrack (min-eigenvalue, 150
//                   corners) + calcOpticalFlowPyrLK over the whole frame
//   tracker 2x300   HandTracker::update: two filters of 300 particles, face box from the truth
// Goal: tracker <= 4 ms per frame. Flags: --frames N (default 300), --reps N (default 3).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <vector>

#include "perception/hands/hand_tracker.h"
#include "perception/source_kinds.h"
#include "perception/vision/skin_model.h"
#include "tests/bench/bench_stats.h"

namespace {

using hri::bench::Clock;

using hri::bench::median;

using hri::bench::ms_since;

}  // namespace

int main(int argc, char** argv) {
  int frames = 300, reps = 3;
  if (int rc = hri::bench::parse_frame_flags(argc, argv, "bench_hands", &frames, &reps); rc >= 0)
    return rc;
  hri::SourceOptions so;
  so.realtime = false;
  so.fast_speech = true;
  auto src = hri::open_sim_source("hands_short_sleeves", so);
  if (!src.ok()) {
    std::fprintf(stderr, "bench_hands: %s\n", src.status().to_string().c_str());
    return 1;
  }
  std::vector<hri::FramePtr> fs;
  std::vector<hri::HandTrackerInput> ins;
  for (int i = 0; i < frames + 30; ++i) {
    auto f = (*src)->next(std::chrono::milliseconds(1000));
    if (!f.ok()) break;
    const auto t = nlohmann::json::parse((*f)->truth_json);
    hri::HandTrackerInput in;
    const auto& p = t["people"][0];
    if (!p["face_box"].is_null())
      in.face = hri::PixelBox{p["face_box"][0].get<double>(), p["face_box"][1].get<double>(),
                              p["face_box"][2].get<double>(), p["face_box"][3].get<double>()};
    const auto& h = p["head"]["position"];
    in.head_camera_m =
        (*f)->camera.to_camera({h[0].get<double>(), h[1].get<double>(), h[2].get<double>()});
    fs.push_back(*f);
    ins.push_back(in);
  }
  auto skin = hri::SkinModel::builtin();
  if (!skin.ok()) return 1;
  std::vector<double> lut_r, lk_r, tr_r;
  std::vector<float> map(640 * 480);
  for (int rep = 0; rep < reps; ++rep) {
    std::vector<double> lut, lk, tr;
    for (std::size_t i = 30; i < fs.size(); ++i) {
      const hri::Frame& f = *fs[i];
      auto t0 = Clock::now();
      skin->probability_map(f.bgr.data(), f.width(), f.height(), 0, map.data());
      lut.push_back(ms_since(t0));

      const hri::Frame& pf = *fs[i - 1];
      t0 = Clock::now();
      cv::Mat a, b;
      cv::cvtColor(cv::Mat(480, 640, CV_8UC3, const_cast<std::uint8_t*>(pf.bgr.data())), a,
                   cv::COLOR_BGR2GRAY);
      cv::cvtColor(cv::Mat(480, 640, CV_8UC3, const_cast<std::uint8_t*>(f.bgr.data())), b,
                   cv::COLOR_BGR2GRAY);
      std::vector<cv::Point2f> p0, p1;
      cv::goodFeaturesToTrack(a, p0, 150, 0.01, 4, cv::noArray(), 3, false);
      std::vector<unsigned char> ok;
      std::vector<float> err;
      if (!p0.empty()) cv::calcOpticalFlowPyrLK(a, b, p0, p1, ok, err, cv::Size(15, 15), 2);
      lk.push_back(ms_since(t0));
    }
    auto tracker = hri::HandTracker::create(hri::HandTrackerOptions{}, 1);
    if (!tracker.ok()) return 1;
    for (std::size_t i = 0; i < fs.size(); ++i) {
      const auto t0 = Clock::now();
      auto r = (*tracker)->update(*fs[i], ins[i]);
      const double ms = ms_since(t0);
      if (!r.ok()) return 1;
      if (i >= 30) tr.push_back(ms);
    }
    lut_r.push_back(median(lut));
    lk_r.push_back(median(lk));
    tr_r.push_back(median(tr));
    std::printf("rep %d: skin LUT frame %.2f ms  LK alone %.2f ms  tracker 2x300 %.2f ms\n", rep,
                median(lut), median(lk), median(tr));
  }
  const double lut = median(lut_r), lk = median(lk_r), tr = median(tr_r);
  std::printf("case              median ms/frame\n");
  std::printf("skin LUT frame    %8.2f\n", lut);
  std::printf("LK alone          %8.2f\n", lk);
  std::printf("tracker 2x300     %8.2f  (goal <= 4)\n", tr);
  std::printf("bench_hands: frames=%zu tracker_ms=%.2f skin_lut_ms=%.2f lk_ms=%.2f ratio_lk=%.2f\n",
              fs.size() - 30, tr, lut, lk, lk > 0 ? tr / lk : 0.0);
  return 0;
}
