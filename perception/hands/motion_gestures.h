// Dynamic hand motion gestures by finite state machines (thesis 4.3, equations 4.12-4.13, T_thr)
// and their probability related score (PRS, equation 6.6). Plain data and one class; no OpenCV.
//
// Positions are in the gesture frame (perception/hands/hand_types.h: metres, x right as the camera
// sees it, y up, z towards the camera), relative to the position where the hand paused before the
// gesture.
//
// A definition is a sequence of states <u, d>: centre u (metres, relative to the pause position)
// and per-axis thresholds d. The hand is INSIDE state s when ||(p - u) / d|| < 1 (the per-axis
// reading of ||p - u|| < d: an ellipsoid with semi-axes d). Transition (4.12): from state i to
// i + 1 when the hand is outside state i and inside state i + 1; before the first state the hand
// counts as outside "state -1", so the first transition is entering state 0. A definition with
// `cycle_from` = k >= 0 is periodic (waving, beckoning): after its last state the next state is k
// again, so any number of repetitions is one gesture.
//
// Recognition, per hand (MotionGestureRecognizer):
// - A pause (every position of the last `pause_s` within `pause_radius_m` of their mean) marks a
//   possible start. Each pause opens an attempt anchored at the pause position (re-anchored while
//   the pause lasts; with drifting_pause_moves, only while the pause's mean stays within
//   pause_radius_m of where it began: a "pause" that drifts further is a slow stroke, so the
//   attempt stops following it and goes on, and a new attempt takes the pause); every definition
//   has one FSM per attempt. Several attempts run side by side
//   (a pause inside a slow gesture does not end the gesture that started earlier).
// - An FSM that reaches its last state has finished. It stays a candidate if the hand stops there
//   (a pause inside the final state: `confirmed`) or is still inside the final state when the
//   gesture ends; a hand that leaves an unconfirmed final state of a non-periodic definition
//   overshot it (the lift of an arm to a wave passes "pick up"; A's motion continues into B)
//   and the FSM is dropped.
// - The gesture ends when no FSM of any attempt has made a transition for `t_thr_s` (so a
//   gesture A that is the prefix of B is not reported while B's motion goes on), or the track is
//   lost for longer than `max_gap_s`, or at flush(). Among the candidates the smallest error wins.
// - Error (4.13): the sum over states of the distances of that state's positions to its centre,
//   divided by the number of positions (the mean distance, metres). Without the division a slower
//   performance, or an FSM whose first state was entered a few frames earlier, would score worse
//   for the same fit. Positions count from the first state entered until the end, except that a
//   confirmed FSM stops counting once the hand leaves its final state (lowering the arm afterwards
//   is not part of the gesture).
// - PRS (6.6) = finished transitions / number of states (capped at 1), for the winner (1.0) and
//   for every definition that made at least one transition in that episode (the candidates).
//
// Owners: a definition's `owner` is "" (generic) or a person's id. set_person(owner) makes the
// active set: that person's definitions, plus every generic definition whose name the person has
// not defined (a person's "wave_hand" replaces the generic "wave_hand", all variants of it).
// Several definitions may share a name and owner: they are variants of one gesture (waving that
// starts to the left or to the right).
//
// Definition file format `hri-gestures/1` (perception/models/gestures.json, the teaching API):
//   {"format": "hri-gestures/1",
//    "gestures": [{"name": "wave_hand",          required, non-empty
//                  "hand": "any",                "any" | "left" | "right" (default "any")
//                  "mirror_left": true,          left hand: x of every centre negated (default
//                                                true)
//                  "cycle_from": 0,              periodic: state index to go on with after the
//                                                last state; -1 or absent = not periodic
//                  "owner": "",                  optional; the caller's owner wins when given
//                  "states": [{"centre_m": [x, y, z], "threshold_m": [dx, dy, dz]}, ...]}]}
// Errors (InvalidArgument, naming the gesture and the JSON pointer): not JSON, wrong format tag,
// no states, a non-number or NaN/inf, a threshold <= 0, cycle_from outside the states, unknown
// hand.
//
// Threads: the free functions are pure (any thread). A MotionGestureRecognizer belongs to one hand
// of one person and is called from one thread (the perception thread).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "perception/frame.h"
#include "perception/hands/hand_types.h"
#include "storage/events/status.h"

namespace hri {

struct GestureStateDef {
  Vec3 centre_m;     // u: relative to the pause position, gesture frame, metres
  Vec3 threshold_m;  // d: semi-axes of the state's ellipsoid, metres, each > 0
};

enum class GestureHand { kAny, kLeft, kRight };  // which hand a definition is for

struct GestureDefinition {
  std::string name;
  std::string owner;  // "" = generic, else the person (or data set) it belongs to
  std::vector<GestureStateDef> states;
  GestureHand hand = GestureHand::kAny;
  bool mirror_left = true;  // for the left hand, centres have x negated
  int cycle_from = -1;      // periodic: next state after the last; -1 = not periodic
};

// Checks one definition (the rules of the file format); InvalidArgument names the gesture.
Status validate_gesture_definition(const GestureDefinition& def);

// Parses an `hri-gestures/1` document. `owner` is given to every definition (a definition's own
// "owner" field is used only when `owner` is empty).
Result<std::vector<GestureDefinition>> parse_gesture_definitions(std::string_view json_text,
                                                                 const std::string& owner);
// The same format; round-trips through parse_gesture_definitions.
std::string gesture_definitions_to_json(const std::vector<GestureDefinition>& defs);

// The generic definitions of perception/models/gestures.json (wave_hand, draw_triangle,
// come_here, pick_up, put_down), parsed once. Throws std::logic_error if the embedded model is
// missing or bad (a broken build, not bad input).
const std::vector<GestureDefinition>& builtin_gesture_definitions();

struct MotionOptions {
  double pause_s = 0.2;          // a pause lasts at least this long, seconds
  double pause_radius_m = 0.03;  // ... with every position this close to their mean
  double t_thr_s = 1.0;          // T_thr: no transition for this long ends the gesture
  double max_gap_s = 0.5;        // untracked for longer ends the gesture (and forgets the pause)
  bool drifting_pause_moves = true;  // a pause whose mean drifts beyond pause_radius_m from where
                                     // it began is a slow stroke (see the header comment)
  // Conditioning of the raw positions before pause detection and the FSMs (both causal, so the
  // recogniser stays online; 0 = off, the default, for clean positions such as the simulator's):
  double smooth_s = 0;  // moving average over the last smooth_s of tracked positions, seconds
  double rate_hz = 0;   // positions linearly interpolated to this fixed rate (a 15 fps skeleton
                        // moves a fast hand 0.3 m between frames, past a whole state), Hz
};

struct GestureCandidate {
  std::string name, owner;
  double prs = 0;         // 6.6: finished transitions / states, 0..1
  double error = 0;       // 4.13 / positions: mean distance to the state centres, metres
  bool finished = false;  // reached its final state and was still a candidate at the end
};

struct MotionGesture {
  std::string name, owner;  // the winning definition
  HandSide hand = HandSide::kRight;
  double prs = 1;                            // the winner's PRS (1: it went through all its states)
  double error = 0;                          // the winner's error, metres
  std::int64_t start_us = 0;                 // the hand left the pause
  std::int64_t end_us = 0;                   // last time the hand was in the final state
  std::vector<GestureCandidate> candidates;  // every definition with a transition, best first
};

// One hand of one person; one thread calls it.
class MotionGestureRecognizer {
 public:
  explicit MotionGestureRecognizer(HandSide hand, MotionOptions options = {});

  // Replaces every definition (generic and every person's, each tagged with its owner); checks
  // each one first (on error nothing changes). Forgets any gesture in progress.
  Status set_definitions(std::vector<GestureDefinition> defs);
  // Whose turn it is: "" = unknown person, generic definitions only. Forgets any gesture in
  // progress when the person changes.
  void set_person(const std::string& owner);

  // One hand position (gesture frame, metres). tracked = false marks a frame without a position.
  // Returns a gesture when one ends at this push. Times must not go backwards.
  std::optional<MotionGesture> push(std::int64_t time_us, const Vec3& position_m, bool tracked);
  // End of stream: ends the gesture in progress, if any. Call until it returns nothing (with
  // conditioning on, one push can end two gestures; the second waits for the next call).
  std::optional<MotionGesture> flush(std::int64_t time_us);
  // Forgets everything in progress (definitions and person stay).
  void reset();

  // The definitions active for the current person and this hand (mirrored for the left hand).
  const std::vector<GestureDefinition>& active_definitions() const { return active_; }
  // Per active definition, the furthest state index any attempt has reached (-1: none): the
  // "current state of each recogniser" display of Figure 4-2.
  std::vector<int> progress() const;

 private:
  struct Fsm {
    int state = -1;          // index of the current state, -1 before the first
    int transitions = 0;     // finished transitions
    bool finished = false;   // reached the final state at least once
    bool confirmed = false;  // the hand paused in the final state
    bool dropped = false;    // left an unconfirmed final state (overshoot)
    bool frozen = false;     // confirmed and then left: error no longer counted
    double error_sum = 0;    // metres
    std::int64_t error_n = 0;
    std::int64_t end_us = 0;  // last push inside the final state
  };
  struct Attempt {
    Vec3 anchor;                // pause position, gesture frame
    Vec3 origin;                // the pause's first mean: re-anchoring further than the pause
                                // radius from it is a slow stroke, and closes the attempt
    std::int64_t start_us = 0;  // the hand left the pause (while paused: the pause's newest time)
    std::int64_t last_transition_us = 0;
    bool open = true;       // still anchored to the ongoing pause
    std::vector<Fsm> fsms;  // one per active definition
  };

  void rebuild_active();
  std::optional<MotionGesture> push_conditioned(std::int64_t time_us, const Vec3& position_m,
                                                bool tracked);
  std::optional<MotionGesture> take(std::optional<MotionGesture> g);
  bool inside(const GestureStateDef& s, const Vec3& rel) const;
  void step(Attempt& a, const Vec3& p, std::int64_t t, bool paused);
  std::optional<MotionGesture> end_episode(std::int64_t time_us, const Vec3* last_position);

  HandSide hand_;
  MotionOptions options_;
  std::vector<GestureDefinition> all_;
  std::vector<GestureDefinition> active_;
  std::string person_;
  std::vector<TimedPosition> window_;  // the last pause_s of tracked positions
  bool paused_ = false;
  bool have_last_ = false;
  TimedPosition last_;
  std::int64_t last_transition_us_ = 0;  // any FSM of any attempt
  std::vector<Attempt> attempts_;
  // Conditioning (MotionOptions::smooth_s, rate_hz).
  std::vector<TimedPosition> raw_;      // the last smooth_s of tracked raw positions
  bool have_smoothed_ = false;          // smoothed_ holds the previous conditioned position
  TimedPosition smoothed_;              // the previous smoothed position
  std::int64_t next_tick_us_ = 0;       // the next fixed-rate time to interpolate at
  std::vector<MotionGesture> pending_;  // gestures that ended at an earlier tick of one push
};

// The definition made k times larger (centres and thresholds times k): a definition learnt in
// body units (for a reference body size) scaled to the current person's size, known online from
// the skeleton (e.g. the arm length). InvalidArgument if k is not finite and > 0.
Result<GestureDefinition> scaled_gesture_definition(GestureDefinition def, double k);

struct LearnOptions {
  double smooth_s = 0.1;        // moving-average window before resampling, seconds
  double rest_radius_m = 0.04;  // leading/trailing samples this close to the ends are trimmed
  double spacing_m = 0.08;      // target arc length between states
  double turn_deg = 50;         // a direction change of at least this is a turning point (a state)
  double floor_m = 0.05;        // smallest threshold per axis
  double spread_k = 2.0;        // threshold = max(floor, spread_k * std over demonstrations)
  int max_states = 16;
  // Align the demonstrations by dynamic time warping onto their medoid (the one with the
  // smallest summed DTW distance to the others; its turning points give the states) instead of
  // by arc-length fraction. For demonstrations by different people, whose parts (raise, stroke,
  // repetitions) take different shares of the path.
  bool dtw_align = false;
  // The last state's thresholds times this (after the checks above): where a gesture ends (the
  // arm back down) varies more than its strokes, and a recording may stop while it is lowered.
  double final_threshold_scale = 1.0;
};

// One state from where the demonstrations put the hand: the centre is the points' mean, each
// axis's threshold max(floor_m, spread_k * the points' standard deviation). `points` not empty.
GestureStateDef state_from_points(const std::vector<Vec3>& points, const LearnOptions& options);

// Learns a definition from one or more demonstrations (gesture frame; each taken relative to its
// first position, where the hand paused): smoothed, trimmed of the rest at both ends, resampled
// by arc length; states at the turning points of the first demonstration and evenly between them
// (about spacing_m apart); each centre is the mean over the demonstrations of the point at the
// same arc-length fraction, thresholds the spread (with the floor), shrunk where needed so that
// the hand at a state's centre is outside the previous state. InvalidArgument: no demonstration,
// an empty one, non-finite positions, or a demonstration that does not move.
Result<GestureDefinition> learn_gesture_definition(
    const std::vector<std::vector<TimedPosition>>& demonstrations, const std::string& name,
    const std::string& owner, const LearnOptions& options = {});

// Up to `variants` definitions of one gesture (variants of one name and owner): the
// demonstrations are clustered by their DTW distance (k-medoids; the first centre is the medoid
// of all, each next one the demonstration farthest from the chosen centres) and each cluster is
// learnt as above with dtw_align. InvalidArgument as learn_gesture_definition, or variants < 1.
Result<std::vector<GestureDefinition>> learn_gesture_variants(
    const std::vector<std::vector<TimedPosition>>& demonstrations, const std::string& name,
    const std::string& owner, int variants, const LearnOptions& options = {});

}  // namespace hri
