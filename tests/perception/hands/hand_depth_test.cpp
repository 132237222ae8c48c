// Hand by depth (thesis 4.2.1): synthetic scenes with known geometry, then real NTU Kinect frames.
#include "perception/hands/hand_depth.h"

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <vector>

#include "perception/vision/depth_heads.h"
#include "perception/vision/ntu_dataset.h"
#include "perception/vision/skin_model.h"

using namespace hri;

namespace {

// Fills every pixel whose ray at depth z (metres) lands in the camera-frame rectangle
// [cx - w/2, cx + w/2] x [cy - h/2, cy + h/2] with that depth.
void fill_rect(Frame& f, double cx, double cy, double w, double h, double z) {
  for (int v = 0; v < f.height(); ++v)
    for (int u = 0; u < f.width(); ++u) {
      const Vec3 p = f.camera.unproject(u, v, z);
      if (std::abs(p.x - cx) <= w / 2 && std::abs(p.y - cy) <= h / 2)
        f.depth_mm[static_cast<std::size_t>(v) * f.width() + u] =
            static_cast<std::uint16_t>(std::lround(z * 1000));
    }
}

// A wall at 3 m, a body slab (0.45 x 0.9 m) at 2 m, optionally a hand (0.1 x 0.18 m) at 1.6 m.
Frame scene(bool hand) {
  Frame f = blank_frame(CameraModel{});
  fill_rect(f, 0, 0, 100, 100, 3.0);
  fill_rect(f, 0, 0.1, 0.45, 0.9, 2.0);
  if (hand) fill_rect(f, 0.05, -0.1, 0.10, 0.18, 1.6);
  return f;
}

// Isolated pixels at 0.8 m scattered over the frame (fixed LCG: the same every run).
void add_salt(Frame& f, int count) {
  std::uint32_t s = 12345;
  for (int i = 0; i < count; ++i) {
    s = s * 1664525u + 1013904223u;
    const std::size_t idx = (s >> 8) % f.depth_mm.size();
    f.depth_mm[idx] = 800;
  }
}

const std::string kNtu = HRI_SOURCE_DIR "/../shared/data/ntu-kinect-hand-gestures";

}  // namespace

TEST_CASE("A hand held before the body is found at its 3-D position") {
  const Frame f = scene(true);
  auto r = detect_hand_by_depth(f);
  REQUIRE(r.ok());
  REQUIRE(r->found);
  CHECK(r->depth_m == Approx(1.6).margin(1e-9));
  CHECK(std::abs(r->camera_position.x - 0.05) < 0.01);
  CHECK(std::abs(r->camera_position.y + 0.1) < 0.01);
  CHECK(std::abs(r->camera_position.z - 1.6) < 0.01);
  CHECK(r->rejected_bands == 0);
  // 0.1 m at 1.6 m is 525 * 0.1 / 1.6 = 32.8 px wide, 0.18 m is 59 px tall.
  CHECK(std::abs(r->box.w - 32.8) <= 1.5);
  CHECK(std::abs(r->box.h - 59.1) <= 1.5);
  CHECK(r->points == Approx(r->box.w * r->box.h).epsilon(0.01));
}

TEST_CASE("Noise pixels nearer than the hand are rejected as S1, the hand is still found") {
  Frame f = scene(true);
  add_salt(f, 400);
  auto r = detect_hand_by_depth(f);
  REQUIRE(r.ok());
  REQUIRE(r->found);
  CHECK(r->depth_m == Approx(1.6).margin(1e-9));
  CHECK(r->rejected_bands == 1);  // the 0.8 m band
  CHECK(std::abs(r->camera_position.x - 0.05) < 0.01);
  CHECK(std::abs(r->camera_position.y + 0.1) < 0.01);
  CHECK(std::abs(r->camera_position.z - 1.6) < 0.01);

  // Without 4.2's loop (the nearest band taken as it is) the salt would be the "hand".
  HandDepthOptions naive;
  naive.min_points = 1;
  naive.min_area_m2 = 0;
  auto n = detect_hand_by_depth(f, naive);
  REQUIRE(n.ok());
  CHECK(n->depth_m == Approx(0.8).margin(1e-9));
}

TEST_CASE("The threshold is an area: a patch smaller than a fist is noise, even when near") {
  Frame f = scene(true);
  fill_rect(f, -0.1, 0, 0.04, 0.04, 1.0);  // 0.0016 m^2: 441 px at 1 m, the threshold is 1,654
  auto r = detect_hand_by_depth(f);
  REQUIRE(r.ok());
  REQUIRE(r->found);
  CHECK(r->depth_m == Approx(1.6).margin(1e-9));
  CHECK(r->rejected_bands == 1);
  // A larger patch at 1 m (0.08 x 0.1 m) is big enough and wins: the method takes the nearest.
  fill_rect(f, -0.1, 0, 0.08, 0.10, 1.0);
  r = detect_hand_by_depth(f);
  REQUIRE(r.ok());
  CHECK(r->depth_m == Approx(1.0).margin(1e-9));
}

TEST_CASE("A rejected band is excluded whole: d_min moves beyond d_min + T (4.1-4.2 as read)") {
  Frame f = blank_frame(CameraModel{});
  fill_rect(f, 0, 0, 100, 100, 3.0);
  add_salt(f, 200);  // at 0.8 m
  // Patch A (0.06 x 0.06 m, ~1,300 px) at 0.87 m lies inside the salt's band [0.80, 0.88] m;
  // patch B (0.05 x 0.06 m, ~1,000 px) beside it at 0.90 m. Salt + A (~1,500 px) is under the
  // threshold at 0.80 m (2,584 px): the whole band is S1, A with it. The next d_min is B's,
  // whose band alone (~1,000 px) is under its threshold (2,042 px), so the wall is reported. Had
  // 4.2 dropped only the points at d_min, d_min = 0.87 m would hold A + B (~2,300 px, threshold
  // 2,185 px) and be taken as the hand.
  fill_rect(f, -0.04, 0, 0.06, 0.06, 0.87);
  fill_rect(f, 0.04, 0, 0.05, 0.06, 0.90);
  auto r = detect_hand_by_depth(f);
  REQUIRE(r.ok());
  REQUIRE(r->found);
  CHECK(r->depth_m == Approx(3.0).margin(1e-9));
  CHECK(r->rejected_bands == 2);
}

TEST_CASE("No hand in front: the nearest big enough surface (the body) is reported") {
  Frame f = scene(false);
  add_salt(f, 400);
  auto r = detect_hand_by_depth(f);
  REQUIRE(r.ok());
  REQUIRE(r->found);  // the method assumes the hand is the nearest thing
  CHECK(r->depth_m == Approx(2.0).margin(1e-9));
  CHECK(std::abs(r->camera_position.x) < 0.01);
  CHECK(std::abs(r->camera_position.y - 0.1) < 0.01);
}

TEST_CASE("The region of interest limits the search") {
  const Frame f = scene(true);
  HandDepthOptions o;
  o.roi = {0, 0, 300, 480};  // part of the body (u ~ 260..378), not the hand (u ~ 336..369)
  auto r = detect_hand_by_depth(f, o);
  REQUIRE(r.ok());
  REQUIRE(r->found);
  CHECK(r->depth_m == Approx(2.0).margin(1e-9));
  CHECK(r->box.x + r->box.w <= 300);
  o.roi = {700, 0, 50, 50};
  CHECK(detect_hand_by_depth(f, o).status().code() == Status::Code::kInvalidArgument);
}

TEST_CASE("Empty frames find nothing; malformed frames and options are InvalidArgument") {
  Frame f = blank_frame(CameraModel{});
  auto r = detect_hand_by_depth(f);
  REQUIRE(r.ok());
  CHECK_FALSE(r->found);
  add_salt(f, 400);  // only noise
  r = detect_hand_by_depth(f);
  REQUIRE(r.ok());
  CHECK_FALSE(r->found);
  fill_rect(f, 0, 0, 100, 100, 4.5);  // beyond max_depth_m
  r = detect_hand_by_depth(f);
  REQUIRE(r.ok());
  CHECK_FALSE(r->found);

  Frame bad = blank_frame(CameraModel{});
  bad.depth_mm.resize(100);
  auto e = detect_hand_by_depth(bad);
  CHECK(e.status().code() == Status::Code::kInvalidArgument);
  HandDepthOptions o;
  o.thickness_m = 0;
  CHECK(detect_hand_by_depth(f, o).status().code() == Status::Code::kInvalidArgument);
}

TEST_CASE("NTU frames: the hand is nearer than the person and hand-sized") {
  if (!std::filesystem::exists(kNtu + "/Image")) {
    WARN("skipped: " << kNtu << " is absent (../shared/data not installed)");
    return;
  }
  auto cases = list_ntu_cases(kNtu);
  REQUIRE(cases.ok());
  REQUIRE(cases->size() >= 400);
  auto skin = SkinModel::builtin();
  REQUIRE(skin.ok());
  int n = 0, found = 0, nearer = 0, sized = 0, sized_px = 0, skin_at_mean = 0, with_head = 0,
      before_head = 0;
  double skin_fraction_sum = 0;
  for (const NtuCase& c : *cases) {
    if (c.subject != "P1" && c.subject != "P2" && c.subject != "P3" && c.subject != "P4") continue;
    auto f = load_ntu_frame(c);
    REQUIRE(f.ok());
    ++n;
    auto r = detect_hand_by_depth(*f);
    REQUIRE(r.ok());
    if (!r->found) continue;
    ++found;
    // The person's median depth: the median of the valid depths within 1 m behind the hand
    // (the person and what touches them; the room's walls are farther).
    std::vector<int> d;
    for (std::uint16_t z : f->depth_mm)
      if (z > 0 && z <= r->depth_m * 1000 + 1000) d.push_back(z);
    std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
    const double person_m = d[d.size() / 2] / 1000.0;
    if (r->camera_position.z < person_m) ++nearer;
    // Hand-sized: 20-150 px at 1 m (0.038-0.286 m), scaled to the hand's depth (the NTU hands
    // are at ~0.7-0.9 m, where a 0.2 m hand with its wrist is ~140-160 px).
    const double px_at_1m = r->camera_position.z;  // box pixels times this: pixels at 1 m
    if (r->box.w >= 20 && r->box.w <= 150 && r->box.h >= 20 && r->box.h <= 150) ++sized_px;
    if (r->box.w * px_at_1m >= 20 && r->box.w * px_at_1m <= 150 && r->box.h * px_at_1m >= 20 &&
        r->box.h * px_at_1m <= 150)
      ++sized;
    const auto heads = find_depth_heads(*f);
    if (!heads.empty()) {
      ++with_head;
      if (r->camera_position.z < heads.front().depth_m - 0.1) ++before_head;
    }
    const int u = static_cast<int>(std::lround(r->u)), v = static_cast<int>(std::lround(r->v));
    const std::uint8_t* p = f->bgr.data() + (static_cast<std::size_t>(v) * f->width() + u) * 3;
    if (skin->is_skin(p[0], p[1], p[2])) ++skin_at_mean;
    // The share of the hand's points whose colour is skin.
    const auto mask = skin->skin_mask(*f);
    int in = 0, sk = 0;
    for (std::size_t i = 0; i < f->depth_mm.size(); ++i) {
      const int z = f->depth_mm[i];
      if (z >= r->depth_m * 1000 - 0.5 && z <= r->depth_m * 1000 + 80.5) {
        ++in;
        if (mask[i]) ++sk;
      }
    }
    skin_fraction_sum += in ? static_cast<double>(sk) / in : 0;
  }
  INFO("frames " << n);
  WARN("NTU P1-P4 hand by depth: frames "
       << n << ", found " << found << ", nearer than the person's median depth " << nearer
       << ", box 20-150 px " << sized_px << ", box 20-150 px at 1 m " << sized
       << ", with a depth head " << with_head << " of which hand > 0.1 m before the head "
       << before_head << ", skin at the mean pixel " << skin_at_mean
       << ", mean share of skin among hand points " << skin_fraction_sum / std::max(1, found));
  REQUIRE(n == 400);
  CHECK(found == n);
  CHECK(nearer >= 0.9 * n);
  // A lower bound, not tuned: 349 of 400 when written; the misses are bands that hold the wrist
  // or forearm too (boxes up to ~180 px tall at 0.78 m).
  CHECK(sized >= 0.8 * n);
  CHECK(before_head >= 0.9 * with_head);
  CHECK(skin_at_mean >= 0.5 * n);
}
