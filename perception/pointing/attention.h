// Attention directions (thesis 6.2.2; issue "Pointing", Attention): where each person is looking,
// as `attention.vector` events, from two kinds of input:
//   gaze_tracker  an external head-pose / eye-gaze tracker's gaze.sample events (the thesis used
//                 faceLAB), handed in through observe_gaze(). Each sample is combined by 6.1,
//                   v = c1/(c1+c2)·v1 + c2/(c1+c2)·v2   (v1 head, v2 gaze, c their confidences)
//                 when the head is within frontal_deg (45°) of facing the tracker, else the head
//                 direction alone (the tracker's gaze is unreliable on a turned face); a sample
//                 whose confidences are both under min_confidence is discarded (and counted).
//                 The stream's times are the samples' occurrence times (tracker output − delay).
//   head_pose     without a tracker, a built-in estimate of the head's direction from the RGB-D
//                 face (estimate_head_pose(): the skin of the face against the head's depth
//                 surface), with a confidence of at most head_pose.max_confidence, below a
//                 tracker's; not run for a person a tracker reported within tracker_priority_s.
// Each person's stream of directions (per source) goes through the pointing stage's stability
// rules (pointing_vectors.h StableGrouper: median filter, groups within 3°, held ≥ 1 s), with the
// meaningful rule switched off (attention is always meaningful); a finished group is one event
//   attention.vector  origin = mean eye position, direction = group mean, quality 5.5,
//                     output_at = the time of the sample or frame that ended the group,
//                     occurred_at = output_at − duration (DESIGN "Time").
// Payload: storage/events/pointing_events.h AttentionVector.
//
// Thread: process() and flush() on the perception thread only; observe_gaze() and stats() from
// any thread. The pure functions from any thread.
#pragma once

#include <chrono>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "perception/frame.h"
#include "perception/pointing/pointing_vectors.h"
#include "perception/presence.h"
#include "storage/events/event.h"
#include "storage/events/pointing_events.h"
#include "storage/events/status.h"

namespace hri {

class SkinModel;

// The built-in head-direction estimate from one RGB-D face (no tracker).
//   1. The head: depth points within head_radius_m + 0.06 m of a provisional centre (the tracked
//      face centre pushed back along the viewing ray by head_radius_m), none lower than
//      below_centre_m under it (the neck and shoulders); every stride_px-th pixel.
//   2. Its centre: the mean of those points pushed back by head_radius_m / 2 along the viewing
//      ray (the visible half of a sphere has its centroid r/2 in front of the centre).
//   3. The face: the head points whose colour the skin model calls skin. The raw direction is
//      from the centre to their mean; turned heads show their face off-centre, so its yaw and
//      pitch relative to the line of sight are the cue. They are foreshortened (the far side of
//      a turned face is hidden), so yaw and pitch are scaled by yaw_gain / pitch_gain and pitch
//      shifted by pitch_offset_deg (the face's skin sits below the head's centre), both fitted
//      on the simulator (attention_test "[.fit]", seed 1; README "Attention").
//   4. Confidence: max_confidence × min(1, skin share of the head points / full_skin_share);
//      none with fewer than min_skin_points skin points.
struct HeadPoseOptions {
  bool enabled = true;
  double head_radius_m = 0.085;  // a head's half-width (the simulator's: 0.077 side, 0.095 deep)
  double below_centre_m = 0.11;  // points lower than this under the centre are the neck
  int stride_px = 2;             // every stride-th pixel in u and v
  int min_skin_points = 12;
  // Fitted on seed 1 of attention_test's generated head turns (least squares of the truth's yaw
  // and pitch relative to the line of sight on the raw ones, 1198 frames): the face's skin moves
  // across the head by only about a quarter of the turn, hence the yaw gain.
  double yaw_gain = 4.13, pitch_gain = 1.74;
  double pitch_offset_deg = -40.2;  // + = down
  double max_confidence = 0.5;      // below a tracker's (faceLAB reports up to 1)
  double full_skin_share = 0.35;    // a frontal face: about this share of the head is skin
};

struct HeadPoseEstimate {
  Vec3 centre;               // head centre, room metres
  Vec3 eye;                  // between the eyes (centre + 0.07 m forward + 0.02 m up), room m
  Vec3 direction;            // unit, room frame
  double yaw_deg = 0;        // absolute heading about +z, degrees (0 = +x)
  double pitch_deg = 0;      // + = looking down
  double confidence = 0;     // 0..head_pose.max_confidence
  int head_points = 0;       // depth points of the head
  int skin_points = 0;       // of which skin
  double raw_yaw_deg = 0;    // yaw and pitch of the raw direction relative to the line of sight
  double raw_pitch_deg = 0;  //   (head → camera), before gains; for fitting
  double sight_yaw_deg = 0;  // heading and pitch of the line of sight itself
  double sight_pitch_deg = 0;
};

// The estimate for one person of `frame` (PersonState from presence: its camera_position is the
// face centre). None when the face has no depth, or too little skin is seen.
std::optional<HeadPoseEstimate> estimate_head_pose(const Frame& frame, const PersonState& person,
                                                   const SkinModel& skin,
                                                   const HeadPoseOptions& options);

// A direction from yaw (heading about +z, degrees) and pitch (+ down, degrees).
Vec3 direction_from_yaw_pitch(double yaw_deg, double pitch_deg);

struct AttentionOptions {
  bool enabled = true;
  // 5.3's rules as for pointing, with the meaningful test off (meaningful_deg < 0: every
  // direction passes). max_gap_s: a tracker at 30-60 Hz drops a few samples on blinks.
  StabilityOptions stability = [] {
    StabilityOptions s;
    s.meaningful_deg = -1;
    s.max_gap_s = 0.25;
    return s;
  }();
  // 6.1: both confidences under this → the sample is discarded (the thesis gives no value;
  // faceLAB's tracking confidence is 0..1 and under 0.2 it is "lost" in practice).
  double min_confidence = 0.2;
  double frontal_deg = 45;  // 6.1 only while the head is within this of facing the tracker
  // Where the tracker's cameras are. Unset: at the robot's camera (the thesis mounts faceLAB's
  // cameras with the robot's, Figure 2-2), i.e. the centre of the latest frame's camera.
  std::optional<Vec3> tracker_position;
  // A person's tracker stream that stays silent this long (wall time since the last sample
  // arrived) ends: the open group is reported with output_at = its last sample's time.
  double tracker_timeout_s = 0.5;
  // The built-in head pose is not used for a person a tracker reported for within this long
  // (wall time); the tracker's is the better estimate.
  double tracker_priority_s = 1.0;
  // The built-in estimate is noisier per frame than a tracker (its yaw gain amplifies the
  // noise), so its median filter is longer: 15 frames (0.5 s at 30 fps). Chosen on seed 1 of
  // the generated head turns (21 holds): windows 5 / 9 / 15 gave 5 / 11 / 18 vectors.
  int head_pose_median_window = 15;
  std::size_t max_queued_samples = 10000;  // samples waiting for the perception thread
  HeadPoseOptions head_pose;
};

// One combined direction of a tracker sample.
struct AttentionSample {
  Vec3 origin;             // eye position when reported, else head position, room m
  Vec3 direction;          // unit
  double confidence = 0;   // the weight: (c1² + c2²)/(c1 + c2) under 6.1, c1 with the head alone
  bool gaze_used = false;  // 6.1 applied (else the head alone, or the gaze alone with no head)
};

// 6.1 with the 45° rule on one (valid, see check_gaze_sample) sample; `tracker` is where the
// tracker is (room m). None when both confidences are under min_confidence, or the head is
// turned beyond frontal_deg and its own confidence is under min_confidence (the gaze is ignored
// then and the head alone is too uncertain). A sample with no head direction (zero) uses the
// gaze alone; one with no gaze direction the head alone.
std::optional<AttentionSample> combine_head_gaze(const GazeSample& sample, Vec3 tracker,
                                                 const AttentionOptions& options);

class AttentionStage {
 public:
  // Fails when the options make no sense or the built-in skin model cannot be read.
  static Result<std::unique_ptr<AttentionStage>> create(const AttentionOptions& options = {});
  ~AttentionStage();

  // A tracker sample, `occurred_at_us` its occurrence time (output − delay). Queued for the
  // perception thread; InvalidArgument (check_gaze_sample's reason) for a bad one, counted in
  // stats().gaze_refused.
  Status observe_gaze(const GazeSample& sample, std::int64_t occurred_at_us);

  // One frame: the queued tracker samples in time order, then the built-in estimate for each
  // person present. Returns the events it causes (type, payload, occurred_at set).
  std::vector<Event> process(const Frame& frame, const std::map<std::string, PersonState>& people);
  // The stream ended: open groups long enough are reported (tracker groups at their last
  // sample's time, head-pose groups at `at_us`).
  std::vector<Event> flush(std::int64_t at_us);

  // The last process()'s built-in estimates by person id (perception thread only).
  const std::map<std::string, HeadPoseEstimate>& last_head_poses() const { return last_; }

  struct Stats {
    std::int64_t frames = 0;
    std::int64_t gaze_samples = 0;    // accepted by observe_gaze()
    std::int64_t gaze_refused = 0;    // refused by check_gaze_sample (the Status is returned)
    std::int64_t gaze_discarded = 0;  // low confidence (6.1's "too low")
    std::int64_t gaze_late = 0;       // older than the person's previous sample, or queue full
    std::int64_t head_estimates = 0;  // frames × people with a built-in estimate
    std::int64_t vectors = 0;         // attention.vector events
    double ms = 0;                    // mean cost per processed frame
  };
  Stats stats() const;

 private:
  explicit AttentionStage(const AttentionOptions& options, std::unique_ptr<SkinModel> skin);
  struct Stream;
  using Clock = std::chrono::steady_clock;
  std::vector<Event> finish_stale_tracker_streams(Clock::time_point now);

  AttentionOptions options_;
  std::unique_ptr<SkinModel> skin_;
  std::map<std::string, std::unique_ptr<Stream>> tracker_;  // perception thread only
  std::map<std::string, std::unique_ptr<Stream>> head_;     // perception thread only
  std::map<std::string, HeadPoseEstimate> last_;            // perception thread only

  struct Queued {
    GazeSample sample;
    std::int64_t at_us = 0;
  };
  mutable std::mutex mu_;
  std::deque<Queued> queue_;                               // GUARDED_BY(mu_)
  std::map<std::string, Clock::time_point> last_arrival_;  // GUARDED_BY(mu_)
  Stats stats_;                                            // GUARDED_BY(mu_)
};

}  // namespace hri
