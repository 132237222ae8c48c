// Biovision BVH motion files: the hierarchy, the channels and forward kinematics to 3D joint
// positions (issue 10, "Body joints"). Any thread; the functions keep no state.
//
// Format (the subset every BVH writer uses):
//   HIERARCHY
//   ROOT name { OFFSET x y z  CHANNELS n c1 .. cn  JOINT name { ... }  End Site { OFFSET x y z } }
//   MOTION
//   Frames: F
//   Frame Time: t
//   F lines of (sum of every joint's n) numbers, in hierarchy order, joint by joint.
// Channels are Xposition Yposition Zposition (translation) and Xrotation Yrotation Zrotation
// (degrees). Forward kinematics: a joint's local transform is T · R, where T is its translation
// (the OFFSET, replaced by the position channels when the joint has them: this is how the Bandai
// Namco files carry the root's path, and for their other joints the channels equal the OFFSET)
// and R is the product of the rotation channels in the order they are listed (Z X Y lists give
// R = Rz · Rx · Ry). The joint's world transform is its parent's times its local one; a joint's
// position is the origin of its world transform; an End Site is the point OFFSET in its parent's
// frame. Units and axes are the file's own (Bandai Namco: centimetres, +Y up).
#pragma once

#include <string>
#include <vector>

#include "storage/events/sensing_events.h"
#include "storage/events/status.h"

namespace hri::emotion {

struct BvhJoint {
  std::string name;                   // End Sites are named "<parent>_End"
  int parent = -1;                    // index into BvhClip::joints; -1 for the root
  Point3 offset;                      // file units, in the parent's frame
  std::vector<std::string> channels;  // e.g. {"Xposition", ..., "Yrotation"}; empty for End Site
  int first_channel = 0;              // index of the joint's first value in a frame line
};

struct BvhClip {
  std::vector<BvhJoint> joints;             // hierarchy order (a parent precedes its children)
  double frame_time_s = 0;                  // seconds per frame
  int channel_count = 0;                    // values per frame line
  std::vector<std::vector<double>> frames;  // one row of channel values per frame
};

// Parses a BVH text. Errors (InvalidArgument, naming the line): an unknown channel name, a
// CHANNELS count that does not match the names listed, a frame line with fewer or more values
// than the hierarchy's channels, fewer frame lines than "Frames:", unbalanced braces.
Result<BvhClip> parse_bvh(const std::string& text);
Result<BvhClip> read_bvh(const std::string& path);

// World positions of every joint (BvhClip::joints order) at frame `f`, file units.
std::vector<Point3> forward_kinematics(const BvhClip& clip, int f);

}  // namespace hri::emotion
