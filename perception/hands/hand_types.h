// Types the hand parts share (thesis chapter 4): which hand, a hand's state from the tracker, and
// a timed position of a hand trajectory. Plain data.
//
// Gesture frame (what the motion recognisers read): metres, x = horizontal to the right as the
// camera sees it, y = up, z = towards the camera. From camera coordinates c (x right, y down,
// z forward) it is (c.x, -c.y, -c.z); from a Kinect skeleton (x right, y up, z away) it is
// (x, y, -z). Only differences matter: recognisers work relative to where the hand paused.
#pragma once

#include <cstdint>

#include "perception/frame.h"

namespace hri {

enum class HandSide { kLeft = 0, kRight = 1 };  // the person's own left and right
inline const char* to_string(HandSide s) { return s == HandSide::kLeft ? "left" : "right"; }

// One hand in one frame, as the tracker estimates it.
struct HandState {
  HandSide side = HandSide::kRight;
  bool tracked = false;       // false: no estimate this frame (lost, or not yet found)
  Vec3 camera_m;              // estimated palm centre, camera coordinates
  Vec3 room_m;                // the same in room coordinates
  double u_px = 0, v_px = 0;  // its pixel
  double depth_m = 0;         // depth of the hand surface at that pixel
  double confidence = 0;      // 0..1
};

// Camera coordinates to the gesture frame.
inline Vec3 camera_to_gesture_frame(Vec3 c) { return {c.x, -c.y, -c.z}; }

// A point of a hand trajectory in the gesture frame.
struct TimedPosition {
  std::int64_t time_us = 0;
  Vec3 position_m;
};

}  // namespace hri
