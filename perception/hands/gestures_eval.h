// `hri eval gestures [--data DIR] [--seed N]`: motion gestures and hand postures end to end on
// simulated sequences (issue "Hands", evaluation): every frame goes through the real face tracker,
// presence and the hands stage (tracker → FSMs, tracker → postures) exactly as in the server, and
// the gesture.motion / gesture.posture events are scored against the simulator's truth.
//
// Scenarios: every *.json in --data, else the bundled `gestures` and `hands_short_sleeves`.
// Truth: the script's actions as the truth reports them per frame (people[].actions[]: entry,
// type, phase).
//   motion    each wave / draw_triangle / beckon / pick_up / put_down entry is one performance,
//             from its first to its last frame; a gesture.motion of the same person's hand
//             whose [start_at, end_at] overlaps it counts for it (correct when the name maps:
//             wave→wave_hand, beckon→come_here, the others by name). recall = performances with
//             a correct event / performances; false = events overlapping no performance.
//   postures  each hold_posture entry's `raise` and `hold` phases; the stable gesture.posture
//             events of the holding hand whose time (the first frame of the run they report)
//             falls inside: error = wrong names / events (the thesis's measure: stable outputs,
//             Table 4-2), and holds_recognised = holds whose first event is right. (The raise is
//             in because a hand has its shape before it is up: a tracker that follows the hand
//             from the raise on starts the run of a held stop there.)
//             Names: the truth's posture, with open_palm→open_hand, pointing→one, v→victory.
// Last line: `gestures: motion_recall=… motion_false=n posture_error=… holds_recognised=n/m`.
#pragma once

#include "storage/events/evaluation.h"
#include "storage/events/status.h"

namespace hri {

Result<EvalOutcome> eval_gestures(const EvalArgs& args);

}  // namespace hri
