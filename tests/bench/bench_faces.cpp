// bench_faces: cost of face detection (refined = cascades + depth heads; the cascades alone; the
// depth heads alone; the raw alt2 cascade as the baseline) and of
// one CAMSHIFT tracking step, on real NTU Kinect frames, on one core (OpenCV threads off; times
// are thread CPU time, so other load on a shared machine does not inflate them much).
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "perception/vision/depth_heads.h"
#include "perception/vision/face_detector.h"
#include "perception/vision/face_tracker.h"
#include "perception/vision/ntu_dataset.h"
#include "tests/bench/bench_util.h"

using namespace hri;

namespace {

using hri::bench::cpu_ms;

Frame shifted(const Frame& f, int dx, int i) {
  Frame g = f;
  g.index = i;
  g.time_us = static_cast<std::int64_t>(i) * 33'333;
  const cv::Mat m = (cv::Mat_<double>(2, 3) << 1, 0, dx, 0, 1, 0);
  cv::Mat src(f.height(), f.width(), CV_8UC3, const_cast<std::uint8_t*>(f.bgr.data()));
  cv::Mat dst(g.height(), g.width(), CV_8UC3, g.bgr.data());
  cv::warpAffine(src, dst, m, dst.size(), cv::INTER_NEAREST, cv::BORDER_REPLICATE);
  cv::Mat ds(f.height(), f.width(), CV_16U, const_cast<std::uint16_t*>(f.depth_mm.data()));
  cv::Mat dd(g.height(), g.width(), CV_16U, g.depth_mm.data());
  cv::warpAffine(ds, dd, m, dd.size(), cv::INTER_NEAREST, cv::BORDER_REPLICATE);
  return g;
}

}  // namespace

int main(int argc, char** argv) {
  const bool quick = argc > 1 && std::string(argv[1]) == "--quick";
  const std::string root = HRI_SOURCE_DIR "/../shared/data/ntu-kinect-hand-gestures";
  if (!std::filesystem::exists(root + "/Image")) {
    std::printf("bench_faces: skipped, %s is absent\n", root.c_str());
    return 0;
  }
  cv::setNumThreads(1);
  auto cases = list_ntu_cases(root);
  if (!cases.ok()) {
    std::fprintf(stderr, "bench_faces: %s\n", cases.status().to_string().c_str());
    return 1;
  }
  const std::size_t step = quick ? 40 : 8;  // 10 or 50 frames spread over P1-P4
  std::vector<Frame> frames;
  for (std::size_t i = 0; i < cases->size(); i += step) {
    auto f = load_ntu_frame((*cases)[i]);
    if (!f.ok()) {
      std::fprintf(stderr, "bench_faces: %s\n", f.status().to_string().c_str());
      return 1;
    }
    frames.push_back(std::move(f.value()));
  }
  FaceDetectorOptions raw_options, cascade_options;
  raw_options.refine = false;
  cascade_options.depth_heads = false;
  auto refined = FaceDetector::create();
  auto raw = FaceDetector::create(raw_options);
  auto cascades = FaceDetector::create(cascade_options);
  if (!refined.ok() || !raw.ok() || !cascades.ok()) {
    std::fprintf(stderr, "bench_faces: cannot create the detectors\n");
    return 1;
  }
  std::vector<double> t_refined, t_raw, t_cascades, t_heads, t_track;
  const int reps = quick ? 1 : 3;
  for (int r = 0; r < reps; ++r)
    for (const Frame& f : frames) {  // interleaved, so both see the same machine
      double t0 = cpu_ms();
      (void)(*refined)->detect(f);
      t_refined.push_back(cpu_ms() - t0);
      t0 = cpu_ms();
      (void)(*cascades)->detect(f);
      t_cascades.push_back(cpu_ms() - t0);
      t0 = cpu_ms();
      (void)find_depth_heads(f);
      t_heads.push_back(cpu_ms() - t0);
      t0 = cpu_ms();
      (void)(*raw)->detect(f);
      t_raw.push_back(cpu_ms() - t0);
    }
  // Tracking: each frame becomes a 30-frame sequence moving 2 px per frame; only the frames where
  // the detector did not run are CAMSHIFT steps.
  FaceTrackerOptions topt;
  topt.redetect_frames = 0;
  topt.redetect_seconds = 100;  // no periodic detection inside the sequence
  int tracked_sequences = 0;
  for (const Frame& f : frames) {
    auto tracker = FaceTracker::create(topt);
    if (!tracker.ok()) return 1;
    auto first = (*tracker)->process(shifted(f, 0, 0));
    if (!first.ok() || first->empty()) continue;
    ++tracked_sequences;
    for (int i = 1; i < 30; ++i) {
      const Frame g = shifted(f, 2 * i, i);
      const double t0 = cpu_ms();
      auto obs = (*tracker)->process(g);
      const double ms = cpu_ms() - t0;
      if (obs.ok() && !(*tracker)->last_frame_detected()) t_track.push_back(ms);
    }
  }
  const double med_refined = bench::median(t_refined), med_raw = bench::median(t_raw);
  const double med_track = bench::median(t_track);
  std::printf("frames=%zu reps=%d (thread CPU time, OpenCV threads=1)\n", frames.size(), reps);
  std::printf("  %-28s median %7.2f ms  p90 %7.2f ms\n", "detect refined", med_refined,
              bench::percentile(t_refined, 90));
  std::printf("  %-28s median %7.2f ms  p90 %7.2f ms\n", "detect cascades only",
              bench::median(t_cascades), bench::percentile(t_cascades, 90));
  std::printf("  %-28s median %7.2f ms  p90 %7.2f ms\n", "find_depth_heads alone",
              bench::median(t_heads), bench::percentile(t_heads, 90));
  std::printf("  %-28s median %7.2f ms  p90 %7.2f ms\n", "detect raw alt2 (baseline)", med_raw,
              bench::percentile(t_raw, 90));
  std::printf("  %-28s median %7.2f ms  p90 %7.2f ms  (%zu steps, %d sequences)\n",
              "track (CAMSHIFT step)", med_track, bench::percentile(t_track, 90), t_track.size(),
              tracked_sequences);
  std::printf("bench_faces: detect_ms=%.2f raw_ms=%.2f ratio=%.2f track_ms=%.2f\n", med_refined,
              med_raw, med_raw > 0 ? med_refined / med_raw : 0.0, med_track);
  return 0;
}
