// Depth imaging helpers (thesis 2.3, 2.4 and Appendix B): Kinect raw disparity to millimetres,
// registration of the depth image to the colour camera, depth clean-up (invalid readings, median
// filter, jump-edge filter), and depth pixels to 3D points. Plain buffers in, plain buffers out;
// no OpenCV in this header.
//
// Threads: the free functions are pure and may be called from any thread. A DepthRegistration
// is immutable after construction except for a scratch buffer, so one object serves one thread
// at a time (give each thread its own).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

#include "perception/frame.h"

namespace hri {

// --- Kinect disparity (Appendix B, 10.1-10.3) ---------------------------------------------------

// The raw 11-bit value the Kinect sends for a pixel it could not measure.
constexpr std::uint16_t kKinectNoReading = 2047;

// The disparity model z = b·f / (1/8 · (d_offset − kd)) (10.3). Defaults are the usual
// libfreenect / OpenKinect figures for a Kinect v1: the IR projector–IR camera baseline b ≈ 7.5 cm,
// the IR camera's focal length f ≈ 580 px at 640x480, and d_offset ≈ 1090 (so kd = 0 is 0.32 m
// and kd = 1000 is 3.87 m). Individual devices differ by a few percent; libfreenect's
// FREENECT_DEPTH_REGISTERED mode uses the device's own calibration instead.
struct KinectDisparityModel {
  double baseline_m = 0.075;  // b, metres
  double focal_px = 580.0;    // f, IR camera pixels
  double d_offset = 1090.0;   // d_offset, raw disparity units

  // Depth in millimetres along the IR optical axis for raw value `kd`, rounded; 0 when there is
  // no reading: kd = 2047, kd >= d_offset (at or beyond infinity), or z above 65535 mm.
  std::uint16_t depth_mm(int kd) const;
};

// The 2048-entry lookup table raw → mm of `model` (entry 2047 is 0).
std::array<std::uint16_t, 2048> kinect_depth_table(const KinectDisparityModel& model = {});

// Converts `n` raw samples to millimetres through `table`; samples above 2047 (which an 11-bit
// stream cannot hold) give 0.
void kinect_raw_to_mm(const std::uint16_t* raw, std::size_t n,
                      const std::array<std::uint16_t, 2048>& table, std::uint16_t* mm);

// --- Registration of depth to colour (2.1-2.3)
// ----------------------------------------------------

// p_colour = R · p_depth + t, metres, camera (optical) coordinates of each camera.
struct RigidTransform {
  std::array<double, 9> r{1, 0, 0, 0, 1, 0, 0, 0, 1};  // row-major rotation
  std::array<double, 3> t{0, 0, 0};                    // translation, metres
};

// The Kinect v1 IR (depth) camera at 640x480: f ≈ 580 px (the focal length of the disparity
// model), centre at the image centre. The pose members are unused.
CameraModel kinect_ir_camera();

// Nominal Kinect v1 IR → colour extrinsics: no rotation; the colour camera's centre is 2.5 cm to
// the right (+x, seen from the camera) of the IR camera's, so t = (−0.025, 0, 0).
RigidTransform kinect_ir_to_colour();

// Maps a depth image from the depth camera into the colour camera (2.3 then 2.1): each depth
// pixel is unprojected with the depth intrinsics (the Kinect reports z, so 2.3 is exact),
// moved by the extrinsics, and projected with the colour intrinsics to the nearest pixel. Where
// several depth pixels land on one colour pixel the nearer wins (z-buffer). Then one-pixel holes
// (a colour pixel with no reading whose left and right, or upper and lower, neighbours both have
// one and agree within kHoleFillTolerance) get the mean of those neighbours; wider holes and
// holes at depth discontinuities (the disocclusion shadow of a near object) stay 0, since
// inventing depth there would put points in mid-air.
class DepthRegistration {
 public:
  static constexpr double kHoleFillTolerance = 0.03;  // |a − b| ≤ 3 % of max(a, b)

  DepthRegistration(const CameraModel& depth_camera, const CameraModel& colour_camera,
                    const RigidTransform& depth_to_colour);

  // `depth_mm`: depth_camera.width*height samples, mm along the depth camera's z, 0 = none.
  // `out_mm`: colour_camera.width*height samples, mm along the colour camera's z, 0 = none.
  void apply(const std::uint16_t* depth_mm, std::uint16_t* out_mm);
  // The same from Kinect raw disparity, converted through `table` on the way (one pass).
  void apply_raw(const std::uint16_t* raw, const std::array<std::uint16_t, 2048>& table,
                 std::uint16_t* out_mm);

  const CameraModel& colour_camera() const { return colour_; }

 private:
  template <typename ToMm>
  void splat(const std::uint16_t* in, ToMm to_mm, std::uint16_t* out_mm);
  void fill_holes(std::uint16_t* out_mm) const;

  CameraModel depth_, colour_;
  RigidTransform extrinsics_;
  std::vector<float> ray_x_, ray_y_, ray_z_;  // R · K_depth⁻¹ · [u v 1] per depth pixel
  std::vector<std::uint16_t> scratch_;        // the z-buffered splat before hole filling
};

// --- Depth clean-up (2.4) ------------------------------------------------------------------------

// Sets readings outside [min_mm, max_mm] to 0 (in place). Returns how many it cleared (zeros
// already there are not counted).
std::size_t clear_out_of_range(std::uint16_t* depth_mm, std::size_t n, int min_mm, int max_mm);

// Median filter over a ksize x ksize window (3 or 5) that ignores zeros: each non-zero pixel gets
// the median of the non-zero readings in its window (clipped at the border; the lower median for
// an even count); a zero pixel stays zero, so the filter removes speckle without inventing depth
// in holes. `in` and `out` must not overlap.
void median_filter_depth(const std::uint16_t* in, std::uint16_t* out, int width, int height,
                         int ksize);

// The jump-edge filter of 2.6: for each point p (pixel unprojected through `camera`) and each of
// its 8 neighbours p_n with a reading, θ_n = arccos(|p|·sin φ_n / |p − p_n|), φ_n the apex angle
// between the two viewing rays; θ = max θ_n. By the law of sines θ_n is 90° minus the angle at
// p_n between the viewing ray and the segment to p: 0° for a surface facing the camera, 90° for a
// segment along the ray. Points with θ > threshold_deg are edge points (mixed pixels between a
// foreground and a background) and are set to 0 in `out`. `in` and `out` must not overlap.
// Returns how many points it removed.
//
// The default threshold, 85°, is set by the Kinect's depth quantisation: one raw disparity step
// is z² / (8·b·f) (26 mm at 3 m, 46 mm at 4 m) while neighbouring colour pixels are z/525 apart
// (5.7 mm at 3 m), so a flat wall facing the camera already shows θ ≈ 78° at 3 m and ≈ 81° at
// 4 m at the image centre, more towards the sides where the rays are oblique. Measured on
// quantised walls: 85° removes no point of a wall up to 4.9 m, and none in the middle third of
// the image up to 6.8 m; true jump edges are far above it (a hand 1 m in front of a wall gives
// θ ≈ 89.9°). Run the median filter first: the method is sensitive to noise (2.4).
constexpr double kJumpEdgeThresholdDeg = 85.0;
std::size_t jump_edge_filter(const std::uint16_t* in, std::uint16_t* out, const CameraModel& camera,
                             double threshold_deg = kJumpEdgeThresholdDeg);

// The clean-up chain in its order: out-of-range readings → 0, median filter, jump-edge filter.
struct DepthCleanupOptions {
  int min_mm = 400;                              // nearest trusted reading, mm (Kinect ≈ 0.4 m)
  int max_mm = 8000;                             // farthest trusted reading, mm
  int median_ksize = 3;                          // 3 or 5; 0 = no median filter
  double jump_edge_deg = kJumpEdgeThresholdDeg;  // 0 = no jump-edge filter
};
// Cleans `depth_mm` (camera.width*height samples, in place).
void clean_depth(std::vector<std::uint16_t>& depth_mm, const CameraModel& camera,
                 const DepthCleanupOptions& options = {});

// --- Points
// ---------------------------------------------------------------------------------------

// Pixel (u, v) with depth `depth_mm` (along z) to camera coordinates in metres (2.3).
inline Vec3 depth_pixel_to_point(const CameraModel& camera, double u, double v,
                                 std::uint16_t depth_mm) {
  return camera.unproject(u, v, depth_mm * 0.001);
}
// The point a frame's depth pixel sees, camera coordinates in metres; nullopt for no reading or
// a pixel outside the image.
std::optional<Vec3> frame_point(const Frame& frame, int u, int v);

// --- Colour
// ---------------------------------------------------------------------------------------

// RGB (libfreenect, PPM) to BGR (Frame) or back: swaps bytes 0 and 2 of each of `pixels` pixels.
void swap_red_blue(const std::uint8_t* in, std::uint8_t* out, std::size_t pixels);

}  // namespace hri
