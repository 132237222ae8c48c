// The two-hand particle filter (thesis 4.2.2): the weight equations on hand-made numbers, then
// the tracker on simulated frames (a held hand, the crossing case, a hand behind the body) and
// bad input.
#include "perception/hands/hand_tracker.h"

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <nlohmann/json.hpp>
#include <vector>

#include "perception/sim/sim_source.h"
#include "perception/source_kinds.h"

using namespace hri;
using nlohmann::json;

namespace {

constexpr double kPi = 3.14159265358979323846;

Vec3 vec(const json& j) { return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()}; }

std::unique_ptr<HandTracker> make_tracker(std::uint64_t seed = 1) {
  auto t = HandTracker::create(HandTrackerOptions{}, seed);
  REQUIRE(t.ok());
  return std::move(t).value();
}

// The tracker's input from a simulated frame's truth (face box and head of person 0).
HandTrackerInput input_from(const Frame& f, const json& truth) {
  HandTrackerInput in;
  const json& p = truth["people"][0];
  if (!p.value("present", false)) return in;
  const json& fb = p["face_box"];
  if (!fb.is_null())
    in.face = PixelBox{fb[0].get<double>(), fb[1].get<double>(), fb[2].get<double>(),
                       fb[3].get<double>()};
  in.head_camera_m = f.camera.to_camera(vec(p["head"]["position"]));
  return in;
}

std::unique_ptr<FrameSource> bundled(const std::string& spec) {
  SourceOptions o;
  o.realtime = false;
  o.fast_speech = true;
  o.seed = 1;
  auto s = open_sim_source(spec, o);
  REQUIRE(s.ok());
  return std::move(s).value();
}

// Per-frame errors (cm, room) of both hands; -1 where the hand is not tracked.
struct Run {
  std::vector<std::array<double, 2>> err_cm, other_cm;  // to its own / the other truth hand
  std::vector<json> truth;
};

Run run(FrameSource& src, HandTracker& tracker, int frames) {
  Run r;
  for (int i = 0; i < frames; ++i) {
    auto f = src.next(std::chrono::milliseconds(1000));
    if (!f.ok()) break;
    const json t = json::parse((*f)->truth_json);
    auto h = tracker.update(**f, input_from(**f, t));
    REQUIRE(h.ok());
    const json& hands = t["people"][0]["hands"];
    const Vec3 truth[2] = {vec(hands["left"]["position"]), vec(hands["right"]["position"])};
    std::array<double, 2> e{-1, -1}, o{-1, -1};
    for (int s = 0; s < 2; ++s)
      if ((*h)[s].tracked) {
        e[s] = norm((*h)[s].room_m - truth[s]) * 100;
        o[s] = norm((*h)[s].room_m - truth[1 - s]) * 100;
      }
    r.err_cm.push_back(e);
    r.other_cm.push_back(o);
    r.truth.push_back(t);
  }
  return r;
}

// A skin-coloured square of `side` px with its top-left corner at (u0, v0), at depth `mm`.
void paint_skin(Frame& f, int u0, int v0, int side, std::uint16_t mm) {
  for (int v = v0; v < v0 + side; ++v)
    for (int u = u0; u < u0 + side; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * f.width() + u;
      f.bgr[i * 3] = 110, f.bgr[i * 3 + 1] = 140, f.bgr[i * 3 + 2] = 190;
      f.depth_mm[i] = mm;
    }
}

double median_of(std::vector<double> v) {
  if (v.empty()) return INFINITY;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

TEST_CASE("Depth cue 4.9: continuity and nearness terms", "[hands][tracker]") {
  using hand_pf::depth_cue;
  // Same depth as before, nearest of all: both terms full.
  CHECK(depth_cue(1.5, 1.5, 1.5, 0.5, 0.5, 0.05) == Approx(1.0));
  // A jump of one scale costs e^-1 on the first term; twice d_min halves the second.
  CHECK(depth_cue(2.0, 1.95, 1.0, 0.5, 0.5, 0.05) == Approx(0.5 * std::exp(-1.0) + 0.25));
  CHECK(depth_cue(1.0, 2.0, 1.0, 1.0, 0.0, 0.05) == Approx(0.0).margin(1e-12));
  // No reading: no depth support at all.
  CHECK(depth_cue(0.0, 1.0, 1.0, 0.5, 0.5, 0.05) == 0.0);
}

TEST_CASE("Combination 4.10: W = 0 where the colour cue is 0, cues normalised first",
          "[hands][tracker]") {
  const std::vector<double> colour{0.0, 0.2, 0.6, 0.02};
  const std::vector<double> motion{5.0, 1.0, 1.0, 3.0};
  const std::vector<double> depth{1.0, 1.0, 2.0, 0.0};
  const auto w = hand_pf::combine_cues(colour, motion, depth, 0.6, 0.15, 0.25, 0.05);
  REQUIRE(w.size() == 4);
  CHECK(w[0] == 0.0);  // strongest motion, but no skin
  CHECK(w[3] == 0.0);  // below colour_zero counts as 0
  // Each cue divided by its sum over all particles (0.82, 10, 4).
  CHECK(w[1] == Approx(0.6 * 0.2 / 0.82 + 0.15 * 1.0 / 10 + 0.25 * 1.0 / 4));
  CHECK(w[2] == Approx(0.6 * 0.6 / 0.82 + 0.15 * 1.0 / 10 + 0.25 * 2.0 / 4));
  // A cue that is 0 everywhere (no motion) contributes nothing rather than dividing by 0.
  const auto still = hand_pf::combine_cues(colour, {0, 0, 0, 0}, depth, 0.6, 0.15, 0.25, 0.05);
  CHECK(still[2] == Approx(0.6 * 0.6 / 0.82 + 0.25 * 2.0 / 4));
}

TEST_CASE("Repulsion 4.11: R is half the shared lens area; the weight at most halves",
          "[hands][tracker]") {
  const double r = 0.05;
  // d = 0: R = pi r^2 / 2 (the thesis's formula), so W = W0 / 2, not 0.
  CHECK(hand_pf::shared_area(0, r) == Approx(kPi * r * r / 2));
  CHECK(hand_pf::repulsion_factor(0, r) == Approx(0.5));
  // d = 2r: the discs touch, nothing shared, W = W0; beyond as well.
  CHECK(hand_pf::shared_area(2 * r, r) == Approx(0.0).margin(1e-15));
  CHECK(hand_pf::repulsion_factor(2 * r, r) == Approx(1.0));
  CHECK(hand_pf::repulsion_factor(3 * r, r) == 1.0);
  // 2R equals the area two radius-r discs share at distance d (circle-circle intersection).
  for (double d : {0.01, 0.03, 0.05, 0.08}) {
    const double lens = 2 * r * r * std::acos(d / (2 * r)) - d / 2 * std::sqrt(4 * r * r - d * d);
    CHECK(2 * hand_pf::shared_area(d, r) == Approx(lens));
  }
  // Monotone: closer particles are pushed harder.
  CHECK(hand_pf::repulsion_factor(0.02, r) < hand_pf::repulsion_factor(0.06, r));
}

TEST_CASE("N_eff and systematic resampling", "[hands][tracker]") {
  CHECK(hand_pf::effective_particles(std::vector<double>(300, 2.0)) == Approx(300));
  std::vector<double> one(300, 0.0);
  one[17] = 5;
  CHECK(hand_pf::effective_particles(one) == Approx(1));
  CHECK(hand_pf::effective_particles({0.5, 0.5, 0, 0}) == Approx(2));
  CHECK(hand_pf::effective_particles({0, 0}) == 0);
  const auto idx = hand_pf::systematic_resample(one, 300, 0.5 / 300);
  CHECK(std::all_of(idx.begin(), idx.end(), [](int i) { return i == 17; }));
  const auto half = hand_pf::systematic_resample({1, 0, 3}, 4, 0.1);
  CHECK(half == std::vector<int>{0, 2, 2, 2});
}

TEST_CASE("Options out of range are refused by name", "[hands][tracker]") {
  HandTrackerOptions o;
  o.particles = 3;
  auto t = HandTracker::create(o, 1);
  REQUIRE_FALSE(t.ok());
  CHECK(t.status().code() == Status::Code::kInvalidArgument);
  CHECK_THAT(t.status().message(), Catch::Contains("particles"));
  o = HandTrackerOptions{};
  o.k1 = o.k2 = o.k3 = 0;
  CHECK_FALSE(HandTracker::create(o, 1).ok());
  o = HandTrackerOptions{};
  o.reseed_fraction = 0.8;
  t = HandTracker::create(o, 1);
  REQUIRE_FALSE(t.ok());
  CHECK_THAT(t.status().message(), Catch::Contains("reseed_fraction"));
}

TEST_CASE("Bad frames: wrong sizes are refused, no depth gives tracked=false, border is fine",
          "[hands][tracker]") {
  auto tracker = make_tracker();
  Frame f = blank_frame(CameraModel{});
  // Skin-coloured patch in the image's top-left corner (a hand at the border), at 1.2 m.
  paint_skin(f, 0, 0, 40, 1200);
  SECTION("wrong colour size") {
    Frame bad = f;
    bad.bgr.resize(100);
    auto r = tracker->update(bad, {});
    REQUIRE_FALSE(r.ok());
    CHECK(r.status().code() == Status::Code::kInvalidArgument);
    CHECK_THAT(r.status().message(), Catch::Contains("colour bytes"));
  }
  SECTION("wrong depth size") {
    Frame bad = f;
    bad.depth_mm.resize(7);
    auto r = tracker->update(bad, {});
    REQUIRE_FALSE(r.ok());
    CHECK_THAT(r.status().message(), Catch::Contains("depth values"));
  }
  SECTION("empty or all-zero depth") {
    Frame none = f;
    none.depth_mm.clear();
    Frame zeros = f;
    std::fill(zeros.depth_mm.begin(), zeros.depth_mm.end(), 0);
    for (int i = 0; i < 10; ++i) {
      for (const Frame* fr : {&none, &zeros}) {
        auto r = tracker->update(*fr, {});
        REQUIRE(r.ok());
        CHECK_FALSE((*r)[0].tracked);
        CHECK_FALSE((*r)[1].tracked);
      }
    }
  }
  SECTION("a hand at the image border") {
    // The person's right hand is on the image's left: its filter searches the left half.
    bool tracked = false;
    for (int i = 0; i < 40; ++i) {
      auto r = tracker->update(f, {});
      REQUIRE(r.ok());
      if ((*r)[1].tracked) {
        tracked = true;
        CHECK((*r)[1].u_px < 45);
        CHECK((*r)[1].v_px < 45);
        CHECK((*r)[1].camera_m.z == Approx(1.215).margin(0.08));
      }
    }
    CHECK(tracked);
  }
}

TEST_CASE("A hand held in front of the face is not masked out with the face", "[hands][tracker]") {
  // A skin patch inside the face box but 0.5 m nearer the camera than the head: a hand raised
  // before the face (HandTrackerOptions::face_front_m). With the whole box masked (0) nothing is
  // left to track.
  Frame f = blank_frame(CameraModel{});
  paint_skin(f, 190, 120, 40, 1300);
  HandTrackerInput in;
  in.face = PixelBox{180, 100, 100, 100};  // the patch lies in its left half
  in.head_camera_m = f.camera.unproject(230, 150, 1.8);
  for (const double front : {0.15, 0.0}) {
    HandTrackerOptions o;
    o.face_front_m = front;
    auto tracker = HandTracker::create(o, 1);
    REQUIRE(tracker.ok());
    int tracked = 0, on_patch = 0;
    for (int i = 0; i < 40; ++i) {
      auto r = (*tracker)->update(f, in);
      REQUIRE(r.ok());
      for (const HandState& h : *r) {
        if (!h.tracked) continue;
        ++tracked;
        on_patch += h.u_px >= 185 && h.u_px <= 235 && h.v_px >= 115 && h.v_px <= 165;
      }
    }
    INFO("face_front_m " << front << ": " << tracked << " tracked, " << on_patch
                         << " on the patch");
    if (front > 0) {
      CHECK(on_patch >= 20);
      CHECK(on_patch == tracked);
    } else {
      CHECK(tracked == 0);
    }
  }
}

TEST_CASE("A held hand in the simulator is tracked within 8 cm", "[hands][tracker][sim]") {
  const std::string sleeves = GENERATE(std::string("long"), std::string("short"));
  INFO("sleeves " << sleeves);
  json sc = {{"format", "hri-scenario/1"},
             {"duration_s", 4},
             {"start_time_us", 1700000000000000},
             {"people",
              {{{"id", "p"},
                {"sleeves", sleeves},
                {"skin", "medium"},
                {"shirt", "navy"},
                {"start", {{"x", 1.8}, {"y", 0.0}, {"facing_deg", 180}}}}}},
             {"script",
              {{{"t", 0.2},
                {"action", "hold_posture"},
                {"posture", "open_palm"},
                {"hand", "right"},
                {"duration_s", 3.0}}}}};
  auto scen = sim::parse_scenario(sc.dump(), "test");
  REQUIRE(scen.ok());
  SourceOptions o;
  o.realtime = false;
  o.fast_speech = true;
  sim::SimSource src(std::move(scen).value(), o, "sim:test");
  auto tracker = make_tracker();
  const Run r = run(src, *tracker, 110);
  std::vector<double> right;
  for (std::size_t i = 45; i < r.err_cm.size(); ++i)  // hand raised by 0.7 s; 1.5 s settled
    right.push_back(r.err_cm[i][1] < 0 ? 1e3 : r.err_cm[i][1]);
  INFO("median right-hand error " << median_of(right) << " cm");
  // Short sleeves: the bare forearm is skin too; the palm is found at the end of the arm.
  CHECK(median_of(right) < (sleeves == "short" ? 6 : 8));
  CHECK(std::count_if(right.begin(), right.end(), [](double e) { return e > 15; }) < 6);
}

TEST_CASE("Deterministic given the seed", "[hands][tracker][sim]") {
  auto a = bundled("hands_behind"), b = bundled("hands_behind");
  auto ta = make_tracker(7), tb = make_tracker(7);
  const Run ra = run(*a, *ta, 60), rb = run(*b, *tb, 60);
  REQUIRE(ra.err_cm.size() == rb.err_cm.size());
  for (std::size_t i = 0; i < ra.err_cm.size(); ++i) CHECK(ra.err_cm[i] == rb.err_cm[i]);
}

TEST_CASE("A hand behind the body is reported untracked or far, and recovered after",
          "[hands][tracker][sim]") {
  auto src = bundled("hands_behind");
  auto tracker = make_tracker();
  const Run r = run(*src, *tracker, 16 * 30);
  // From 0.5 s to 2 s after the right hand's hand_behind_body ends, the right filter is on it.
  auto action = [&](std::size_t i) {
    const json& a = r.truth[i]["people"][0]["hands"]["right"]["action"];
    return a.is_null() ? std::string() : a.get<std::string>();
  };
  std::size_t back = 0;
  for (std::size_t i = 1; i < r.truth.size() && !back; ++i)
    if (action(i - 1) == "hand_behind_body" && action(i) != "hand_behind_body") back = i;
  REQUIRE(back > 0);
  std::vector<double> after;
  for (std::size_t i = back + 15; i < std::min(r.truth.size(), back + 60); ++i)
    after.push_back(r.err_cm[i][1] < 0 ? 1e3 : r.err_cm[i][1]);
  REQUIRE_FALSE(after.empty());
  INFO("right hand error after it came back: median " << median_of(after) << " cm");
  CHECK(median_of(after) < 10);
  CHECK(tracker->stats().resamples_low_colour > 0);  // scattered while the hand was hidden
}

// The left hand passes behind the right: repulsion alone made the filters bounce off each other
// and end on each other's hands; the label check (depth and path continuity across the overlap)
// and the arm's-reach gate keep them on their own hands.
TEST_CASE("Crossing hands: after the crossing each tracker is back on its own hand",
          "[hands][tracker][sim]") {
  auto src = bundled("hands_crossing");
  auto tracker = make_tracker();
  const Run r = run(*src, *tracker, 16 * 30);
  // Frames after the first crossing ended, both hands at rest (no action) until the wave.
  int own = 0, n = 0;
  bool crossed = false;
  for (std::size_t i = 0; i < r.truth.size(); ++i) {
    const json& a = r.truth[i]["people"][0]["hands"]["right"]["action"];
    if (!a.is_null() && a == "cross_hands") crossed = true;
    if (!crossed || !a.is_null()) continue;
    if (i + 1 < r.truth.size() && r.truth[i + 1]["people"][0]["hands"]["right"]["action"] == "wave")
      break;
    for (int s = 0; s < 2; ++s) {
      ++n;
      if (r.err_cm[i][s] >= 0 && r.err_cm[i][s] < r.other_cm[i][s]) ++own;
    }
  }
  REQUIRE(n > 0);
  INFO("frames on their own hand after crossing: " << own << "/" << n);
  CHECK(own >= 0.9 * n);
}

TEST_CASE("A filter that settled on the other hand's bare forearm starts again on its own side",
          "[hands][tracker][sim]") {
  // The person walks in and stands with both arms hanging (short sleeves): the forearm above the
  // left hand is skin too, and without the same-arm check the right filter settled on it (seen
  // in `hri serve --source sim:demo`, about half the seeds).
  auto errors = [](int same_arm_frames, double reseed_fraction, std::uint64_t seed) {
    SourceOptions o;
    o.realtime = false;
    o.fast_speech = true;
    o.seed = seed;
    auto src = open_sim_source("demo", o);
    REQUIRE(src.ok());
    HandTrackerOptions opt;
    opt.same_arm_frames = same_arm_frames;
    opt.reseed_fraction = reseed_fraction;
    auto t = HandTracker::create(opt, seed);
    REQUIRE(t.ok());
    const Run r = run(**src, **t, 320);
    std::vector<double> right;
    for (std::size_t i = 130; i < r.err_cm.size(); ++i)  // standing (and waving) from ~4.3 s
      right.push_back(r.err_cm[i][1] < 0 ? 1e3 : r.err_cm[i][1]);
    return median_of(right);
  };
  // The control turns fresh particles (reseed_fraction) off too: they also move such a filter.
  int bad_without = 0;
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    const double with = errors(15, HandTrackerOptions{}.reseed_fraction, seed),
                 without = errors(0, 0.0, seed);
    INFO("seed " << seed << ": right hand median " << with << " cm, without the check " << without
                 << " cm");
    CHECK(with < 8);
    if (without > 20) ++bad_without;
  }
  // The scene does provoke the failure the check exists for.
  CHECK(bad_without >= 1);
}
