// Plays a scenario's script: schedules its entries (t / after / with / sequential / wait_for),
// poses every person frame by frame (walking, turning, head, arm actions with the scenario's
// imperfections) and reports what each person is doing. One thread (the source's); the player
// advances in fixed frame steps, so the same scenario and seed always give the same poses.
//
// Scheduling rules (perception/sim/README.md "script"): an entry with `t` starts at t; with
// `after: ID` when entry ID ends; with `with: ID` when it starts; otherwise when the previous
// entry of the same person (at the same level) ends; `delay_s` is added in each case. A
// wait_for entry is armed when it starts; a matching robot utterance triggers its "do" list at
// the trigger time + the person's reaction delay; with no match by start + timeout_s it ends
// (timed out) and its "do" list is skipped.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "perception/sim/body.h"
#include "perception/sim/scenario.h"

namespace hri::sim {

struct PointingState {
  int entry = -1;
  std::string phase;  // raise, hold, lower
  PointMethod method = PointMethod::kForearm;
  ArmStyle arm = ArmStyle::kOutstretched;
  Side hand = Side::kRight;
  Target target;
  Vec3 target_point;
  Vec3 ray_origin, ray_direction;            // the line of the method, as the body forms it
  Vec3 eye_hand_origin, eye_hand_direction;  // eye centre → fingertip
  Vec3 forearm_origin, forearm_direction;    // elbow → fingertip
  double aim_error_deg = 0;                  // angle between the ray and the target
  double forearm_vs_eye_line_deg = 0;        // angle between the forearm and eye-target lines
};

struct ActiveAction {
  int entry = -1;
  ActionKind kind = ActionKind::kStand;
  std::string phase;  // "" or raise/hold/lower, walk/turn, ...
};

struct PersonState {
  bool present = true;  // false once the person has left
  bool walking = false;
  BodyPose pose;
  double head_yaw_rel_deg = 0, head_pitch_deg = 0;  // head relative to the body; pitch + = down
  std::vector<ActiveAction> actions;
  std::optional<PointingState> pointing;
  std::array<Posture, 2> posture{Posture::kRelaxed, Posture::kRelaxed};  // [left, right]
  std::array<int, 2> hand_entry{-1, -1};  // arm action driving each hand, or -1
  Target gaze_target;                     // kind kNone when not looking at anything in particular
  int speaking_entry = -1;                // the say entry being spoken, or -1
};

struct WaitState {
  int entry = -1;
  enum class State { kPending, kArmed, kMatched, kTimedOut } state = State::kPending;
  double armed_s = 0, resolved_s = 0;  // scenario seconds
  std::string robot_text;              // the utterance that matched
};
std::string to_string(WaitState::State s);

// A say entry that started in the last step.
struct UtteranceStart {
  int entry = -1;
  int person = 0;
  double start_s = 0;        // the frame time at which it started
  double planned_end_s = 0;  // start + the estimated duration the schedule uses
  std::string text;
};

// The estimated speaking time of `text` at `rate_wpm` (used for scheduling in every mode).
double estimated_speech_s(const std::string& text, double rate_wpm);

class ScriptPlayer {
 public:
  ScriptPlayer(const Scenario& scenario, std::uint64_t seed);

  // Advances to scenario time `t_s` (non-decreasing; one call per frame).
  void step(double t_s);
  double time_s() const { return t_; }

  const std::vector<PersonState>& people() const { return people_; }
  const std::vector<WaitState>& waits() const { return waits_; }
  // Entries' resolved start/end (scenario seconds); nullopt while not yet known or skipped.
  std::optional<double> start_of(int entry) const { return sched_[entry].start; }
  std::optional<double> end_of(int entry) const { return sched_[entry].end; }

  // A robot utterance heard at the current time; triggers the armed waits whose pattern it
  // matches. Returns the number of waits triggered.
  int robot_said(const std::string& text);

  std::vector<UtteranceStart> take_started_utterances();

 private:
  struct Sched {
    std::optional<double> start, end;
    bool skipped = false;
    bool started = false;  // the first frame at/after start has been processed
  };
  struct Draw {
    double size = 1, speed = 1, aim1 = 0, aim2 = 0, deviation_deg = 0;
  };
  struct Segment {  // locomotion: walk_to, stand, leave
    int entry;
    double start, arrive, end;
    Vec3 from, to;
    bool leave;
  };
  struct ArmPlan {  // a pointing pose frozen in body-local coordinates at its start
    bool made = false;
    Vec3 elbow, wrist, axis, normal;
    PointingState truth;  // target fields; rays are recomputed per frame
  };

  struct MotionAnchor {  // a play_motion's clip frame placed in the room at its start
    bool made = false;
    Vec3 origin;       // floor point under the clip's first-frame hips
    double yaw = 0;    // radians: the clip's +x becomes this heading
    double scale = 1;  // the person's neck height over the clip's
  };

  void resolve();
  double duration_of(int i) const;
  Vec3 position_at(int person, double t) const;
  int latest_segment(int person, double t) const;
  void pose_person(int p);
  Vec3 head_target_point(const Target& t) const;

  const Scenario& s_;
  std::vector<Sched> sched_;
  std::vector<Draw> draws_;
  std::vector<int> prev_;  // previous sibling of the same person, or -1
  std::vector<std::vector<Segment>> segments_;
  std::vector<ArmPlan> plans_;
  std::vector<MotionAnchor> anchors_;
  std::vector<PersonState> people_;
  std::vector<double> facing_;                 // smoothed body heading, radians
  std::vector<double> head_yaw_, head_pitch_;  // smoothed, radians, relative to the body
  std::vector<double> sway_phase_;
  std::vector<WaitState> waits_;  // one per wait entry, in script order
  std::vector<int> wait_of_;      // entry → index in waits_, or -1
  std::vector<UtteranceStart> started_;
  double t_ = -1;
  bool first_ = true;
};

}  // namespace hri::sim
