// Readers for the two real skeleton data sets the motion gestures are measured on (thesis 4.3;
// `hri eval motion`). Plain data; any thread (each call owns what it reads).
//
// MSR Action3D (../shared/data/msr-action3d-skeleton/README.md): `aAA_sSS_eEE_skeleton3D.txt`,
//   one joint per line `x y z c`, 20 lines a frame, 15 fps; x right, y up, z away from the camera
//   (metres). Joint order (0-based here): 11 left hand, 12 right hand, 2 neck
//   (shoulder centre; see kMsr*).
// UTKinect-Action3D (../shared/data/utkinect-action3d-joints/README.md): `joints_sSS_eEE.txt`,
//   one line a frame: frame number then 20 joints × (x y z), Kinect SDK order (7 left hand,
//   11 right hand, 2 shoulder centre), ~30 fps by frame number; `actionLabel.txt` gives per take
//   `action: start end` frame numbers (`NaN NaN` = missing).
//
// Errors: a missing file is NotFound; a malformed one Corruption naming the file and line; a file
// with no usable frame (all zeros, as MSR's a13_s09_e02) Corruption. The folder readers skip such
// files and list them in `skipped` (never silently).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "perception/frame.h"
#include "storage/events/status.h"

namespace hri {

inline constexpr int kSkeletonJoints = 20;
inline constexpr int kMsrLeftHand = 11, kMsrRightHand = 12, kMsrShoulderCentre = 2;
inline constexpr int kUtLeftHand = 7, kUtRightHand = 11, kUtShoulderCentre = 2;

struct SkeletonSequence {
  std::string file;                   // file name, without folder
  int action = 0;                     // MSR: AA; UTKinect: 0 (labels are separate)
  int subject = 0;                    // SS
  int take = 0;                       // EE
  std::vector<std::int64_t> time_us;  // per frame, from 0 (MSR: index / 15 s; UT: frame / 30 s)
  std::vector<std::int64_t> frame;    // per frame: MSR index, UTKinect frame number
  std::vector<std::array<Vec3, kSkeletonJoints>> joints;  // dataset frame: x, y up, z away
  int repeated_frames = 0;  // UTKinect: lines repeating the previous frame number (first kept)
};

// The gesture frame (hand_types.h) of a skeleton point: (x, y, -z).
inline Vec3 skeleton_to_gesture_frame(const Vec3& p) { return {p.x, p.y, -p.z}; }

Result<SkeletonSequence> read_msr_skeleton(const std::string& path);
// Every aAA_sSS_eEE_skeleton3D.txt in `dir`, sorted by file name.
Result<std::vector<SkeletonSequence>> read_msr_folder(const std::string& dir,
                                                      std::vector<std::string>* skipped);

struct ActionLabel {
  std::string action;  // e.g. "waveHands"
  std::int64_t start_frame = 0, end_frame = 0;
  bool present = true;  // false for "NaN NaN"
};
struct UtTake {
  SkeletonSequence sequence;
  std::vector<ActionLabel> labels;
};

Result<SkeletonSequence> read_utkinect_joints(const std::string& path);
// Every joints_sSS_eEE.txt in `dir` that actionLabel.txt labels (a take without labels is listed
// in `skipped`), sorted by file name.
Result<std::vector<UtTake>> read_utkinect_folder(const std::string& dir,
                                                 std::vector<std::string>* skipped);

}  // namespace hri
