// `hri eval postures [--train DIR] --data DIR`: static hand postures (thesis 4.4) on real data.
// The layout of --data says which dataset it is:
//
// NTU Kinect hand gestures (DIR/Image/P*/G*/n.jpg + DIR/Depth/..., ntu_dataset.h): the hand is
//   found with detect_hand_by_depth (the nearest big enough depth band; defaults), the posture
//   pipeline runs from its mean pixel and d_min. Templates: every training frame's shape, tagged
//   with its class G1..G10 (10 per class per training subject; the thesis keeps variants, the
//   matcher takes the nearest). With --train DIR: templates from every subject there, tested on
//   the --data subjects not in --train. Without --train: leave-one-subject-out over the subjects
//   of --data (each subject is tested against templates of the others only). `hri eval
//   --train-subjects P1,P2 --data-subjects P3,P4` keep only those subjects of either folder
//   (NotFound for a subject that is not there), so one folder serves both sides.
// Sign Language Digits (DIR/<d>/IMG_*.JPG, 100x100 colour): the hand is the largest 8-connected
//   region of the bundled skin model's mask (opened 3x3), then the same shape and match steps
//   (posture_shape_from_mask). The images carry no subject id, so the split is by image: a
//   seeded 30% of each digit's images (splitmix64(seed, file name) % 100 < 30) are the test part,
//   the rest the templates; the same person's other photos may be among the templates, so the
//   figure is NOT one on unseen people. With --train DIR: templates from all of DIR, test all of
//   --data.
//
// Without --data: the simulated protocol. The generic templates (the embedded
//   postures_generic.json) against every frame of the hold phase of each generic posture, held
//   2 s by three simulated people (heights 1.62 / 1.90 / 1.70 m, slim / broad / average, light /
//   dark / medium_dark skin, 1.4-1.9 m from the camera, seeds 11-13) none of whom is the template
//   person; the hand pixel and depth come from the truth's palm centre. Reports error = 1 -
//   accuracy per frame and how many stable results were right.
//
// Output: the confusion matrix (rows = truth, columns = recognised), per-class recall, and the
// last line `postures: accuracy=… ms_per_frame=… frames=… templates=…`. ms_per_frame is the
// median time of segmentation + shape + matching per test frame (file decoding excluded).
// Frames where no hand is found count as errors (column "none").
// Any thread; each call owns what it uses.
#pragma once

#include <string>
#include <vector>

#include "storage/events/evaluation.h"
#include "storage/events/status.h"

namespace hri {

Result<EvalOutcome> eval_postures(const EvalArgs& args);

// `hri posture-templates --out FILE`: renders the template person (1.75 m, average build, medium
// skin, 1.6 m from the camera, seed 1) holding every generic posture for 1.5 s (stop twice: b is
// the left hand), takes the shapes of hold frames 10, 20 and 30 and writes each posture's medoid
// as perception/models/postures_generic.json. Returns the exit code.
int posture_templates_command(const std::vector<std::string>& args);

}  // namespace hri
