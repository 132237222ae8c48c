// The renderer and its sensor model: determinism, geometry against the truth, the disparity
// noise model, missing depth, and that real OpenCV detectors see the rendered people.
#include "perception/sim/render.h"

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/objdetect.hpp>

#include "perception/sim/body.h"
#include "perception/sim/sim_source.h"
#include "perception/source_kinds.h"
#include "sim_test_util.h"

using nlohmann::json;
using namespace hri;
using namespace hri::sim;

namespace {

using simtest::vec;

cv::Mat bgr_of(const Frame& f) {
  return cv::Mat(f.height(), f.width(), CV_8UC3, const_cast<std::uint8_t*>(f.bgr.data()));
}

// Depth readings (metres) in a square patch, zeros included as 0.
std::vector<double> depth_patch(const Frame& f, int cu, int cv_, int half) {
  std::vector<double> out;
  for (int v = cv_ - half; v <= cv_ + half; ++v)
    for (int u = cu - half; u <= cu + half; ++u)
      if (u >= 0 && v >= 0 && u < f.width() && v < f.height())
        out.push_back(f.depth_at(u, v) / 1000.0);
  return out;
}

double stddev(const std::vector<double>& v, double mean) {
  double s = 0;
  for (double x : v) s += (x - mean) * (x - mean);
  return std::sqrt(s / std::max<std::size_t>(1, v.size() - 1));
}

json wall_scenario(double wall_x, double camera_height = 1.0) {
  json j = simtest::base_scenario(1);
  j["room"] = {{"min", {-0.5, -2.5}}, {"max", {wall_x, 2.5}}};
  j["camera"] = {{"height_m", camera_height}};
  return j;
}

}  // namespace

TEST_CASE("The same scenario and seed give byte-identical frames", "[sim][render]") {
  SourceOptions o = simtest::fast_options(7);
  auto a = open_sim_source("demo", o);
  auto b = open_sim_source("demo", o);
  o.seed = 8;
  auto c = open_sim_source("demo", o);
  REQUIRE((a.ok() && b.ok() && c.ok()));
  int differing = 0;
  for (int i = 0; i < 150; ++i) {
    auto fa = simtest::next_frame(**a), fb = simtest::next_frame(**b),
         fc = simtest::next_frame(**c);
    REQUIRE(fa->bgr == fb->bgr);
    REQUIRE(fa->depth_mm == fb->depth_mm);
    if (fa->bgr != fc->bgr) ++differing;
  }
  CHECK(differing == 150);
}

TEST_CASE("The rendered head is where the truth says it is", "[sim][render]") {
  auto src = open_sim("demo", simtest::fast_options());
  REQUIRE(src.ok());
  const BodyDims d = body_dims((*src)->scenario().people[0]);
  int checked = 0;
  for (int i = 0; i < 1000; ++i) {
    auto f = simtest::next_frame(**src);
    if (i % 10) continue;
    const json t = simtest::truth_of(*f);
    const json& p = t["people"][0];
    if (!p["visible"].get<bool>() || !p["head"]["frontal"].get<bool>()) continue;
    if (p["head"]["to_camera_deg"].get<double>() > 20) continue;
    const Vec3 hc = f->camera.to_camera(vec(p["head"]["position"]));
    const auto px = f->camera.project(hc);
    const int u = static_cast<int>(std::lround(px[0])), v = static_cast<int>(std::lround(px[1]));
    if (u < 2 || v < 2 || u > 637 || v > 477) continue;
    auto patch = depth_patch(*f, u, v, 1);
    patch.erase(std::remove(patch.begin(), patch.end(), 0.0), patch.end());
    REQUIRE(patch.size() >= 3);
    std::nth_element(patch.begin(), patch.begin() + patch.size() / 2, patch.end());
    const double measured = patch[patch.size() / 2];
    // The ray to the head centre meets the face about one head depth in front of it.
    INFO("frame " << i << " head z " << hc.z);
    CHECK(std::abs(measured - (hc.z - d.head_depth)) < 0.05);
    ++checked;
  }
  CHECK(checked >= 40);
}

TEST_CASE("Depth noise on a flat wall grows with distance as the disparity model predicts",
          "[sim][render][noise]") {
  std::vector<double> sigmas;
  for (double wall : {1.5, 3.5}) {
    auto src = simtest::source_from(wall_scenario(wall));
    std::vector<double> errs;
    for (int i = 0; i < 5; ++i) {
      auto f = simtest::next_frame(*src);
      for (double z : depth_patch(*f, 320, 240, 50)) {
        REQUIRE(z > 0);
        errs.push_back(z - wall);
      }
    }
    double mean = 0;
    for (double e : errs) mean += e;
    mean /= errs.size();
    const double sd = stddev(errs, mean);
    const double predicted = predicted_depth_sigma_m(src->scenario().sensor, wall);
    std::cout << "sim noise: wall " << wall << " m: sigma " << sd * 1000 << " mm (predicted "
              << predicted * 1000 << " mm), bias " << mean * 1000 << " mm\n";
    CHECK(sd == Approx(predicted).epsilon(0.25));
    CHECK(std::abs(mean) < 0.5 * predicted + 0.002);
    sigmas.push_back(sd);
  }
  // (3.5 / 1.5)² = 5.44: depth error grows with the square of the distance.
  CHECK(sigmas[1] / sigmas[0] == Approx(5.44).epsilon(0.25));
}

TEST_CASE("Depth is missing out of range, at occlusion edges and on dark or glass surfaces",
          "[sim][render][noise]") {
  SECTION("beyond max depth and nearer than min depth") {
    for (double wall : {5.0, 0.4}) {
      auto f = simtest::next_frame(*simtest::source_from(wall_scenario(wall)));
      for (double z : depth_patch(*f, 320, 240, 20)) CHECK(z == 0);
    }
  }
  SECTION("a band behind the silhouette and dark clothing") {
    json j = wall_scenario(4.0);
    json dark = simtest::standing_person(2.0);
    dark["shirt"] = "black";
    dark["imperfection"] = {{"sway_m", 0.0}};
    j["people"] = json::array({dark});
    auto src = simtest::source_from(j);
    auto f = simtest::next_frame(*src);
    const json p = simtest::truth_of(*f)["people"][0];
    const Vec3 chest = 0.5 * (vec(p["joints"]["neck"]) + vec(p["joints"]["pelvis"]));
    const auto px = f->camera.project(f->camera.to_camera(chest));
    const int u0 = static_cast<int>(px[0]), v0 = static_cast<int>(px[1]);
    int zeros = 0, n = 0;
    for (double z : depth_patch(*f, u0, v0, 6)) zeros += z == 0, ++n;
    const double frac = static_cast<double>(zeros) / n;
    INFO("dark dropout fraction " << frac);
    CHECK(frac == Approx(src->scenario().sensor.dark_dropout).margin(0.15));
    // Walk right along the head row (skin, no dropout) from the head centre to the wall.
    const auto hp = f->camera.project(f->camera.to_camera(vec(p["head"]["position"])));
    const int hv = static_cast<int>(hp[1]);
    int u = static_cast<int>(hp[0]);
    while (u < 639 && f->depth_at(u, hv) > 0 && f->depth_at(u, hv) < 3000) ++u;
    // The first pixels past the head read 0, then the wall.
    int band = 0;
    while (u + band < 639 && f->depth_at(u + band, hv) == 0) ++band;
    CHECK(band == src->scenario().sensor.edge_band_px);
    CHECK(f->depth_at(u + band, hv) > 3800);
  }
  SECTION("glass") {
    json j = wall_scenario(4.0);
    j["objects"] = json::array({{{"id", "b"},
                                 {"type", "bottle"},
                                 {"position", {1.2, 0.0, 0.8}},
                                 {"size", {0.1, 0.1, 0.3}},
                                 {"material", "glass"}},
                                {{"id", "c"},
                                 {"type", "box"},
                                 {"position", {1.2, 0.4, 0.8}},
                                 {"size", {0.15, 0.15, 0.2}}}});
    auto f = simtest::next_frame(*simtest::source_from(j));
    const CameraModel& cam = f->camera;
    auto zeros_at = [&](Vec3 p) {
      const auto px = cam.project(cam.to_camera(p));
      int zeros = 0, n = 0;
      for (double z : depth_patch(*f, static_cast<int>(px[0]), static_cast<int>(px[1]), 3))
        zeros += z == 0, ++n;
      return static_cast<double>(zeros) / n;
    };
    CHECK(zeros_at({1.2, 0.0, 0.9}) > 0.8);
    CHECK(zeros_at({1.2, 0.4, 0.9}) == 0.0);
  }
}

TEST_CASE("Colour noise and uneven light", "[sim][render][noise]") {
  auto f = simtest::next_frame(*simtest::source_from(wall_scenario(3.0)));
  cv::Mat img = bgr_of(*f);
  cv::Scalar mean, sd;
  cv::meanStdDev(img(cv::Rect(315, 235, 10, 10)), mean, sd);
  CHECK(sd[1] > 2.0);
  CHECK(sd[1] < 4.5);
  const double left = cv::mean(img(cv::Rect(40, 230, 20, 20)))[1];
  const double right = cv::mean(img(cv::Rect(580, 230, 20, 20)))[1];
  CHECK(right / left > 1.08);  // light_gradient 0.15 along +u
  const double centre = cv::mean(img(cv::Rect(310, 230, 20, 20)))[1];
  const double corner = cv::mean(img(cv::Rect(600, 100, 20, 20)))[1];
  CHECK(corner < centre);  // vignetting
}

TEST_CASE("Rendered hands and forearms are skin-coloured for every skin tone", "[sim][render]") {
  for (const char* tone : {"light", "light_medium", "medium", "medium_dark", "dark"}) {
    json j = wall_scenario(4.2);
    json p = simtest::standing_person(2.0, tone);
    p["imperfection"] = {{"sway_m", 0.0}};
    j["people"] = json::array({p});
    j["script"] = json::array(
        {{{"t", 0}, {"action", "hold_posture"}, {"posture", "open_palm"}, {"duration_s", 3}}});
    auto src = simtest::source_from(j);
    FramePtr f;
    for (int i = 0; i < 20; ++i) f = simtest::next_frame(*src);  // past the raise
    const json t = simtest::truth_of(*f)["people"][0];
    const cv::Mat img = bgr_of(*f);
    auto lab_at = [&](Vec3 p3) {
      const auto px = f->camera.project(f->camera.to_camera(p3));
      const cv::Scalar m =
          cv::mean(img(cv::Rect(static_cast<int>(px[0]) - 1, static_cast<int>(px[1]) - 1, 3, 3)));
      cv::Mat one(1, 1, CV_8UC3, cv::Scalar(m[0], m[1], m[2])), lab;
      cv::cvtColor(one, lab, cv::COLOR_BGR2Lab);
      const cv::Vec3b v = lab.at<cv::Vec3b>(0, 0);
      return std::array<double, 2>{v[1] - 128.0, v[2] - 128.0};
    };
    const Vec3 hand = vec(t["hands"]["right"]["position"]);
    const Vec3 forearm = 0.5 * (vec(t["joints"]["elbow_l"]) + vec(t["joints"]["wrist_l"]));
    for (const auto& [what, ab] :
         {std::pair{"hand", lab_at(hand)}, std::pair{"forearm", lab_at(forearm)}}) {
      INFO(tone << " " << what << " a*=" << ab[0] << " b*=" << ab[1]);
      CHECK(ab[0] > 5);
      CHECK(ab[0] < 30);
      CHECK(ab[1] > 8);
      CHECK(ab[1] < 35);
    }
  }
}

TEST_CASE("OpenCV's Haar cascade finds the rendered frontal faces, not turned-away ones",
          "[sim][render][face]") {
  cv::CascadeClassifier cascade("/usr/share/opencv4/haarcascades/haarcascade_frontalface_alt2.xml");
  REQUIRE_FALSE(cascade.empty());
  // Plain grey levels: the cascade normalises each window's contrast itself. (A global
  // equalizeHist crushes dark faces in a bright room; its rates are printed for information.)
  auto detect = [&](const Frame& f, bool equalise = false) {
    cv::Mat gray;
    cv::cvtColor(bgr_of(f), gray, cv::COLOR_BGR2GRAY);
    if (equalise) cv::equalizeHist(gray, gray);
    std::vector<cv::Rect> faces;
    cascade.detectMultiScale(gray, faces, 1.1, 3, 0, cv::Size(20, 20));
    return faces;
  };
  // A detection counts when it contains the projected head centre.
  auto hits_head = [](const std::vector<cv::Rect>& faces, const Frame& f, const json& person) {
    const auto px = f.camera.project(f.camera.to_camera(vec(person["head"]["position"])));
    for (const cv::Rect& r : faces)
      if (r.contains(cv::Point(static_cast<int>(px[0]), static_cast<int>(px[1])))) return true;
    return false;
  };
  int total_found = 0, total = 0, false_pos = 0;
  for (const char* tone : {"light", "light_medium", "medium", "medium_dark", "dark"}) {
    for (double dist : {1.2, 1.6, 2.0, 2.5, 3.0, 3.5}) {
      json j = simtest::base_scenario(3);
      j["camera"] = {{"height_m", 1.3}};
      j["people"] = json::array({simtest::standing_person(dist, tone)});
      auto src =
          simtest::source_from(j, simtest::fast_options(static_cast<std::uint64_t>(dist * 10)));
      int found = 0, found_eq = 0, n = 0;
      for (int i = 0; i < 64; ++i) {
        auto f = simtest::next_frame(*src);
        if (i % 8) continue;
        const json p = simtest::truth_of(*f)["people"][0];
        CHECK_FALSE(p["face_box"].is_null());
        const auto faces = detect(*f);
        const bool hit = hits_head(faces, *f, p);
        found += hit;
        found_eq += hits_head(detect(*f, true), *f, p);
        false_pos += static_cast<int>(faces.size()) - (hit ? 1 : 0);
        ++n;
      }
      std::cout << "sim haar: " << tone << " at " << dist << " m: " << found << "/" << n
                << " (after equalizeHist " << found_eq << "/" << n << ")\n";
      CHECK(found >= n - 1);
      total_found += found;
      total += n;
    }
  }
  std::cout << "sim haar: frontal " << total_found << "/" << total << ", false positives "
            << false_pos << "\n";
  CHECK(false_pos <= total / 20);

  int turned_found = 0, turned = 0;
  for (const char* tone : {"light", "medium", "dark"}) {
    for (double dist : {1.5, 2.5}) {
      json j = simtest::base_scenario(2);
      j["camera"] = {{"height_m", 1.3}};
      j["people"] = json::array({simtest::standing_person(dist, tone)});
      j["script"] = json::array({{{"t", 0}, {"action", "turn_head"}, {"yaw_deg", 90}}});
      auto src = simtest::source_from(j);
      for (int i = 0; i < 48; ++i) {
        auto f = simtest::next_frame(*src);
        if (i % 8) continue;
        const json p = simtest::truth_of(*f)["people"][0];
        CHECK(p["face_box"].is_null());
        turned_found += hits_head(detect(*f), *f, p);
        ++turned;
      }
    }
  }
  std::cout << "sim haar: head turned 90 deg " << turned_found << "/" << turned << "\n";
  CHECK(turned_found == 0);
}
