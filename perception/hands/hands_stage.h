// The hands part of the perception pipeline (issue "Hands", thesis chapter 4): for every person
// present, the two-hand particle filter (hand_tracker.h), a motion gesture recogniser per hand
// (motion_gestures.h) and a posture recogniser per hand (postures.h), turned into events:
//   hand.tracked     per hand at hand_rate_hz while tracked; once with tracked=false when lost
//   gesture.motion   when a hand's gesture ends (occurred_at = its start)
//   gesture.posture  when a posture becomes stable, and every posture_repeat_s while it is held
//                    (occurred_at = the first of its stable frames)
// Postures are only looked for on a raised hand (above raised_below_face_m under the face), so
// hands hanging at the sides do not report shapes.
//
// The sets matched against are handed in by server/ (DESIGN "Folders"): the generic ones and
// every person's own, each tagged with its owner; set_identity() says which user a tracked
// person is (until then only the generic sets apply to them).
//
// Teaching: capture() records the next seconds of the nearest person's hands on the perception
// thread and hands them over: frames with a raised hand (for a posture template) or both hands'
// trajectories (for a gesture definition).
//
// Thread: process() and flush() on the perception thread only; set_* and capture() from any.
#pragma once

#include <array>
#include <cstdint>
#include <future>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "perception/hands/hand_tracker.h"
#include "perception/hands/hand_types.h"
#include "perception/hands/motion_gestures.h"
#include "perception/hands/postures.h"
#include "perception/presence.h"
#include "storage/events/event.h"

namespace hri {

struct HandsOptions {
  bool enabled = true;
  HandTrackerOptions tracker;
  MotionOptions motion;
  // Every state's threshold × this for tracked hands: the generic definitions were shaped on the
  // simulator's exact positions, tracked ones are a few cm off. Chosen on `hri eval gestures`
  // seeds 1-4 among 1.0 / 1.25 / 1.5 (and smoothing 0 / 0.1 / 0.15 s, which did not help):
  // mean motion recall 0.225 → 0.33, false reports 2 → 4 (1.5: 0.38, 11). Seeds 5-8:
  // 0.194 → 0.305, false 2 → 5.
  double motion_threshold_scale = 1.25;
  PostureOptions posture;
  double hand_rate_hz = 15;          // hand.tracked per hand, at least this often while tracked
  double posture_repeat_s = 1.0;     // gesture.posture again while the same posture is held
  double raised_below_face_m = 0.5;  // a hand at most this far below the face is raised
  // A posture is shown in front of the body (ours): a hand further than this from the face's
  // vertical axis (room x-y) is on an outstretched arm, pointing or reaching, and is not matched.
  // The simulator's holds sit 0.30 m in front of the chest (~0.35 m from the axis); an arm
  // pointing at a cup on a table puts the hand 0.6-0.75 m out, where the pointing finger seen
  // from the side matched turn_right (end-to-end demo 2: the person pointed, the robot turned).
  double posture_reach_m = 0.5;
  // ... and a "hand" this close to the face centre (3D) is the tracker sitting on the face, or a
  // hand touching it: no posture either. Served live (demo 6's scene, async face detection), a
  // person standing with their hands down gave ~40 `fist` in 40 s before this and none after;
  // offline (hands_stage_test's pipeline, synchronous faces) the same scene still gives ~13
  // postures of hands elsewhere, so this is not the whole story (issue 4).
  double posture_face_clear_m = 0.18;
  // ... and a hand shown to the robot is held in front of the body: at least this much nearer
  // the camera than the face (camera z). A tracker resting on the chest or belly (hands down,
  // clothes of skin-like colour) is raised by the rules above but lies in the body's plane: served
  // live, demo 6's teaching cut twelve torso outlines and made them a person's "stop". The
  // simulator's holds are 0.30 m in front of the chest (~0.25 m before the face). 0: off.
  double posture_front_m = 0.12;
  double posture_window_m = 0.3;  // the depth detector's window around the tracked hand
  std::uint64_t seed = 1;         // the trackers' particles (person k gets seed + k)
};

// What capture() hands over.
struct HandCapture {
  std::string person_id;
  // Frames in which a hand was raised and tracked, with that hand (at most max_frames, spread
  // over the capture).
  struct Shot {
    FramePtr frame;
    HandState hand;
  };
  std::vector<Shot> shots;
  // Both hands' trajectories in the gesture frame (hand_types.h), [0] left, [1] right.
  std::array<std::vector<TimedPosition>, 2> trajectories;
  int frames = 0;  // frames seen during the capture
};

class HandsStage {
 public:
  static Result<std::unique_ptr<HandsStage>> create(const HandsOptions& options);

  // The template and definition sets; InvalidArgument (and no change) when one is malformed.
  Status set_postures(std::vector<PostureTemplate> templates);
  Status set_gestures(std::vector<GestureDefinition> definitions);
  // `user_id` is who the tracked person `person_id` is ("" = not known).
  void set_identity(const std::string& person_id, const std::string& user_id);

  // One frame with the people presence knows after it; returns the events it causes (type,
  // payload, occurred_at set).
  std::vector<Event> process(const FramePtr& frame,
                             const std::map<std::string, PersonState>& people);
  // The stream ended: gestures still open are finished.
  std::vector<Event> flush(std::int64_t at_us);
  // Both hands of every person of the last process() ([0] left, [1] right), for the stages that
  // build on hand tracks (pointing). Perception thread only.
  std::map<std::string, std::array<HandState, 2>> latest_hands() const;

  // Records the nearest person's hands for `duration_s` seconds of frames. Resolves with
  // Unavailable when nobody was in view, or when the stage is destroyed first.
  //
  // With `wait_raised_s` > 0 the seconds start at the first frame in which the nearest person
  // has a hand raised (for a posture: the person is asked, listens to the robot, then raises
  // it), waiting at most that long (then InvalidArgument: no raised hand); shots are taken from
  // `settle_s` after that frame, once the hand has come up and formed the posture.
  std::future<Result<HandCapture>> capture(double duration_s, int max_frames = 12,
                                           double wait_raised_s = 0, double settle_s = 0);

  struct Stats {
    std::int64_t frames = 0, hands_tracked = 0, postures = 0, gestures = 0;
    double tracker_ms = 0, posture_ms = 0;                        // mean per processed frame
    std::int64_t posture_templates = 0, gesture_definitions = 0;  // in the sets now
  };
  Stats stats() const;

  ~HandsStage();

 private:
  explicit HandsStage(const HandsOptions& options);
  struct Person;
  struct Capture;
  void refresh_sets(Person& p);
  void feed_captures(const FramePtr& frame, const std::string& person_id,
                     const std::array<HandState, 2>& hands, const std::array<bool, 2>& raised);

  HandsOptions options_;
  std::map<std::string, std::unique_ptr<Person>> people_;  // perception thread only
  std::uint64_t next_seed_;                                // perception thread only

  mutable std::mutex mu_;
  std::vector<PostureTemplate> postures_;           // GUARDED_BY(mu_)
  std::vector<GestureDefinition> gestures_;         // GUARDED_BY(mu_)
  std::int64_t sets_version_ = 0;                   // GUARDED_BY(mu_)
  std::map<std::string, std::string> identity_;     // GUARDED_BY(mu_)
  std::vector<std::unique_ptr<Capture>> captures_;  // GUARDED_BY(mu_)
  Stats stats_;                                     // GUARDED_BY(mu_)
};

}  // namespace hri
