// Pointing vectors (thesis 5.2-5.3, 5.5): the line fits, the sign fix and the elongation test on
// point clouds with known answers; the meaningful and stable rules on scripted per-frame
// streams through the real stage; quality and the floor spot by hand; bad gaze samples; and the
// whole chain (face tracker, presence, hands, pointing) on the simulator's `pointing` scenario.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <random>

#include "perception/hands/hands_stage.h"
#include "perception/pointing/pointing_eval.h"
#include "perception/pointing/pointing_stage.h"
#include "perception/pointing/pointing_vectors.h"
#include "perception/sim/scenario.h"
#include "perception/source_kinds.h"
#include "perception/vision/face_tracker.h"

using namespace hri;

namespace {

Vec3 unit(Vec3 v) { return (1.0 / norm(v)) * v; }

// Points along `dir` through `c` over `length`, scattered by `sigma` across it.
std::vector<Vec3> line_points(Vec3 c, Vec3 dir, double length, int n, double sigma,
                              std::mt19937_64& rng) {
  std::uniform_real_distribution<double> along(-length / 2, length / 2);
  std::normal_distribution<double> across(0, sigma);
  std::vector<Vec3> out;
  for (int i = 0; i < n; ++i)
    out.push_back(c + along(rng) * unit(dir) + Vec3{across(rng), across(rng), across(rng)});
  return out;
}

}  // namespace

TEST_CASE("PCA recovers the axis of an elongated cloud", "[pointing]") {
  std::mt19937_64 rng(3);
  const Vec3 dir = unit({1, 2, -0.5});
  auto pts = line_points({0.3, 0.1, 1.2}, dir, 0.26, 200, 0.01, rng);
  auto f = fit_line_pca(pts);
  REQUIRE(f.ok());
  CHECK(std::min(angle_deg(f->direction, dir), angle_deg(-1.0 * f->direction, dir)) < 2.0);
  CHECK(f->eigen[0] >= f->eigen[1]);
  CHECK(f->eigen[1] >= f->eigen[2]);
  CHECK(f->eigen_ratio() > 20);
  CHECK_FALSE(fit_line_pca({{0, 0, 0}, {1, 0, 0}}).ok());
}

TEST_CASE("RANSAC finds the line that outliers pull plain PCA off (Figure 5-4)", "[pointing]") {
  std::mt19937_64 rng(5);
  const Vec3 dir = unit({1, 0, 0.2});
  auto pts = line_points({0, 0, 0}, dir, 0.3, 80, 0.008, rng);
  // A cluster of outliers off to one side (a torso patch, the other hand).
  std::normal_distribution<double> g(0, 0.03);
  for (int i = 0; i < 60; ++i) pts.push_back(Vec3{0.05 + g(rng), 0.25 + g(rng), g(rng)});
  auto plain = fit_line_pca(pts);
  REQUIRE(plain.ok());
  const double plain_err =
      std::min(angle_deg(plain->direction, dir), angle_deg(-1.0 * plain->direction, dir));
  RansacOptions o;
  o.inlier_m = 0.025;
  o.iterations = 60;
  auto robust = fit_line_ransac(pts, o);
  REQUIRE(robust.ok());
  const double robust_err =
      std::min(angle_deg(robust->direction, dir), angle_deg(-1.0 * robust->direction, dir));
  INFO("plain PCA " << plain_err << "°, RANSAC " << robust_err << "°");
  CHECK(plain_err > 20);
  CHECK(robust_err < 3);
  CHECK(robust->inliers >= 70);
  CHECK(robust->inliers < 100);
}

TEST_CASE("The sign is fixed by the face-to-hand vector", "[pointing]") {
  const Vec3 face{2, 0, 1.6}, hand{1.5, -0.2, 1.3};
  const Vec3 toward_face = unit(face - hand);
  const Vec3 fixed = fix_sign(toward_face, face, hand);
  CHECK(dot(fixed, hand - face) > 0);
  CHECK(angle_deg(fixed, -1.0 * toward_face) < 1e-9);
  const Vec3 already = unit(hand - face);
  CHECK(angle_deg(fix_sign(already, face, hand), already) < 1e-9);
}

TEST_CASE("A cloud without elongation is rejected by the eigenvalue ratio", "[pointing]") {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> g(0, 0.04);
  std::vector<Vec3> blob;
  for (int i = 0; i < 200; ++i) blob.push_back({g(rng), g(rng), 0.5 * g(rng)});
  auto f = fit_line_ransac(blob, RansacOptions{});
  REQUIRE(f.ok());
  const PointingOptions defaults;
  CHECK(f->eigen_ratio() < defaults.min_eigen_ratio);
  auto arm = line_points({0, 0, 0}, {0, 1, 0}, 0.26, 200, 0.012, rng);
  auto fa = fit_line_ransac(arm, RansacOptions{});
  REQUIRE(fa.ok());
  CHECK(fa->eigen_ratio() > defaults.min_eigen_ratio);
}

TEST_CASE("Quality 5.5 with hand-computed numbers", "[pointing]") {
  StabilityOptions o;  // w 0.8 / 0.2, MAX_D 2 s, MIN_v 7.6e-5
  // d = 1 s: 0.8 · 0.5; v = 2 MIN_v: 0.2 · 0.5.
  CHECK(pointing_quality(1.0, 2 * 7.6e-5, o) == Approx(0.5));
  // Longer than MAX_D and steadier than MIN_v: both terms saturate.
  CHECK(pointing_quality(3.0, 1e-6, o) == Approx(1.0));
  // d = 1.5 s, v = 4 MIN_v: 0.8 · 0.75 + 0.2 · 0.25 = 0.65.
  CHECK(pointing_quality(1.5, 4 * 7.6e-5, o) == Approx(0.65));
}

TEST_CASE("The floor spot is where the ray meets z = 0", "[pointing]") {
  auto s = floor_spot({1, 0, 1.5}, unit({1, 0, -1}));
  REQUIRE(s);
  CHECK(s->x == Approx(2.5));
  CHECK(s->y == Approx(0).margin(1e-12));
  auto s2 = floor_spot({2, 1, 1.2}, {-0.6, 0.3, -0.4});
  REQUIRE(s2);
  CHECK(s2->x == Approx(2 - 0.6 * 3));
  CHECK(s2->y == Approx(1 + 0.3 * 3));
  CHECK_FALSE(floor_spot({1, 0, 1.5}, {1, 0, 0}));
  CHECK_FALSE(floor_spot({1, 0, 1.5}, {1, 0, 0.2}));
}

namespace {

// Scripted per-frame input to the real stage: one person whose face is at `eye` (minus the
// eye correction) and whose right hand follows hand_at(t); a blank frame (no depth, so no
// forearm): only the eye-hand line runs.
struct Script {
  PointingOptions options;
  std::unique_ptr<PointingStage> stage;
  std::vector<Event> events;
  Vec3 eye{2.5, 0, 1.65};
  Frame frame = blank_frame(CameraModel{});
  std::int64_t t0 = 1'700'000'000'000'000;

  Script() {
    options.forearm_enabled = false;
    auto s = PointingStage::create(options);
    REQUIRE(s.ok());
    stage = std::move(*s);
  }
  // Frames at 30 fps over [from_s, to_s) with the hand at hand(t) (none: hand lost).
  template <class F>
  void run(double from_s, double to_s, F hand) {
    for (int i = static_cast<int>(std::lround(from_s * 30)); i < std::lround(to_s * 30); ++i) {
      const double t = i / 30.0;
      frame.time_us = t0 + static_cast<std::int64_t>(std::llround(t * 1e6));
      std::map<std::string, PersonState> people;
      PersonState p;
      p.person_id = "person-1";
      p.position = eye - Vec3{0, 0, options.eye_up_m};
      p.camera_position = frame.camera.to_camera(p.position);
      p.face_visible = true;
      people[p.person_id] = p;
      std::map<std::string, std::array<HandState, 2>> hands;
      std::array<HandState, 2> hs{};
      hs[0].side = HandSide::kLeft;
      hs[1].side = HandSide::kRight;
      if (auto h = hand(t)) {
        hs[1].tracked = true;
        hs[1].room_m = *h;
        hs[1].camera_m = frame.camera.to_camera(*h);
      }
      hands[p.person_id] = hs;
      for (Event& e : stage->process(frame, people, hands)) events.push_back(std::move(e));
    }
  }
  std::int64_t at(double t) const { return t0 + static_cast<std::int64_t>(std::llround(t * 1e6)); }
};

const Vec3 kDown{2.5, -0.25, 0.9};     // hand hanging by the side
const Vec3 kPointed{1.95, -0.3, 1.4};  // arm out towards the camera's left

}  // namespace

TEST_CASE("A 1.2 s hold with tremor within 3 degrees is one vector dated output - duration",
          "[pointing]") {
  Script s;
  s.run(0, 1.0, [](double) { return std::optional<Vec3>(kDown); });
  // Held from 1.0 to 2.2 s with a 1 cm, 4 Hz tremor (~1° at 0.6 m from the eyes).
  s.run(1.0, 2.2, [](double t) {
    return std::optional<Vec3>(kPointed +
                               Vec3{0, 0.01 * std::sin(25 * t), 0.01 * std::cos(19 * t)});
  });
  s.run(2.2, 3.0, [](double) { return std::optional<Vec3>(kDown); });
  REQUIRE(s.events.size() == 1);
  const Event& e = s.events[0];
  CHECK(e.type == kPointingVector);
  const auto v = e.payload.get<PointingVector>();
  CHECK(v.method == "eye_hand");
  CHECK(v.hand == "right");
  CHECK(v.person_id == "person-1");
  CHECK(v.duration_s == Approx(1.2).margin(0.1));
  // Output when the (median-filtered) hand dropped; occurred_at = output − duration.
  CHECK(v.output_at >= s.at(2.2));
  CHECK(v.output_at <= s.at(2.3));
  CHECK(e.occurred_at == v.output_at - static_cast<std::int64_t>(std::llround(v.duration_s * 1e6)));
  CHECK(e.occurred_at == Approx(static_cast<double>(s.at(1.0))).margin(0.1e6));
  CHECK(angle_deg({v.direction.x, v.direction.y, v.direction.z}, kPointed - s.eye) < 1.5);
  CHECK(v.variance > 0);
  CHECK(v.variance < std::pow(3 * 3.14159 / 180, 2));
  CHECK(v.quality > 0.4);
  CHECK(v.quality <= 1.0);
  REQUIRE(v.floor);  // the eye-hand ray goes down to the floor
  CHECK(v.eye.z == Approx(s.eye.z).margin(1e-9));
}

TEST_CASE("A 0.5 s hold gives no vector", "[pointing]") {
  Script s;
  s.run(0, 1.0, [](double) { return std::optional<Vec3>(kDown); });
  s.run(1.0, 1.5, [](double) { return std::optional<Vec3>(kPointed); });
  s.run(1.5, 2.5, [](double) { return std::optional<Vec3>(kDown); });
  CHECK(s.events.empty());
  for (const Event& e : s.stage->flush(s.at(2.5))) CHECK(e.type != kPointingVector);
}

TEST_CASE("A direction that leaves the group starts a new one; a lost track ends it",
          "[pointing]") {
  Script s;
  s.run(0, 1.3, [](double) { return std::optional<Vec3>(kPointed); });
  // 10° further round: a new group.
  const Vec3 other = s.eye + Vec3{-0.5, -0.4, -0.18};
  REQUIRE(angle_deg(other - s.eye, kPointed - s.eye) > 6);
  s.run(1.3, 2.6, [&](double) { return std::optional<Vec3>(other); });
  REQUIRE(s.events.size() == 1);  // the first group ended when the direction left it
  CHECK(s.events[0].payload.get<PointingVector>().output_at >= s.at(1.3));
  CHECK(s.events[0].payload.get<PointingVector>().output_at <= s.at(1.4));
  s.run(2.6, 3.0, [](double) { return std::optional<Vec3>(); });  // track lost
  REQUIRE(s.events.size() == 2);
  const auto second = s.events[1].payload.get<PointingVector>();
  CHECK(angle_deg({second.direction.x, second.direction.y, second.direction.z}, other - s.eye) <
        1.0);
  // A frame or two without the hand does not split a hold.
  Script g;
  g.run(0, 0.6, [](double) { return std::optional<Vec3>(kPointed); });
  g.run(0.6, 0.67, [](double) { return std::optional<Vec3>(); });
  g.run(0.67, 1.4, [](double) { return std::optional<Vec3>(kPointed); });
  g.run(1.4, 1.8, [](double) { return std::optional<Vec3>(kDown); });
  REQUIRE(g.events.size() == 1);
  CHECK(g.events[0].payload.get<PointingVector>().duration_s > 1.2);
}

TEST_CASE("A short excursion beyond 3 degrees does not split a hold; a longer one does",
          "[pointing]") {
  // 0.2 s of the direction 6° off in the middle of a 1.4 s hold (hand-tracker jitter).
  const auto off = [](double a, double b) {
    return [a, b](double t) {
      const Vec3 jump{0, -0.07, 0};  // ~6° at 0.66 m from the eyes
      return std::optional<Vec3>(t >= a && t < b ? kPointed + jump : kPointed);
    };
  };
  // excursion_s is off by default (it found no gesture on seed 1 that the thesis's rule missed:
  // perception/README.md); the stage with 0.3 s.
  const auto with_excursions = [](Script& s) {
    s.options.stability.excursion_s = 0.3;
    auto st = PointingStage::create(s.options);
    REQUIRE(st.ok());
    s.stage = std::move(*st);
  };
  {
    Script s;
    with_excursions(s);
    s.run(0, 1.4, off(0.6, 0.8));
    s.run(1.4, 1.8, [](double) { return std::optional<Vec3>(kDown); });
    REQUIRE(s.events.size() == 1);
    const auto v = s.events[0].payload.get<PointingVector>();
    CHECK(v.duration_s > 1.2);
    // The excursion's vectors are not in the group: the mean is the held direction.
    CHECK(angle_deg({v.direction.x, v.direction.y, v.direction.z}, kPointed - s.eye) < 0.5);
  }
  {
    // Held 0.7 s, then 1.3 s 6° away: the move outlasts an excursion, so the first piece ends
    // (too short to count) and the second, started by the excursion's own vectors, is the
    // gesture, nearly its whole 1.3 s.
    Script s;
    with_excursions(s);
    s.run(0, 2.0, off(0.7, 2.0));
    s.run(2.0, 2.4, [](double) { return std::optional<Vec3>(kDown); });
    REQUIRE(s.events.size() == 1);
    const auto v = s.events[0].payload.get<PointingVector>();
    CHECK(v.duration_s > 1.1);
    CHECK(angle_deg({v.direction.x, v.direction.y, v.direction.z},
                    kPointed + Vec3{0, -0.07, 0} - s.eye) < 0.5);
  }
  {
    // Without excursions (the default), the same 0.2 s jitter splits the hold into pieces
    // under 1 s.
    Script s;
    REQUIRE(s.options.stability.excursion_s == 0);
    s.run(0, 1.4, off(0.6, 0.8));
    s.run(1.4, 1.8, [](double) { return std::optional<Vec3>(kDown); });
    CHECK(s.events.empty());
  }
}

TEST_CASE("Bad gaze samples are refused with the reason", "[pointing]") {
  auto stage = PointingStage::create();
  REQUIRE(stage.ok());
  GazeSample g;
  g.person_id = "person-1";
  g.head_direction = {-1, 0, 0};
  g.head_confidence = 0.9;
  g.gaze_confidence = 0.5;
  g.eye_position = {2.5, 0, 1.65};
  CHECK((*stage)->observe_gaze(g, 0).ok());
  GazeSample zero = g;
  zero.head_direction = {};
  zero.gaze_direction = {};
  Status s = (*stage)->observe_gaze(zero, 0);
  CHECK(s.code() == Status::Code::kInvalidArgument);
  CHECK_THAT(s.message(), Catch::Contains("zero"));
  GazeSample conf = g;
  conf.gaze_confidence = 1.5;
  s = (*stage)->observe_gaze(conf, 0);
  CHECK(s.code() == Status::Code::kInvalidArgument);
  CHECK_THAT(s.message(), Catch::Contains("gaze_confidence"));
  conf = g;
  conf.head_confidence = -0.1;
  CHECK_THAT((*stage)->observe_gaze(conf, 0).message(), Catch::Contains("head_confidence"));
}

TEST_CASE("A tracker's eye position replaces the face centre while fresh", "[pointing]") {
  Script s;
  GazeSample g;
  g.person_id = "person-1";
  g.head_direction = {-1, 0, 0};
  g.head_confidence = 0.9;
  const Vec3 tracker_eye = s.eye + Vec3{0, 0.01, 0};  // ~1°: the hold stays one group
  g.eye_position = {tracker_eye.x, tracker_eye.y, tracker_eye.z};
  REQUIRE(s.stage->observe_gaze(g, s.at(1.0)).ok());
  s.run(0.9, 2.2, [](double) { return std::optional<Vec3>(kPointed); });
  s.run(2.2, 2.4, [](double) { return std::optional<Vec3>(kDown); });
  REQUIRE(s.events.size() == 1);
  const auto v = s.events[0].payload.get<PointingVector>();
  // Fresh for 0.5 s around the sample, then the face centre again: the mean eye lies between.
  CHECK(v.eye.y > s.eye.y + 0.002);
  CHECK(v.eye.y < tracker_eye.y);
}

TEST_CASE("The generated protocol has 90 gestures at 14 objects and parses", "[pointing]") {
  const auto scenarios = pointing_protocol(1);
  REQUIRE(scenarios.size() == 6);
  int gestures = 0;
  for (const auto& sc : scenarios) {
    CHECK(sc["objects"].size() == 14);
    for (const auto& a : sc["script"]) {
      gestures += a["action"] == "point_at";
      CHECK(a["duration_s"].get<double>() >= 0.7);
      CHECK(a["duration_s"].get<double>() <= 3.0);
    }
    auto parsed = sim::parse_scenario(sc.dump(), "protocol");
    INFO(parsed.status().to_string());
    CHECK(parsed.ok());
  }
  CHECK(gestures == 90);
  CHECK(pointing_protocol(1) == pointing_protocol(1));
  CHECK(pointing_protocol(1) != pointing_protocol(2));
}

TEST_CASE("The protocol's method choices follow Table 5-4", "[pointing]") {
  // Table 5-4 (Kinect): the eye/face-hand share per [distance][height] level.
  const double table[3][3] = {
      {0.6019, 0.5657, 0.7759}, {0.6113, 0.5753, 0.7683}, {0.8398, 0.8187, 0.9231}};
  double eye[3][3] = {}, all[3][3] = {};
  std::map<std::string, int> forearm_uses;
  for (std::uint64_t seed = 1; seed <= 100; ++seed) {
    for (const auto& sc : pointing_protocol(seed)) {
      const auto& person = sc["people"][0];
      const double px = person["start"]["x"], py = person["start"]["y"];
      std::map<std::string, nlohmann::json> objects;
      for (const auto& o : sc["objects"]) objects[o["id"]] = o;
      for (const auto& a : sc["script"]) {
        const auto& p = objects.at(a["target"].get<std::string>())["position"];
        const double x = p[0], y = p[1], z = p[2];
        const int h = z < 0.7 ? 0 : z <= 1.5 ? 1 : 2;
        const double d = std::hypot(x - px, y - py);
        const int k = d < 1.5 ? 0 : d <= 3.0 ? 1 : 2;
        const bool is_eye = a["method"] == "eye_hand";
        eye[k][h] += is_eye;
        all[k][h] += 1;
        forearm_uses[person["id"]] += !is_eye;
      }
    }
  }
  for (int k = 0; k < 3; ++k)
    for (int h = 0; h < 3; ++h) {
      if (all[k][h] < 100) continue;  // a level the 14 objects hardly reach
      INFO("distance " << k << " height " << h << ": " << eye[k][h] << " of " << all[k][h]);
      CHECK(eye[k][h] / all[k][h] == Approx(table[k][h]).margin(0.06));
    }
  // "Some people seemed to never use the forearm direction" (5.5); the others use both.
  CHECK(forearm_uses["ann"] == 0);
  CHECK(forearm_uses["emma"] == 0);
  for (const char* p : {"ben", "chloe", "dev", "femi"}) {
    INFO(p);
    CHECK(forearm_uses[p] > 100);
    CHECK(forearm_uses[p] < 1400);
  }
  CHECK(forearm_uses["ben"] > forearm_uses["dev"]);  // ben leans to the forearm, dev away
}

TEST_CASE("The simulator's pointing scenario gives vectors near the truth ray", "[pointing][sim]") {
  SourceOptions so;
  so.realtime = false;
  so.fast_speech = true;
  so.seed = 1;
  auto src = open_sim_source("pointing", so);
  REQUIRE(src.ok());
  auto faces = FaceTracker::create();
  REQUIRE(faces.ok());
  PresenceOptions po;
  po.id_seed = 1;
  PresenceTracker presence(po);
  auto hands = HandsStage::create(HandsOptions{});
  REQUIRE(hands.ok());
  auto pointing = PointingStage::create();
  REQUIRE(pointing.ok());
  std::vector<PointingVector> vectors;
  struct Hold {
    std::string method, hand;
    Vec3 ray;  // the truth's line for the method the person used
    std::int64_t start = 0, end = 0;
  };
  std::map<std::string, Hold> holds;
  std::int64_t last = 0;
  for (;;) {
    auto f = (*src)->next(std::chrono::milliseconds(1000));
    if (!f.ok()) break;
    last = (*f)->time_us;
    auto obs = (*faces)->process(**f);
    REQUIRE(obs.ok());
    (void)presence.update(**f, *obs);
    const auto people = presence.people();
    (void)(*hands)->process(*f, people);
    for (const Event& e : (*pointing)->process(**f, people, (*hands)->latest_hands()))
      vectors.push_back(e.payload.get<PointingVector>());
    const auto truth = nlohmann::json::parse((*f)->truth_json);
    const auto& pt = truth["people"][0]["pointing"];
    if (pt.is_null() || pt["phase"] != "hold") continue;
    Hold& h = holds[pt["entry"].get<std::string>()];
    if (h.start == 0) h.start = last;
    h.end = last;
    h.method = pt["method"];
    h.hand = pt["hand"];
    const auto& d = pt["ray"]["direction"];
    h.ray = {d[0].get<double>(), d[1].get<double>(), d[2].get<double>()};
  }
  for (const Event& e : (*pointing)->flush(last))
    vectors.push_back(e.payload.get<PointingVector>());
  REQUIRE(holds.size() == 7);
  int found = 0;
  for (const auto& [entry, h] : holds) {
    double best = 180;
    for (const PointingVector& v : vectors) {
      const auto start = v.output_at - static_cast<std::int64_t>(v.duration_s * 1e6);
      if (v.method != h.method || v.hand != h.hand || v.output_at < h.start ||
          start > h.end + 600000)
        continue;
      best = std::min(best, angle_deg({v.direction.x, v.direction.y, v.direction.z}, h.ray));
    }
    INFO(entry << " " << h.method << " " << h.hand << ": best " << best << "°");
    CHECK(best < 15);
    found += best < 15;
  }
  CHECK(found == 7);
}

// Not run by default: writes the generated protocol's scenario files to $HRI_POINTING_DUMP, so
// `hri eval pointing --data DIR` (and the other tasks) can run them one by one.
TEST_CASE("Dump the generated protocol", "[.dump]") {
  const char* dir = std::getenv("HRI_POINTING_DUMP");
  if (!dir) {
    WARN("HRI_POINTING_DUMP is not set: nothing written");
    return;
  }
  std::uint64_t seed = 1;
  if (const char* s = std::getenv("HRI_POINTING_SEED")) seed = std::stoull(s);
  for (const auto& sc : pointing_protocol(seed)) {
    std::ofstream(std::string(dir) + "/" + sc["name"].get<std::string>() + ".json")
        << sc.dump(1) << "\n";
  }
}
