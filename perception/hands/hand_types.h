// Types the hand parts share (thesis chapter 4): which hand, a hand's state from the tracker, and
// a timed position of a hand trajectory. Plain data.
//
// Gesture frame (what the motion recognisers read): metres, x = horizontal to the right as the
// camera sees it, y = up, z = towards the camera. From camera coordinates c (x right, y down,
// z forward) it is (c.x, -c.y, -c.z); from a Kinect skeleton (x right, y up, z away) it is
// (x, y, -z). Only differences matter: recognisers work relative to where the hand paused.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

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

// Keeps a bounded, even sample of a stream of unknown length (frames of a capture or a
// recording): every stride-th item offered, at most 2 * max at a time (when full, every other
// kept item goes and the stride doubles); take() gives at most max of them, spread evenly.
template <class T>
class EvenSample {
 public:
  explicit EvenSample(int max) : max_(static_cast<std::size_t>(std::max(1, max))) {}
  void offer(T item) {
    if (seen_++ % stride_ != 0) return;
    kept_.push_back(std::move(item));
    if (kept_.size() < 2 * max_) return;
    std::vector<T> half;
    for (std::size_t i = 0; i < kept_.size(); i += 2) half.push_back(std::move(kept_[i]));
    kept_ = std::move(half);
    stride_ *= 2;
  }
  std::size_t seen() const { return seen_; }
  std::vector<T> take() {
    std::vector<T> out;
    if (kept_.size() <= max_) {
      out = std::move(kept_);
    } else {
      for (std::size_t i = 0; i < max_; ++i)
        out.push_back(std::move(kept_[i * kept_.size() / max_]));
    }
    kept_.clear();
    return out;
  }

 private:
  std::size_t max_;
  std::size_t stride_ = 1;
  std::size_t seen_ = 0;
  std::vector<T> kept_;
};

}  // namespace hri
