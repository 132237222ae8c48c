// `hri eval presence [--data DIR]`: face tracking and presence on simulated sequences, scored
// against the simulator's ground truth (issue "RGB-D sensing", evaluation). Each scenario
// (--data: every *.json in DIR; default: every bundled scenario) is rendered
// unpaced with the given seed and run through the real FaceTracker and PresenceTracker.
//
// Scores, per scenario and overall:
//   tracked_20px   frames where a person's face is in view (truth face_box set and wholly in
//                  the picture, not occluded,
//                  turned less than 30° from the camera: the frontal cascade's limit, thesis
//                  3.2.2.2) and a reported face box centre lies within 20 px of the truth's
//   redetected     episodes where the face turned away (not frontal for >= 0.5 s) and came
//                  back, counted when a face within 20 px is reported within 1 s of its return
//   appeared_ok    person.appeared within 0.2 s of the first frame the person's face is in view,
//                  its position within 5 cm of the truth face point
//   left_ok        person.left within 0.2 s of the last frame the head is in the picture
//   extra_people   person.appeared events beyond one per truth arrival
// The last line: `presence: tracked_20px=… redetected=n/m appeared_ok=n/m left_ok=n/m …`.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "perception/source.h"
#include "storage/events/evaluation.h"
#include "storage/events/status.h"

namespace hri {

// The scenarios a simulated evaluation runs: every *.json in --data (sorted), else `defaults`
// (bundled names). NotFound when the folder cannot be read or has no scenario files.
Result<std::vector<std::string>> eval_scenarios(const EvalArgs& args,
                                                std::vector<std::string> defaults);
// One of them rendered for an evaluation: unpaced, fast speech, the evaluation's seed.
Result<std::unique_ptr<FrameSource>> open_eval_scenario(const std::string& spec,
                                                        const EvalArgs& args);

Result<EvalOutcome> eval_presence(const EvalArgs& args);

}  // namespace hri
