// Body joints for the emotion classifier (thesis 7.2.1) and their feature vectors. Any thread;
// no state.
//
// Joint set: the Kinect SDK's 20 joints (names below), in metres, +Y up (Kinect camera space;
// the other axes are free, since every feature is measured in the body's own frame). Any other
// named joint set reaches it through a JointMapping (Kinect name -> the source's name); built in:
// "kinect20" (identity) and "bandai" (the Bandai Namco BVH skeleton: UpperArm = shoulder,
// LowerArm = elbow, Hand = wrist and hand, UpperLeg = hip, LowerLeg = knee, Foot = ankle,
// Toes = foot, Neck = shoulder centre, Hips = hip centre).
// Required joints: kRequiredJoints; Spine, WristX and FootX are optional (filled from the hip and
// shoulder centres' midpoint, HandX and AnkleX).
//
// Features, in the body frame (up U = +Y; lateral L = the hip line HipRight->HipLeft on the
// floor plane; frontal F = L x U, the way the hips face), one vector per frame:
//   0..37  Table 7-1: V1, V2 head inclination (ShoulderCenter->Head) lateral and frontal,
//          radians; V3..V8 hand-shoulder, V9..V14 hand-elbow, V15..V20 elbow-shoulder extension
//          (right then left; lateral, frontal, vertical; lateral positive outwards on each side)
//          over the arm, forearm and upper-arm lengths; V21, V22 ankle-to-ankle lateral and
//          frontal over the leg length; V23, V24 each ankle's height over the hip centre over
//          the leg length; V25..V30 hand-head, V31..V36 hand-hip-centre over the arm length;
//          V37, V38 the shoulder line's rotation against the hip line about U (twist) and about
//          F (tilt), radians.
//   38     the hand-shape variable v of 7.2.1.2: 0 none, 1 open, 2 closed.
//   39..44 motion (7.1, Paterson: speed), over a window around the frame, in body heights per
//          second (height = leg length + hip centre to head): mean speed of the hands, mean
//          acceleration magnitude of the hands (per second), head speed, ankle speed, hip
//          centre speed on the floor, hip centre vertical speed.
//   45..48 trunk (not in Table 7-1; the slumped or upright trunk that 7.1 lists among the cues):
//          the lean of HipCenter->ShoulderCenter lateral and frontal, radians; the trunk's
//          frontal bend (the frontal lean of Spine->ShoulderCenter minus that of
//          HipCenter->Spine, radians; 0 for a source without a Spine joint); the shoulders'
//          mean height over ShoulderCenter, over the shoulder width (drooping < 0).
// Limb lengths are measured in the same frame, so the features do not depend on body size.
#pragma once

#include <array>
#include <map>
#include <string>
#include <vector>

#include "storage/events/sensing_events.h"
#include "storage/events/status.h"

namespace hri::emotion {

enum Joint : int {
  kHipCenter,
  kSpine,
  kShoulderCenter,
  kHead,
  kShoulderLeft,
  kElbowLeft,
  kWristLeft,
  kHandLeft,
  kShoulderRight,
  kElbowRight,
  kWristRight,
  kHandRight,
  kHipLeft,
  kKneeLeft,
  kAnkleLeft,
  kFootLeft,
  kHipRight,
  kKneeRight,
  kAnkleRight,
  kFootRight,
  kJointCount
};
// The Kinect SDK's names, in Joint order ("HipCenter", "Spine", ...).
const std::array<std::string, kJointCount>& kinect_joint_names();

struct Body {
  std::array<Point3, kJointCount> joints;  // metres, +Y up
};

// Kinect joint name -> the source's joint name.
using JointMapping = std::map<std::string, std::string>;
// A built-in mapping by name ("kinect20", "bandai"); NotFound for others.
Result<JointMapping> builtin_joint_mapping(const std::string& name);

// The body from named positions. `scale` converts the source's units to metres; `up` is the
// source's up axis ('x', 'y' or 'z'; a z-up source is rotated so that z becomes +Y).
// InvalidArgument naming every required joint that is missing.
Result<Body> map_body(const std::map<std::string, Point3>& named, const JointMapping& mapping,
                      double scale = 1.0, char up = 'y');

enum class HandShape : int { kNone = 0, kOpen = 1, kClosed = 2 };

inline constexpr int kPostureFeatureCount = 38;
inline constexpr int kMotionFeatureCount = 6;
inline constexpr int kTrunkFeatureCount = 4;
inline constexpr int kFeatureCount =
    kPostureFeatureCount + 1 + kMotionFeatureCount + kTrunkFeatureCount;

// Table 7-1's 38 components of one body.
std::array<double, kPostureFeatureCount> posture_features(const Body& b);

// The trunk features (45..48 above) of one body.
std::array<double, kTrunkFeatureCount> trunk_features(const Body& b);

// The whole vector of frame `i` of a sequence sampled every `dt_s` seconds; the motion features
// use frames i - half_window .. i + half_window (clipped to the sequence; online callers pass the
// latest frame and a window that ends there).
std::vector<double> frame_features(const std::vector<Body>& seq, int i, double dt_s,
                                   int half_window, HandShape shape = HandShape::kNone);

// Motion energy of frame i (7.4, "motion segmentation based on the motion energy"): the mean
// speed of every joint relative to the hip centre, body heights per second, over the window.
double motion_energy(const std::vector<Body>& seq, int i, double dt_s, int half_window);

// The expressive frames among candidates: those whose energy is at or above the
// (1 - keep_fraction) quantile of the candidates' energies (keep_fraction 1: all). Returns
// indices into `energies`, ascending.
std::vector<int> select_expressive(const std::vector<double>& energies, double keep_fraction);

}  // namespace hri::emotion
