// `hri eval skin`, `hri eval faces` and `hri skin-model` (DESIGN "Evaluation convention").
//
// skin: --data is a folder holding skin_nonskin.csv (UCI Skin Segmentation layout, see
//   read_skin_csv) or the CSV itself. Without --train: the seeded split of skin_split_is_held_out
//   (by colour; seed from --seed, default 1; 30% of the colours held out) - fit and choose the
//   threshold on part A, report part B. With --train: fit on all of --train, report all of --data.
// faces: --data is a folder in the NTU Kinect hand gesture layout (ntu_dataset.h). Nothing is
//   fitted, so --train is refused; the detector's thresholds were tuned by hand on subjects P1 and
//   P2 (kFaceTuningSubjects), so those frames are reported as the tuning split and every other
//   subject as held out. The summary is the refined detector on the held-out frames (all frames
//   when there are none). Scoring per frame (score_faces): `one` = exactly one face reported and
//   it lies on the person; `false` = some reported face is off the person; `missed` = none
//   reported; `several` = more than one, all on the person.
// The person's region (person_region): the nearest depth layer holding at least 4% of the image
//   (a 0.3 m window slid from near to far over the valid depth), the valid pixels from 0.5 m in
//   front of that layer to 0.6 m behind it, closed with a 15x15 kernel (bridging the shadows
//   beside a nearer hand) and opened with a 5x5 one, and its largest 8-connected component. A face
//   lies on the person when its box centre is in that region, the median depth of the region's
//   pixels within 4 px of the centre is within 0.4 m of the region's median depth, and the centre
//   is in the upper half of the region's bounding box.
// Any thread; each call owns everything it uses.
#pragma once

#include <string>
#include <vector>

#include "perception/frame.h"
#include "storage/events/evaluation.h"
#include "storage/events/status.h"

namespace hri {

inline const std::vector<std::string> kFaceTuningSubjects = {"P1", "P2"};

Result<EvalOutcome> eval_skin(const EvalArgs& args);
Result<EvalOutcome> eval_faces(const EvalArgs& args);

// `hri skin-model --data DIR --out FILE [--seed N] [--bins N] [--sigma S]`: fits the skin
// model on part A of the seeded split of DIR/skin_nonskin.csv, chooses its threshold there,
// measures part B, and writes the model file with that provenance. Returns the exit code.
int skin_model_command(const std::vector<std::string>& args);

struct PersonRegion {
  std::vector<std::uint8_t> mask;  // width*height, 1 = person
  int width = 0, height = 0;
  double median_depth_m = 0;  // over the region
  int top = 0, bottom = -1;   // rows of the region's bounding box
  bool found() const { return bottom >= top && median_depth_m > 0; }
};
PersonRegion person_region(const Frame& frame);

// Whether a face centred at (u, v) lies on the person (rules above).
bool face_on_person(const PersonRegion& person, const Frame& frame, double u, double v);

}  // namespace hri
