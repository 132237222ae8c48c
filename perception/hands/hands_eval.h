// `hri eval hands [--data DIR] [--seed N]`: the two-hand particle-filter tracker (thesis 4.2.2,
// perception/hands/hand_tracker.h) on simulated sequences, scored against the simulator's ground
// truth. Scenarios: --data = every *.json in DIR; default = the bundled hands_* scenarios and
// `gestures`. Each is rendered unpaced with --seed (default 1) and run through a HandTracker
// seeded with the same number.
//
// Input to the tracker, two passes: first the face box and head position from the TRUTH
// (face_box, head position), the tracker's own figures without face-tracking errors; then from
// the FACE TRACKER (perception/vision/face_tracker.h, the most confident face of each frame, its
// camera position as the head when it has depth), as the pipeline runs it: metrics ft_*.
//
// Scores, per scenario and overall, over the frames in which a truth hand is visible: its palm
// centre projects into the picture and the depth map has a reading within 6 cm of its depth in
// a 5x5 window there (so a hand behind the body, or hidden by the other hand, is not counted):
//   error_cm        median distance, room metres, between estimate and truth palm centre, over
//                   visible frames the hand is tracked in
//   p90_cm          90th percentile of the same
//   tracked         share of visible frames with tracked = true
//   losses          episodes that start with a visible frame where the hand is not tracked or its
//                   error exceeds 10 cm (after it was within 10 cm)
//   recovery_frames mean frames from a loss to the next frame within 10 cm (losses not recovered
//                   by the end of the sequence are counted in `unrecovered`)
//   swapped         visible frames where the estimate is nearer the other truth hand than its own
//                   (by more than 5 cm): a left/right mix-up
// The first 15 frames (0.5 s) of each scenario are left out (the filters start scattered).
// Last line: `hands: error_cm=… p90_cm=… tracked=… losses=… recovery_frames=… … ft_error_cm=…`.
#pragma once

#include "storage/events/evaluation.h"
#include "storage/events/status.h"

namespace hri {

Result<EvalOutcome> eval_hands(const EvalArgs& args);

}  // namespace hri
