// `hri eval motion [--train DIR] --data DIR [--seed N]` and the simulated check of the generic
// motion gestures (thesis 4.3.1). Any thread; each call owns everything it uses.
//
// Data: the format is detected from the folder: MSR Action3D (aAA_sSS_eEE_skeleton3D.txt, one
// action per file) or UTKinect-Action3D (joints_sSS_eEE.txt + actionLabel.txt, continuous takes).
// The hand: the hand joint whose smoothed path is longer over the sequence (MSR) or over the
// labelled range (UTKinect) is the performing hand (a recogniser of that side; its positions in
// the gesture frame, (x, y, -z)). In UTKinect's spotting both hands' recognisers run over the
// whole take.
// Mapping: MSR a01 high arm wave, a02 horizontal arm wave, a11 two hand wave -> wave_hand;
// a20 pick up & throw -> pick_up; a07 draw x -> draw_x, a08 draw tick -> draw_tick, a09 draw
// circle -> draw_circle; every other action is a negative. UTKinect waveHands -> wave_hand,
// pickUp -> pick_up; the other labelled actions are negatives.
// Trajectories: the hand joint minus the shoulder centre of the same frame (body sway, bending
// and walking are not hand motion), in the gesture frame; the recogniser smooths them causally
// (MotionOptions::smooth_s 0.15 s) with pause radius 0.06 m (metres: it is sensor jitter, not
// body size).
// Body units: every fit demonstration is scaled to a reference arm length of 0.6 m by its
// person's arm length (shoulder-elbow-wrist-hand, mean of both arms, median over the person's
// first 2 s in view: known online), the definitions are learnt at that size, and at recognition
// the learnt definitions are scaled by the current person's arm length / 0.6 m
// (scaled_gesture_definition). The generic definitions are not scaled.
// Fitting: per gesture and source action (MSR a01, a02 and a11 are three ways to wave), all fit
// demonstrations are aligned by DTW and learnt as 3 variants (learn_gesture_variants; floor
// 0.18 m, spacing 0.6 m, spread_k 2, last state x2); waving instead is periodic: per source
// action, 3 cells alternating left and right of the mean raised position (across the fit
// people), x threshold 0.9 x the median half-amplitude, y/z thresholds from the spread across
// people, cycle_from 0, two variants (starting left / right). Owner "msr:fit" / "utkinect:fit";
// the recogniser runs with set_person(that owner), so they override the generic wave_hand and
// pick_up (which stay the simulator's). With --train the fit subjects are all of --train (same
// format); without it the split is by subject: subject s fits when (s + seed) is even (seed 1:
// odd subjects fit, even subjects are tested). The settings were chosen on the MSR fit split
// (seed 1) by leave-one-subject-out INSIDE the fit subjects (learn on the other fit subjects,
// score the held-out one), by fit accuracy minus fit false positives; the report prints those
// fit figures beside the test split's. The choices tried are listed at skeleton_tuning().
// Figures (seed 1), accuracy / false positives: MSR fit (LOSO) 0.402 / 0.128, test 0.372 /
// 0.181 (wave_hand 23/30, draw_tick 9/12, draw_circle 3/12, draw_x 1/11, pick_up 0/12);
// UTKinect fit (LOSO) 0.400 / 0.350, test 0.625 / 0.635 (pick_up 8/8, wave_hand 2/8). Far short
// of the 0.90 goal; false positives rose with the body-unit cells (MSR test 0.058 before).
// Diagnosis: with HRI_MOTION_DEBUG set, one line per mapped sequence goes to stderr (the
// person's measure, the decision and the furthest share of its states any variant of the true
// gesture reached: where it stalled).
// Scoring: MSR, per test sequence the reported gesture with the smallest error (or none) is the
// decision; recall per mapped gesture = sequences decided as their label / sequences of it;
// false_positives = negative sequences with any report / negative sequences. UTKinect: a
// detection counts for a label if its [start, end] overlaps the labelled range; recall = mapped
// ranges with a detection of their gesture; false_positives = negative ranges overlapped by a
// detection that overlaps no mapped range / negative ranges. Last line
// `motion: accuracy=<mean recall over mapped gestures> false_positives=<share> ...`. The same
// figures with the generic definitions only are printed too (generic_accuracy,
// generic_false_positives, over the gestures the generic set has).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "perception/hands/motion_gestures.h"
#include "storage/events/evaluation.h"
#include "storage/events/status.h"

namespace hri {

Result<EvalOutcome> eval_motion(const EvalArgs& args);

// A scripted gesture of the simulation and a hand's positions per frame.
struct TruthGesture {
  std::string name;  // the recogniser's name (wave_hand, draw_triangle, come_here, ...)
  HandSide hand = HandSide::kRight;
  std::int64_t start_us = 0, end_us = 0;  // the whole action, raise to lower
  bool scored = true;  // false: cut off by the end of the scenario; neither counted as performed
                       // nor are its reports false
};
struct HandTrack {
  std::vector<TimedPosition> left, right;  // gesture frame
};

struct SimMotionScore {
  int gestures = 0;       // scripted gestures
  int recognised = 0;     // of them, with a report of their name and hand overlapping them
  int false_reports = 0;  // reports overlapping no scripted gesture of their name and hand
  std::map<std::string, std::pair<int, int>> per_gesture;  // name -> (recognised, performed)
  std::vector<std::string> wrong;                          // what the false reports were
  double rate() const { return gestures ? static_cast<double>(recognised) / gestures : 0; }
  void add(const SimMotionScore& o);
};

// Runs both hands' recognisers (generic definitions unless `defs` is given) over the track and
// scores them against the scripted gestures.
SimMotionScore score_motion_track(const HandTrack& track, const std::vector<TruthGesture>& truth,
                                  const std::vector<GestureDefinition>& defs,
                                  const MotionOptions& options = {});

// The scenario's people's hand positions posed by the script player (no rendering; camera from
// the scenario) with the given seed, and its scripted gestures (first person only).
Result<std::pair<HandTrack, std::vector<TruthGesture>>> simulated_hand_track(
    const std::string& scenario, std::uint64_t seed);

}  // namespace hri
