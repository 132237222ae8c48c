// The two-hand 3D particle-filter tracker of thesis 4.2.2: one HandTracker per person holds two
// particle filters (the person's left and right hand) over 3D hand positions in camera
// coordinates (metres), weighted by colour, motion and depth cues and kept apart by a repulsive
// force.
//
// Per frame, for each filter:
//   predict  Lucas-Kanade motion (4.3-4.8): easy-to-track features (cv::goodFeaturesToTrack with
//            the min-eigenvalue criterion, quality = a fraction of the largest) are found in the
//            previous grey frame inside the region the particles cover and followed into the
//            current one (cv::calcOpticalFlowPyrLK). Each particle takes the flow of the nearest
//            feature within motion_radius_px (4.8), drifts by it (at its own depth) and then
//            diffuses by the Gaussian random walk (sigma_m in x, y and z). When the largest
//            particle velocity is below min_motion_px, there is no motion: the particles of a
//            filter that holds its hand stay where they are (no drift, no diffusion) and are
//            re-weighted without resampling (so the cloud keeps its spread). A filter that is
//            still searching diffuses and resamples every frame, or it could never converge.
//   weight   colour W_c: mean skin probability (SkinModel, the bundled model; face and hands
//            share it) over a (2 colour_window_px + 1)^2 window at the particle's pixel, divided
//            by the model's largest probability (0..1); pixels in the caller's face box
//            (enlarged, and extended down over the neck) count as 0, so the face cannot capture
//            a hand, unless their depth is face_front_m in front of the head (a hand before it).
//            Motion W_m: the particle's flow magnitude, px/frame. Depth W_d (4.9):
//              a1 exp(-((d_new - z_old) / depth_scale_m)^2) + a2 d_min / d_new
//            with d_new the depth reading at the particle's pixel plus palm_depth_m (the palm
//            centre lies behind the skin the camera sees), z_old the particle's z before this
//            frame's diffusion (its predecessor's depth, drifted) and d_min the smallest d_new
//            among the filter's particles. The thesis writes the exponent in raw metres, which
//            is ~1 for any plausible jump; depth_scale_m = 0.05 m makes a 5 cm jump cost e^-1.
//            Particles without a depth reading get W_d = 0. After each frame a particle's z is
//            pulled to d_new (depth_pull), so the filter follows the surface.
//   combine  4.10: W = 0 where W_c < colour_zero (no skin), else k1 W_c + k2 W_m + k3 W_d with
//            each cue normalised to sum 1 over the filter's particles first (a cue that is 0
//            everywhere contributes nothing); colour weighted highest. With the person's head
//            known, a particle further than reach_m from it, or more than behind_head_m behind
//            it, gets W = 0 (a hand is within arm's reach of its own head; not in the thesis).
//            Arm's reach (ours): with the head known, a particle further than arm_reach_m from
//            its filter's shoulder also gets W = 0 (keeps a filter off the other hand).
//   repel    4.11: each pair of particles of different filters at 3D distance d multiplies the
//            weight by 1 - R(d) / (pi r^2) (r = repulsion_radius_m), so a particle inside the
//            other filter's cloud keeps almost nothing. The thesis's R(d) is half the area of
//            the lens two radius-r discs share at distance d: R(0) = pi r^2 / 2 (one pair at
//            most halves a weight) and R(2r) = 0. Ours: a filter is repelled only by a filter
//            that held its hand in the last frame with at least its confidence, so a filter
//            that lost its hand cannot push the other off it.
//            Particles whose pixel shows a surface more than occlusion_m in front of their z
//            are occluded: their W_c counts 0 (ours).
//   resample systematic resampling; or scatter afresh (re-initialise) when the largest raw W_c
//            is below colour_lost (no particle on skin), when N_eff = 1 / sum(w^2) is below
//            min_neff_fraction * N while the filter holds its hand, or when the estimate has
//            stayed within still_radius_m for still_frames frames (stuck on something static).
//            Scattering spreads the particles over the person's region on the filter's own
//            side of the face (the person's left hand is on the image's right), with z from
//            the depth reading at each particle's pixel, or over the filter's half of the image
//            when no face is given.
//   estimate mean shift from the heaviest particle, or from the predicted position while the
//            hand is held and enough weight lies there (keep_mode_mass; radius
//            estimate_radius_m, 3 rounds), then moved to the palm at the end of the arm
//            (palm_refine, ours: the skin region around the estimate, its end away from the
//            filter's shoulder and, for a raised hand, nearest the camera; at most
//            palm_max_shift_m per frame; the particles move along);
//            confidence = sqrt(colour support * N_eff support), colour support = the weighted
//            mean raw W_c / colour_full, N_eff support = N_eff / (neff_full_fraction N), each
//            clipped to 1; tracked = confidence >= min_confidence and a depth reading near the
//            estimate. A frame without depth readings gives tracked = false for both hands.
//
//   labels   after the two hands overlapped in the picture, the label check (ours) keeps or swaps
//            the filters by depth and path continuity across the overlap (label_check below).
//
// Deterministic: all randomness comes from one std::mt19937_64 seeded at create() (reset() goes
// back to the seed's state).
//
// Thread: one thread calls a HandTracker (not thread-safe); distinct trackers are independent.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "perception/frame.h"
#include "perception/hands/hand_types.h"
#include "storage/events/sensing_events.h"  // PixelBox
#include "storage/events/status.h"

namespace hri {

struct HandTrackerOptions {
  int particles = 300;    // per hand; the thesis gives no number
  double sigma_m = 0.03;  // random walk sigma, each of x, y, z, metres per frame
  // Colour (3.2.1). The thesis gives no values for these.
  int colour_window_px = 3;   // window half-size at a particle's pixel
  double colour_zero = 0.05;  // W_c below this counts as "W_c = 0" in 4.10
  double colour_lost = 0.15;  // largest raw W_c below this: scatter (thesis: "under a threshold")
  double face_margin = 0.15;  // the face box grows by this fraction on each side...
  double neck_extension = 0.45;  // ...and by this fraction of its height downwards
  // ...but a pixel there whose depth reading is more than this in front of the head is a hand
  // held before or beside the face, not the face (pixels without a reading stay masked; 0: the
  // whole box is masked, as before). `hri eval hands --seed 1..4`, truth face box, p90 cm / swapped
  // frames: 10.6/376, 7.9/127, 20.1/531, 9.5/246 -> 7.1/54, 7.0/25, 7.9/141, 7.2/38; face-tracker
  // pass 10.6/364, 7.3/101, 7.7/74, 7.7/74 -> 7.1/87, 7.5/228, 10.1/336, 7.2/75 (seeds 2 and 3 each
  // gained one label swap, in hands_crossing and hands_short_sleeves); `hri eval gestures`
  // motion recall, seeds 1-4 15/39 -> 17/39, held-out seeds 5-8 11/36 -> 15/36, false reports
  // 3 -> 3 and 3 -> 3 (ours).
  double face_front_m = 0.15;
  // Motion (4.8). T and the no-motion threshold are not given in the thesis.
  int max_features = 150;         // goodFeaturesToTrack maxCorners
  double feature_quality = 0.01;  // min eigenvalue as a fraction of the largest
  double feature_min_distance_px = 4;
  double motion_radius_px = 10;  // T of 4.8
  double min_motion_px = 1.0;    // largest particle velocity below this: no motion this frame
  int lk_window_px = 15;         // calcOpticalFlowPyrLK window (square) and pyramid levels
  int lk_levels = 2;
  int roi_margin_px = 24;  // features are sought in the particles' bounding box grown by this
  // Depth (4.9).
  double a1 = 0.5, a2 = 0.5;    // weights of the continuity and nearness terms
  double depth_scale_m = 0.05;  // scale of the continuity exponent (see above)
  double palm_depth_m = 0.015;  // palm centre behind the visible skin surface
  double depth_pull = 0.5;      // fraction of (d_new - z) applied to a particle's z per frame
  // A particle whose pixel reads a surface more than this in front of its own z is occluded:
  // its W_c counts 0 (ours; the hand in front must not capture the hand behind it).
  double occlusion_m = 0.06;
  // Combination (4.10): colour highest.
  double k1 = 0.6, k2 = 0.15, k3 = 0.25;
  // Person gate (ours): W = 0 beyond reach_m from the head or behind_head_m behind it.
  double reach_m = 1.0, behind_head_m = 0.4;
  // Repulsion (4.11).
  double repulsion_radius_m = 0.05;  // r: about half a hand's width
  // Re-initialisation.
  double min_neff_fraction = 0.01;  // N_eff below this * N while holding the hand: scatter
  int still_frames = 120;           // 4 s at 30 fps within still_radius_m: scatter
  double still_radius_m = 0.02;
  // On the head (ours): an estimate within on_head_m of the head centre for on_head_frames frames
  // scatters (0: off). A filter that walked in with the person could settle on the forehead, just
  // above the face box that the colour cue ignores, sway with the head (so never "still") and
  // stay there while the hand was raised in front of the chest (demo 6's teaching).
  double on_head_m = 0.15;
  int on_head_frames = 45;
  // Both filters on one arm (ours): one filter more than same_arm_cross_m on the far side of the
  // head from its own shoulder, within same_arm_m of the other, which is tracked on its own
  // side: after same_arm_frames such frames the misplaced one scatters. With short
  // sleeves the forearm above a resting hand is skin, and a filter that found it (often with a
  // higher confidence than the filter on the hand, so no repulsion) stayed there for good: on
  // the demo scenario the right hand was lost for the whole run in about half the seeds.
  // Crossed hands are on each other's sides at once, so they do not count.
  // Also on the other arm: in the picture's plane within same_arm_line_m of the line from the
  // other hand's shoulder to it, at most same_arm_depth_m before or behind it (0: off); and
  // frames of any confidence count. A filter on the far elbow of a hanging arm is 0.27-0.29 m
  // from that hand, and mostly under min_confidence (demo 6's Anna: her right filter on her left
  // sleeve at the elbow for 5 s after each arrival, so her raised fist was not followed). With
  // the frames counted only while on the arm (not merely on the far side), crossing hands keep
  // their figures (hands_crossing seed 3: swapped 48, as before; with a count that waited over
  // frames off the arm, 156).
  double same_arm_m = 0.25, same_arm_cross_m = 0.08, same_arm_line_m = 0.10,
         same_arm_depth_m = 0.25;
  int same_arm_frames = 15;  // 0: off
  // Ours: while a filter holds a hand, this share of its particles is drawn afresh every frame
  // from its scatter region on its own side of the head, at least reseed_clear_m from the other
  // filter's estimate (0: off). Nothing else moves a filter that rests on something skin-like
  // off it while its hand shows up elsewhere: motion is looked for only around the particles,
  // and none of the scatter rules fires on a sleeve that jitters. Served live, demo 6's Anna had
  // her right-hand filter on her left sleeve, 0.29 m from the left filter, through the whole
  // capture of her fist (the same-arm check needs 0.25 m); with 3% fresh particles it moved to
  // her right hand and the live teaching took 12 demonstrations (2 of 2 runs).
  double reseed_fraction = 0.03;
  double reseed_clear_m = 0.25;
  // Scatter region when a face is given, in metres at the head's depth: from the face centre
  // out to region_side_m on the filter's side (and region_cross_m onto the other side), from
  // region_up_m above to region_down_m below it, and z within [head - region_front_m,
  // head + region_back_m].
  double region_side_m = 0.9, region_cross_m = 0.15, region_up_m = 0.3, region_down_m = 1.0;
  double region_front_m = 0.8, region_back_m = 0.3;
  double default_head_depth_m = 2.0;  // when neither depth nor head_camera_m gives it
  // Estimate and confidence.
  double estimate_radius_m = 0.08;
  // While a hand is held, the mean shift starts from its predicted position (last estimate +
  // velocity) instead of the heaviest particle when at least this share of the weight lies
  // within estimate_radius_m of it (ours): a few heavy particles on the other hand must not move
  // the estimate 0.5 m in one frame. Seed 1 gestures, with the palm changes above: chest_cm
  // 2.3 / 2.5 -> 3.8 / 2.5 with 0.2, but the face-tracker pass's p90 6.9 (it was the one whose
  // tracker jumped onto the other hand in the held postures; 0.05 and 0.1 left that jump).
  double keep_mode_mass = 0.2;
  double colour_full = 0.4;          // weighted mean raw W_c giving full colour support
  double neff_full_fraction = 0.05;  // N_eff / N giving full N_eff support
  double min_confidence = 0.35;
  // Palm at the end of the arm (ours, not in the thesis). The colour cue cannot tell a hand from
  // a bare forearm (short sleeves), so the estimate is moved to the extremity of the skin around
  // it: the skin points (depth readings) within palm_window_m of the estimate and within
  // arm_reach_m of the filter's shoulder are found; their palm_top_quantile distance from the
  // shoulder is the arm's end; the estimate becomes the centroid of those within palm_band_m of
  // that end (+ palm_depth_m in z). The particles move with it by palm_pull of the shift. The
  // shoulder is the head centre shoulder_down_m down and shoulder_side_m sideways towards the
  // filter's side (the person taken to face the camera), both for a head centre
  // reference_head_height_m above the floor and scaled by the person's head height (0.8..1.15).
  bool palm_refine = true;
  double palm_window_m = 0.2, palm_band_m = 0.13;
  double palm_top_quantile = 0.97;
  double palm_skin = 0.3;    // skin probability / the model's largest counted as skin
  int palm_min_points = 12;  // fewer skin points: no refinement this frame
  // The region is the skin connected to the estimate's pixel (4-neighbours whose readings differ
  // by at most palm_step_m: a hand in front of the other is a separate region), seeded at the
  // skin pixel nearest the estimate within palm_seed_depth_m of its z.
  double palm_step_m = 0.03, palm_seed_depth_m = 0.1;
  // A raised hand in front of the chest points its forearm at the camera: the palm then hides
  // part of its own forearm, a depth jump of ~10 cm towards the camera that palm_step_m cuts, so
  // a refinement seeded on the forearm never reached the palm, and distance from the shoulder
  // barely tells palm (~0.37 m) from elbow end (~0.29 m). So a neighbour up to
  // palm_front_step_m NEARER the camera is still connected (farther: palm_step_m), and for a
  // raised hand the end score is distance from the shoulder - palm_near_weight * z (the palm is
  // the part nearest the camera), the weight fading in from palm_near_from_m below the shoulder
  // (0) to palm_near_full_m (full) so a hanging arm keeps the plain distance. Measured on seed 1
  // of `gestures` (hri eval hands, chest_cm, truth face / face tracker): 10.7 / 20.6 cm before;
  // front step alone 8.8 / 18.7; + near weight 1: 4.6 / 15.6; 2: 2.4 / 3.3 (but "rest" 2.5 ->
  // 3.7 cm, hence the fade-in); 3 with the fade-in: 2.3 / 2.5 cm.
  double palm_front_step_m = 0.25;
  double palm_near_weight = 3.0;
  double palm_near_from_m = 0.55, palm_near_full_m = 0.35;  // below the shoulder, room z
  // Both apply only while the other filter's estimate is at least palm_alone_m away: in a
  // crossing the other hand in front of this one's forearm is the nearest skin. Seed 1,
  // hands_crossing + hands_short_sleeves (swapped frames, truth / face-tracker pass): without
  // this 219 / 884 (the short-sleeve run ended with both labels swapped, median 37 cm); 0.2 m:
  // 433 / 476; 0.3 m: 76 / 355; 0.4 m: 414 / 248. The gestures scenario is unchanged by it.
  double palm_alone_m = 0.3;
  // One frame's refinement moves the estimate at most this far (the 3 rounds of a 0.2 m window
  // could carry it 0.2-0.35 m onto the other resting hand or back to the elbow; seen on seed 1).
  // With 0.1: chest 6.9 / 3.0 cm; 0.15: 2.3 / 2.8 cm (and p90 7.1 / 7.1 cm against 66 / 7).
  double palm_max_shift_m = 0.15;
  double palm_pull = 1.0;
  int palm_rounds = 3;  // refinements per frame, each from the last one's result
  // A hand is within arm's reach of its own shoulder: upper arm 0.30 + forearm 0.26 + wrist to
  // palm 0.045 = 0.61 m for the reference body, plus slack for the shoulder guess. Particles
  // beyond get W = 0 and skin beyond is not the arm's end (this is what keeps a filter off the
  // other hand at rest; scaled like the shoulder).
  double arm_reach_m = 0.68;
  // Label check (ours; the thesis's depth continuity of 4.9 applied to the labels). While both
  // hands are held and their estimates come within merge_m of each other sideways (camera x, y),
  // the tracker notes each filter's estimate and velocity; when they are separate_m apart again,
  // it compares keeping the labels with swapping them: the cost of an assignment is, per filter,
  // ((z - z_start) / label_depth_sigma_m)^2 + (|xy - xy_predicted| / label_path_sigma_m)^2 with
  // xy_predicted the constant-velocity continuation; the filters swap (particles and all) when
  // that is cheaper by label_margin. The hands cross at different depths and keep moving, while
  // filters that bounced off each other (repulsion) end on the wrong hands. An overlap longer
  // than merge_max_frames (hands held together) is not judged.
  bool label_check = true;
  double merge_m = 0.12, separate_m = 0.16;
  int merge_max_frames = 45;
  double label_depth_sigma_m = 0.04, label_path_sigma_m = 0.15, label_margin = 1.0;
  double velocity_smoothing = 0.3;  // EMA weight of the newest estimate displacement
  double shoulder_down_m = 0.19, shoulder_side_m = 0.19, reference_head_height_m = 1.63;
};

// What the pipeline knows about the person this frame.
struct HandTrackerInput {
  std::optional<PixelBox> face;       // face box: excluded from the colour cue, splits left/right
  std::optional<Vec3> head_camera_m;  // head centre in camera coordinates, metres, if known
};

class HandTracker {
 public:
  // InvalidArgument when an option is out of range (particles < 10, sigma <= 0, k's negative or
  // all zero, thresholds outside [0, 1], ...), naming it. Fails with the skin model's status if
  // the bundled model cannot be read.
  static Result<std::unique_ptr<HandTracker>> create(HandTrackerOptions options,
                                                     std::uint64_t seed);
  ~HandTracker();
  HandTracker(const HandTracker&) = delete;
  HandTracker& operator=(const HandTracker&) = delete;

  // [0] = left, [1] = right. InvalidArgument when the frame's size is not positive, its colour is
  // not width*height*3 bytes, or its depth is neither empty nor width*height values. An empty or
  // all-zero depth map gives tracked = false, never a crash. A frame of another size than the
  // previous one restarts the filters.
  Result<std::array<HandState, 2>> update(const Frame& frame, const HandTrackerInput& input);
  // Forgets everything (particles, previous frame, counters) and re-seeds.
  void reset();

  struct Stats {
    int resamples_low_colour = 0;  // scatters because no particle was on skin
    int resamples_low_neff = 0;    // scatters because N_eff was too small
    int resamples_still = 0;       // scatters because the estimate sat still too long
    int resamples_head = 0;        // scatters because the estimate sat on the head too long
    int resamples_same_arm = 0;    // scatters because both filters were on one arm
    int frames = 0;                // frames processed since create/reset
    int no_motion_frames = 0;      // frames with no motion (particles kept)
    double last_neff[2] = {0, 0};  // N_eff of each filter in the last frame
    int label_swaps = 0;           // label checks that swapped the filters
  };
  Stats stats() const;

  struct Impl;

 private:
  explicit HandTracker(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// The pieces of the weight, exposed for tests (thesis equations as written; see above).
namespace hand_pf {
// 4.9 with d's in metres: a1 exp(-((d_new - d_old) / scale)^2) + a2 d_min / d_new; 0 when
// d_new <= 0 (no reading).
double depth_cue(double d_new_m, double d_old_m, double d_min_m, double a1, double a2,
                 double scale_m);
// 4.11: the shared area R of two particles' cover discs of radius r at distance d (0 beyond 2r).
double shared_area(double d, double r);
// The repulsion factor 1 - R / (pi r^2) of 4.11.
double repulsion_factor(double d, double r);
// 4.10: W = 0 where colour[i] < colour_zero, else k1 c + k2 m + k3 d with each cue normalised to
// sum 1 over i first. Sizes must match.
std::vector<double> combine_cues(const std::vector<double>& colour,
                                 const std::vector<double>& motion,
                                 const std::vector<double>& depth, double k1, double k2, double k3,
                                 double colour_zero);
// N_eff = 1 / sum(w^2) of weights normalised to sum 1 (0 when all are 0).
double effective_particles(const std::vector<double>& weights);
// Systematic resampling: `n` indices drawn with one offset u0 in [0, 1/n).
std::vector<int> systematic_resample(const std::vector<double>& weights, int n, double u0);
}  // namespace hand_pf

}  // namespace hri
