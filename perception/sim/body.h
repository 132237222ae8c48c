// The simulated person's body: dimensions from height and build, the articulated pose (joints in
// room metres) and the few kinematic helpers the script player uses to pose it. Plain data and
// pure functions; any thread.
//
// Body-local frame: origin on the floor below the pelvis, F = facing direction, L = the person's
// left, U = up (+z). The dimensions below are for a 1.75 m person of average build; everything
// scales with height_m / 1.75, widths and girths also with the build (slim 0.88, broad 1.15).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>

#include "perception/frame.h"
#include "perception/sim/scenario.h"

namespace hri::sim {

inline Vec3 normalized(Vec3 v) {
  const double n = norm(v);
  return n > 1e-12 ? (1.0 / n) * v : Vec3{0, 0, 0};
}
inline Vec3 lerp(Vec3 a, Vec3 b, double t) { return a + t * (b - a); }
inline double angle_between_deg(Vec3 a, Vec3 b) {
  const double c = dot(normalized(a), normalized(b));
  return std::acos(std::clamp(c, -1.0, 1.0)) * 180.0 / 3.14159265358979323846;
}

struct BodyDims {
  double scale = 1, width = 1;
  double hip_height = 0.92, knee_height = 0.50, ankle_height = 0.08;  // metres above the floor
  double hip_half_width = 0.09;
  double shoulder_height = 1.44, shoulder_half_width = 0.19;
  double neck_height = 1.50;
  double head_centre_height = 1.63;
  // Head ellipsoid semi-axes: lateral, front-back, vertical.
  double head_lateral = 0.077, head_depth = 0.095, head_vertical = 0.115;
  double torso_centre_height = 1.22, torso_lateral = 0.17, torso_depth = 0.11,
         torso_vertical = 0.30;
  double pelvis_centre_height = 0.97, pelvis_lateral = 0.16, pelvis_depth = 0.10,
         pelvis_vertical = 0.12;
  double upper_arm = 0.30, forearm = 0.26;  // lengths, shoulder-elbow, elbow-wrist
  double upper_arm_radius = 0.045, forearm_radius = 0.035;
  double wrist_to_palm = 0.045;  // wrist to palm centre
  double thigh_radius = 0.075, shin_radius = 0.05, neck_radius = 0.05;
  // Eye centre relative to the head centre, along the head's forward and up axes.
  double eye_forward = 0.07, eye_up = 0.02;
};

BodyDims body_dims(const PersonSpec& p);

struct HandPose {
  Vec3 centre;     // palm centre, room metres
  Vec3 fingertip;  // tip of the longest extended finger (index when pointing)
  Vec3 axis;       // unit, wrist → fingers
  Vec3 normal;     // unit, out of the palm
  Posture posture = Posture::kRelaxed;
};

struct ArmPose {
  Vec3 shoulder, elbow, wrist;
  HandPose hand;
};

struct BodyPose {
  Vec3 root;           // floor point below the pelvis (room)
  double facing = 0;   // radians, heading of the body (0 = +x)
  Vec3 forward, left;  // unit body axes (horizontal)
  Vec3 pelvis, neck, head_centre, eye_centre;
  Vec3 spine;                   // mid-trunk (the pelvis-neck midpoint; a clip's chest joint)
  Vec3 torso_centre, torso_up;  // the trunk ellipsoid: centre and unit long axis
  Vec3 head_forward, head_left, head_up;  // unit axes of the head
  std::array<ArmPose, 2> arm;             // [0] left, [1] right
  std::array<Vec3, 2> hip, knee, foot;    // foot = ankle
};

inline int side_index(Side s) { return s == Side::kLeft ? 0 : 1; }

// Two-link inverse kinematics: the elbow for a wrist target, bending towards `pole` (a direction).
// The wrist is pulled in when out of reach. Returns {elbow, wrist}.
std::array<Vec3, 2> solve_arm(Vec3 shoulder, Vec3 wrist_target, double upper, double fore,
                              Vec3 pole);

// Rotates unit vector `v` by small angles (radians) about two axes perpendicular to it.
Vec3 perturb_direction(Vec3 v, double a1, double a2);

}  // namespace hri::sim
