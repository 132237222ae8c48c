// perception/imaging.h: disparity → mm, registration, clean-up, points.
#include "perception/imaging.h"

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <random>

namespace hri {
namespace {

constexpr int W = 640, H = 480;
std::size_t at(int u, int v) { return static_cast<std::size_t>(v) * W + u; }

TEST_CASE("Kinect disparity table follows 10.3 with the documented constants", "[imaging]") {
  const auto t = kinect_depth_table();
  CHECK(t[2047] == 0);
  CHECK(t[0] == 319);      // 8·0.075·580 / 1090 m
  CHECK(t[1000] == 3867);  // 348 / 90 m
  for (int kd : {100, 400, 700, 900, 1050})
    CHECK(t[kd] == std::lround(8 * 75.0 * 580 / (1090 - kd)));
  // Non-decreasing (mm steps are finer than one unit near kd = 0) until z passes 65535 mm (kd =
  // 1085), no reading from there on.
  for (int kd = 1; kd < 1085; ++kd) CHECK(t[kd] >= t[kd - 1]);
  CHECK(t[1084] == 58000);
  for (int kd = 1085; kd < 2048; ++kd) CHECK(t[kd] == 0);
  std::uint16_t raw[4] = {500, 2047, 4000, 0}, mm[4];
  kinect_raw_to_mm(raw, 4, t, mm);
  CHECK(mm[0] == t[500]);
  CHECK(mm[1] == 0);
  CHECK(mm[2] == 0);
  CHECK(mm[3] == t[0]);
}

TEST_CASE("Registration of a fronto-parallel plane keeps z and shifts by the baseline",
          "[imaging]") {
  const CameraModel ir = kinect_ir_camera(), colour;
  DepthRegistration reg(ir, colour, kinect_ir_to_colour());
  for (int z : {800, 1500, 3000}) {
    std::vector<std::uint16_t> in(W * H, static_cast<std::uint16_t>(z)), out(W * H);
    reg.apply(in.data(), out.data());
    // The plane covers the colour pixels that IR pixels map to: check its extent and value.
    const double shift = colour.fx * -0.025 / (z * 0.001);  // pixels, negative = left
    const int left =
        static_cast<int>(std::ceil((0 - ir.cx) * colour.fx / ir.fx + colour.cx + shift));
    const int right =
        static_cast<int>(std::floor((W - 1 - ir.cx) * colour.fx / ir.fx + colour.cx + shift));
    INFO("z " << z << " covers columns " << left << ".." << right);
    for (int v = 40; v < 440; v += 37) {
      for (int u = left + 1; u < right; ++u) REQUIRE(out[at(u, v)] == z);
      if (left > 1) CHECK(out[at(left - 2, v)] == 0);
      if (right < W - 2) CHECK(out[at(right + 2, v)] == 0);
    }
  }
}

TEST_CASE("Registration z-buffers so the nearer surface wins, and fills only 1-px holes",
          "[imaging]") {
  const CameraModel ir = kinect_ir_camera(), colour;
  DepthRegistration reg(ir, colour, kinect_ir_to_colour());
  // Background at 2 m, a near box at 0.8 m over IR columns 300..379.
  std::vector<std::uint16_t> in(W * H, 2000), out(W * H);
  for (int v = 200; v < 280; ++v)
    for (int u = 300; u < 380; ++u) in[at(u, v)] = 800;
  in[at(150, 100)] = 0;  // one missing reading on the background
  reg.apply(in.data(), out.data());
  // The box's footprint: colour column of IR column u at depth z.
  auto col = [&](int u, double z_m) {
    return (u - ir.cx) * colour.fx / ir.fx + colour.cx - colour.fx * 0.025 / z_m;
  };
  const int box_l = static_cast<int>(std::ceil(col(300, 0.8))),
            box_r = static_cast<int>(std::floor(col(379, 0.8)));
  // Background pixels from the box's right side land under the box too; the box must win.
  for (int u = box_l + 1; u < box_r; ++u) CHECK(out[at(u, 240)] == 800);
  // Right of the box, the background the box hid in the IR view is a shadow about
  // 525·0.025·(1/0.8 − 1/2) ≈ 9.8 px wide: no reading, and not filled.
  const int shadow_l = static_cast<int>(std::ceil(col(379, 0.8))) + 1;
  const int shadow_r = static_cast<int>(std::floor(col(380, 2.0))) - 1;
  REQUIRE(shadow_r - shadow_l >= 6);
  for (int u = shadow_l; u <= shadow_r; ++u) CHECK(out[at(u, 240)] == 0);
  // The single missing background reading leaves no hole in the colour image.
  const int hu = static_cast<int>(std::lround(col(150, 2.0)));
  const int hv = static_cast<int>(std::lround((100 - ir.cy) * colour.fy / ir.fy + colour.cy));
  for (int du = -2; du <= 2; ++du)
    for (int dv = -2; dv <= 2; ++dv) CHECK(out[at(hu + du, hv + dv)] == 2000);

  // A raw-disparity input gives the same as converting first.
  const auto table = kinect_depth_table();
  std::vector<std::uint16_t> raw(W * H), mm(W * H), a(W * H), b(W * H);
  std::mt19937 rng(3);
  for (auto& r : raw) r = static_cast<std::uint16_t>(rng() % 700 < 650 ? 600 + rng() % 300 : 2047);
  kinect_raw_to_mm(raw.data(), raw.size(), table, mm.data());
  reg.apply(mm.data(), a.data());
  reg.apply_raw(raw.data(), table, b.data());
  CHECK(a == b);
}

TEST_CASE("Median filter ignores zeros and removes speckle without filling holes", "[imaging]") {
  for (int k : {3, 5}) {
    std::vector<std::uint16_t> in(W * H, 1500), out(W * H);
    in[at(100, 100)] = 4000;                             // speckle
    in[at(200, 200)] = 0;                                // hole
    for (int u = 300; u < 310; ++u) in[at(u, 300)] = 0;  // a line of zeros next to a speckle
    in[at(305, 301)] = 900;
    median_filter_depth(in.data(), out.data(), W, H, k);
    CHECK(out[at(100, 100)] == 1500);
    CHECK(out[at(200, 200)] == 0);
    CHECK(out[at(201, 200)] == 1500);
    CHECK(out[at(305, 301)] == 1500);  // zeros did not drag the median down
    CHECK(out[at(0, 0)] == 1500);      // clipped window at the corner
  }
  // Lower median of an even count: window {1000, 2000} → 1000.
  std::vector<std::uint16_t> tiny = {1000, 2000, 0, 0}, o(4);
  median_filter_depth(tiny.data(), o.data(), 2, 2, 3);
  CHECK(o[0] == 1000);
  CHECK(o[1] == 1000);
}

// The median filter as specified, pixel by pixel: the reference for the row-wise version.
std::uint16_t reference_median(const std::vector<std::uint16_t>& in, int w, int h, int k, int u,
                               int v) {
  if (in[static_cast<std::size_t>(v) * w + u] == 0) return 0;
  std::vector<std::uint16_t> vals;
  for (int y = std::max(0, v - k / 2); y <= std::min(h - 1, v + k / 2); ++y)
    for (int x = std::max(0, u - k / 2); x <= std::min(w - 1, u + k / 2); ++x)
      if (in[static_cast<std::size_t>(y) * w + x] != 0)
        vals.push_back(in[static_cast<std::size_t>(y) * w + x]);
  std::sort(vals.begin(), vals.end());
  return vals[(vals.size() - 1) / 2];
}

TEST_CASE("Median filter equals the per-pixel definition on random images", "[imaging]") {
  std::mt19937 rng(11);
  for (int k : {3, 5}) {
    for (auto [w, h] : {std::pair{640, 480}, std::pair{7, 5}, std::pair{4, 3}}) {
      std::vector<std::uint16_t> in(static_cast<std::size_t>(w) * h), out(in.size());
      for (auto& d : in) {
        const auto r = rng() % 100;
        d = r < 5    ? 0
            : r < 10 ? static_cast<std::uint16_t>(60000 + rng() % 5000)
                     : static_cast<std::uint16_t>(500 + rng() % 3000);
      }
      for (int i = 0; i < 40; ++i)  // holes of a few pixels
        for (int j = 0; j < 6 && w > 6; ++j) in[(rng() % in.size() + j) % in.size()] = 0;
      median_filter_depth(in.data(), out.data(), w, h, k);
      std::size_t bad = 0;
      for (int v = 0; v < h; ++v)
        for (int u = 0; u < w; ++u)
          bad += out[static_cast<std::size_t>(v) * w + u] != reference_median(in, w, h, k, u, v);
      INFO("k " << k << " size " << w << "x" << h);
      CHECK(bad == 0);
    }
  }
}

// Equation 2.6 as written, in double with acos: the filter's reference.
double theta_deg(const std::vector<std::uint16_t>& d, const CameraModel& cam, int u, int v) {
  const Vec3 p = cam.unproject(u, v, d[at(u, v)] * 0.001);
  double best = -1;
  for (int dv = -1; dv <= 1; ++dv)
    for (int du = -1; du <= 1; ++du) {
      const int x = u + du, y = v + dv;
      if ((du == 0 && dv == 0) || x < 0 || y < 0 || x >= W || y >= H || d[at(x, y)] == 0) continue;
      const Vec3 q = cam.unproject(x, y, d[at(x, y)] * 0.001);
      const double phi = std::acos(std::clamp(dot(p, q) / (norm(p) * norm(q)), -1.0, 1.0));
      const double dist = norm(p - q);
      const double c = dist == 0 ? 1.0 : std::clamp(norm(p) * std::sin(phi) / dist, -1.0, 1.0);
      best = std::max(best, std::acos(c) * 180 / M_PI);
    }
  return best;
}

TEST_CASE("Jump-edge filter removes mixed pixels at a jump and keeps quantised walls",
          "[imaging]") {
  const CameraModel cam;
  const auto table = kinect_depth_table();
  // A wall facing the camera at 3 m, as the Kinect quantises it: the raw disparity of a slightly
  // slanted plane, so neighbouring columns step by one disparity unit now and then.
  std::vector<std::uint16_t> d(W * H), out(W * H);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) d[at(u, v)] = table[976 + u / 64];  // 2.9 .. 3.2 m
  const std::size_t wall_removed = jump_edge_filter(d.data(), out.data(), cam);
  CHECK(wall_removed == 0);
  // The same wall at 4.35 .. 4.9 m, the far end of what 85° keeps whole (imaging.h).
  std::vector<std::uint16_t> far(W * H);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) far[at(u, v)] = table[1010 + u / 64];
  CHECK(jump_edge_filter(far.data(), out.data(), cam) == 0);
  // A hand at 1 m in front of it, with a column of mixed pixels halfway between.
  for (int v = 200; v < 280; ++v) {
    for (int u = 300; u < 360; ++u) d[at(u, v)] = 1000;
    d[at(360, v)] = 2000;  // comet tail pixel
  }
  const std::size_t removed = jump_edge_filter(d.data(), out.data(), cam);
  CHECK(removed > 0);
  for (int v = 201; v < 279; ++v) {
    CHECK(out[at(360, v)] == 0);     // mixed pixel
    CHECK(out[at(359, v)] == 0);     // the hand's edge
    CHECK(out[at(361, v)] == 0);     // the wall's edge
    CHECK(out[at(330, v)] == 1000);  // inside the hand
    CHECK(out[at(420, v)] == d[at(420, v)]);
  }
  // Agrees with 2.6 as written (acos, double), away from the threshold itself.
  std::mt19937 rng(5);
  std::size_t compared = 0;
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      if (d[at(u, v)] == 0 || rng() % 8) continue;
      const double th = theta_deg(d, cam, u, v);
      if (std::abs(th - kJumpEdgeThresholdDeg) < 0.01) continue;
      ++compared;
      INFO("pixel " << u << "," << v << " theta " << th);
      REQUIRE((out[at(u, v)] == 0) == (th > kJumpEdgeThresholdDeg));
    }
  CHECK(compared > 30000);
}

TEST_CASE("clean_depth runs range, median and jump-edge in that order", "[imaging]") {
  const CameraModel cam;
  std::vector<std::uint16_t> d(W * H, 2500);
  d[at(10, 10)] = 300;    // too near
  d[at(20, 20)] = 9000;   // too far
  d[at(100, 100)] = 900;  // speckle: a lone point that the jump-edge filter alone would cut with
                          // its neighbours; the median filter removes it first
  clean_depth(d, cam);
  CHECK(d[at(10, 10)] == 0);
  CHECK(d[at(20, 20)] == 0);
  CHECK(d[at(100, 100)] == 2500);
  CHECK(d[at(101, 100)] == 2500);
  CHECK(d[at(300, 300)] == 2500);
}

TEST_CASE("Depth pixels to points in camera coordinates", "[imaging]") {
  CameraModel cam;
  Frame f = blank_frame(cam);
  f.depth_mm[at(400, 100)] = 2000;
  auto p = frame_point(f, 400, 100);
  REQUIRE(p);
  CHECK(p->z == Approx(2.0));
  CHECK(p->x == Approx((400 - cam.cx) * 2.0 / cam.fx));
  CHECK(p->y == Approx((100 - cam.cy) * 2.0 / cam.fy));
  const auto uv = cam.project(*p);
  CHECK(uv[0] == Approx(400));
  CHECK(uv[1] == Approx(100));
  CHECK_FALSE(frame_point(f, 10, 10));
  CHECK_FALSE(frame_point(f, -1, 10));
  CHECK_FALSE(frame_point(f, 640, 10));
  std::uint8_t rgb[6] = {1, 2, 3, 4, 5, 6}, bgr[6];
  swap_red_blue(rgb, bgr, 2);
  CHECK(bgr[0] == 3);
  CHECK(bgr[2] == 1);
  CHECK(bgr[5] == 4);
}

}  // namespace
}  // namespace hri
