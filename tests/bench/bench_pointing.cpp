// bench_pointing: per-frame cost of the pointing stage (perception/pointing/pointing_stage.h)
// and the attention stage (perception/pointing/attention.h: the built-in head-pose estimate for
// every person, every frame; no tracker), one core, on the simulator's bundled `pointing`
// scenario. The face tracker, presence and the hands stage run first over the frames (untimed)
// and their outputs are kept, so only the two stages are timed.
//
// Cases, median CPU ms per frame (this thread's CPU time, immune to the other core's load; the
// median of that over repetitions):
//   jump-edge frame  baseline: perception/imaging.h's jump_edge_filter over the whole depth
//                    frame (what cleaning the full frame each frame would cost; the stage filters
//                    only the 5.1 window around each raised hand)
//   stage all        PointingStage::process on every frame (hands down most of the time)
//   stage pointing   the same, only the frames where a forearm cloud was fitted
//   attention all    AttentionStage::process on every frame
//   both pointing    pointing + attention on the frames with a forearm fit (the figure)
// Goal: pointing and attention <= 2 ms per frame (issue "Pointing", Speed). Flags: --frames N
// (default 1080, the whole scenario), --reps N (default 3), --quick.
#include <cstdio>
#include <map>
#include <vector>

#include "perception/hands/hands_stage.h"
#include "perception/imaging.h"
#include "perception/pointing/attention.h"
#include "perception/pointing/pointing_stage.h"
#include "perception/presence.h"
#include "perception/source_kinds.h"
#include "perception/vision/face_tracker.h"
#include "tests/bench/bench_stats.h"

int main(int argc, char** argv) {
  int frames = 1080, reps = 3;
  if (int rc = hri::bench::parse_frame_flags(argc, argv, "bench_pointing", &frames, &reps); rc >= 0)
    return rc;
  hri::SourceOptions so;
  so.realtime = false;
  so.fast_speech = true;
  auto src = hri::open_sim_source("pointing", so);
  auto faces = hri::FaceTracker::create();
  auto hands = hri::HandsStage::create(hri::HandsOptions{});
  if (!src.ok() || !faces.ok() || !hands.ok()) {
    std::fprintf(stderr, "bench_pointing: cannot set up the scenario or the stages\n");
    return 1;
  }
  hri::PresenceTracker presence;
  struct Input {
    hri::FramePtr frame;
    std::map<std::string, hri::PersonState> people;
    std::map<std::string, std::array<hri::HandState, 2>> hands;
  };
  std::vector<Input> in;
  for (int i = 0; i < frames; ++i) {
    auto f = (*src)->next(std::chrono::milliseconds(1000));
    if (!f.ok()) break;
    auto obs = (*faces)->process(**f);
    if (!obs.ok()) return 1;
    (void)presence.update(**f, *obs);
    Input x{*f, presence.people(), {}};
    (void)(*hands)->process(*f, x.people);
    x.hands = (*hands)->latest_hands();
    in.push_back(std::move(x));
  }
  std::vector<double> edge_r, all_r, pt_r, att_r, both_r;
  std::size_t pointing_frames = 0, vectors = 0, attention_vectors = 0, head_estimates = 0;
  std::vector<std::uint16_t> out(640 * 480);
  for (int rep = 0; rep < reps; ++rep) {
    std::vector<double> edge, all, pt, att, both;
    auto stage = hri::PointingStage::create();
    auto attention = hri::AttentionStage::create();
    if (!stage.ok() || !attention.ok()) return 1;
    vectors = attention_vectors = head_estimates = 0;
    for (const Input& x : in) {
      double t0 = hri::bench::cpu_ms();
      hri::jump_edge_filter(x.frame->depth_mm.data(), out.data(), x.frame->camera);
      edge.push_back(hri::bench::cpu_ms() - t0);
      t0 = hri::bench::cpu_ms();
      vectors += (*stage)->process(*x.frame, x.people, x.hands).size();
      const double ms = hri::bench::cpu_ms() - t0;
      all.push_back(ms);
      t0 = hri::bench::cpu_ms();
      attention_vectors += (*attention)->process(*x.frame, x.people).size();
      const double att_ms = hri::bench::cpu_ms() - t0;
      att.push_back(att_ms);
      head_estimates += (*attention)->last_head_poses().size();
      bool fitted = false;
      for (const auto& s : (*stage)->last_samples()) fitted = fitted || s.forearm_points > 0;
      if (fitted) {
        pt.push_back(ms);
        both.push_back(ms + att_ms);
      }
    }
    pointing_frames = pt.size();
    edge_r.push_back(hri::bench::median(edge));
    all_r.push_back(hri::bench::median(all));
    pt_r.push_back(hri::bench::median(pt));
    att_r.push_back(hri::bench::median(att));
    both_r.push_back(hri::bench::median(both));
    std::printf(
        "rep %d: jump-edge frame %.3f ms  stage all %.3f ms  stage pointing %.3f ms "
        "(p90 %.3f)  attention all %.3f ms  both pointing %.3f ms (p90 %.3f)\n",
        rep, edge_r.back(), all_r.back(), pt_r.back(), hri::bench::percentile(pt, 90), att_r.back(),
        both_r.back(), hri::bench::percentile(both, 90));
  }
  const double edge = hri::bench::median(edge_r), all = hri::bench::median(all_r),
               pt = hri::bench::median(pt_r), att = hri::bench::median(att_r),
               both = hri::bench::median(both_r);
  std::printf("case              median CPU ms/frame\n");
  std::printf("jump-edge frame   %8.3f  (baseline)\n", edge);
  std::printf("stage all         %8.3f\n", all);
  std::printf("stage pointing    %8.3f  (%zu frames with a forearm fit)\n", pt, pointing_frames);
  std::printf("attention all     %8.3f  (%zu head-pose estimates)\n", att, head_estimates);
  std::printf("both pointing     %8.3f  (goal <= 2)\n", both);
  std::printf(
      "bench_pointing: frames=%zu stage_ms=%.3f pointing_frame_ms=%.3f "
      "jump_edge_frame_ms=%.3f vectors=%zu attention_ms=%.3f pointing_attention_ms=%.3f "
      "attention_vectors=%zu\n",
      in.size(), all, pt, edge, vectors, att, both, attention_vectors);
  return 0;
}
