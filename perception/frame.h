// What a frame source hands to perception: registered colour and depth with the camera model at
// the moment of capture. Plain data (no OpenCV in this header, STYLE "What each folder owns");
// perception's .cpp files wrap the buffers in cv::Mat headers without copying.
//
// Coordinate frames (all metres):
//   camera: OpenCV optical frame, x right, y down, z forward (along the optical axis).
//   room:   right-handed, z up, floor at z = 0; the camera pose gives the camera centre in it and
//           its heading (yaw, about +z, 0 = looking along +x) and tilt (pitch, positive = looking
//           down). The robot moves, so the pose is per frame.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace hri {

struct Vec3 {
  double x = 0, y = 0, z = 0;
};
inline Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Vec3 operator-(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Vec3 operator*(double s, Vec3 a) { return {s * a.x, s * a.y, s * a.z}; }
inline double dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline double norm(Vec3 a) { return std::sqrt(dot(a, a)); }
inline Vec3 cross(Vec3 a, Vec3 b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

// Pinhole intrinsics of the colour camera (depth is registered to it, thesis 2.3.1) and the
// camera's pose in the room. Defaults: a Kinect v1 colour camera at 640x480 (57° horizontal field
// of view: fx = 320 / tan(28.5°) ≈ 589; libfreenect's registration uses a 525 px reference) on a
// robot with the camera 1.0 m above the floor, level.
struct CameraModel {
  int width = 640, height = 480;  // pixels
  double fx = 525.0, fy = 525.0;  // focal lengths, pixels
  double cx = 319.5, cy = 239.5;  // optical centre, pixels
  double x = 0, y = 0;            // camera centre on the floor plane, room metres
  double height_m = 1.0;          // camera centre above the floor, metres
  double yaw = 0;                 // heading about +z, radians, 0 = along +x
  double tilt = 0;                // pitch, radians, positive = looking down

  // Pixel (u, v) with depth z (metres along the optical axis) to camera coordinates (2.3): the
  // Kinect reports z, not the ray length d of 2.2, so 2.3 is exact for it.
  Vec3 unproject(double u, double v, double z) const {
    return {(u - cx) * z / fx, (v - cy) * z / fy, z};
  }
  // Camera coordinates to the pixel they image (2.1 with square pixels, no skew). p.z must be > 0.
  std::array<double, 2> project(Vec3 p) const { return {fx * p.x / p.z + cx, fy * p.y / p.z + cy}; }
  // The camera's axes in room coordinates: right, down, forward.
  std::array<Vec3, 3> axes() const {
    const double cy_ = std::cos(yaw), sy = std::sin(yaw);
    const double ct = std::cos(tilt), st = std::sin(tilt);
    const Vec3 forward{ct * cy_, ct * sy, -st};
    const Vec3 right{sy, -cy_, 0};
    const Vec3 down{-st * cy_, -st * sy, -ct};
    return {right, down, forward};
  }
  Vec3 centre() const { return {x, y, height_m}; }
  Vec3 to_room(Vec3 c) const {
    const auto [r, d, f] = axes();
    return centre() + c.x * r + c.y * d + c.z * f;
  }
  Vec3 to_camera(Vec3 w) const {
    const auto [r, d, f] = axes();
    const Vec3 q = w - centre();
    return {dot(q, r), dot(q, d), dot(q, f)};
  }
};

// One registered RGB-D frame. Immutable once made; shared between perception stages.
struct Frame {
  std::int64_t index = 0;               // 0, 1, 2 … within its source
  std::int64_t time_us = 0;             // capture time, microseconds since the Unix epoch
  CameraModel camera;                   // intrinsics and pose at capture time
  std::vector<std::uint8_t> bgr;        // width*height*3 bytes, row-major, B G R
  std::vector<std::uint16_t> depth_mm;  // width*height, millimetres along z, 0 = no reading
  std::string truth_json;  // simulator ground truth for this frame (JSON object), else empty

  int width() const { return camera.width; }
  int height() const { return camera.height; }
  std::uint16_t depth_at(int u, int v) const {
    return depth_mm[static_cast<std::size_t>(v) * camera.width + u];
  }
};

using FramePtr = std::shared_ptr<const Frame>;

// Makes a frame of the camera's size with black colour and no depth readings.
inline Frame blank_frame(const CameraModel& cam) {
  Frame f;
  f.camera = cam;
  f.bgr.assign(static_cast<std::size_t>(cam.width) * cam.height * 3, 0);
  f.depth_mm.assign(static_cast<std::size_t>(cam.width) * cam.height, 0);
  return f;
}

}  // namespace hri
