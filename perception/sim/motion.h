// Recorded motion for simulated people (the `play_motion` action, perception/sim/README.md): a
// Biovision BVH clip with the Bandai Namco skeleton (../shared/data/bandai-namco-motion-emotion,
// read unmodified at run time; its licence forbids committing converted clips) turned by forward
// kinematics into the joints the simulated body is posed from. Plain data and pure functions,
// except load_motion (reads the file); any thread.
//
// Clip frame: metres, z up (the file's +Y), right-handed (file (x, y, z) cm -> (x, -z, y) / 100),
// rotated and shifted so that at the clip's first frame the hips are above the origin and the body
// faces +x (facing = the hip line's normal on the floor, F = L x U with L = right hip -> left hip).
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "perception/frame.h"
#include "storage/events/status.h"

namespace hri::sim {

struct Scenario;

// The joints of one frame, clip frame. [0] left, [1] right.
struct MotionPose {
  Vec3 hips, chest, neck, head;  // head = the BVH Head joint (top of the neck)
  std::array<Vec3, 2> shoulder, elbow, hand, hip, knee, ankle, toes;
};

struct MotionClip {
  std::string clip;  // as the scenario names it, relative to the data root
  std::string path;  // the file read
  double frame_time_s = 0;
  std::vector<MotionPose> frames;
  double length_s() const { return frames.size() * frame_time_s; }
  // The pose at clip time `t_s` (wrapped into [0, length): the clip loops), linearly
  // interpolated between frames; the last frame blends into the first.
  MotionPose at(double t_s) const;
};

// `m` placed in the room: with `in_place` the hips' offset over the floor is taken out first;
// then scaled by `scale` about the clip origin, turned by `yaw` (radians) about +z and moved to
// `origin`.
MotionPose place_pose(MotionPose m, Vec3 origin, double yaw, double scale, bool in_place);
// The heading (radians, 0 = +x) of a pose: the hip line's normal on the floor.
double pose_facing(const MotionPose& m);

// Reads `data_root`/`clip`: NotFound naming the file when it is missing, InvalidArgument naming
// it when it does not parse or lacks a joint of the Bandai Namco skeleton (Hips, Chest, Neck,
// Head, UpperArm/LowerArm/Hand/UpperLeg/LowerLeg/Foot/Toes _L and _R).
Result<MotionClip> load_motion(const std::string& data_root, const std::string& clip);

// Loads every clip the scenario's play_motion entries name (each file once) into
// Scenario::motions and sets each entry's Action::motion. Errors name the entry's JSON pointer and
// the file: "/script/2/clip: ... not found (in bundled:demo_sad)".
Status load_motions(Scenario& scenario, const std::string& data_root);

}  // namespace hri::sim
