// The FSM motion recogniser (perception/hands/motion_gestures.h) on hand-made trajectories:
// transitions (4.12), the error tie-break (4.13), the prefix case and T_thr, owners, bad
// definitions, and learning a drawn square from a demonstration.
#include "perception/hands/motion_gestures.h"

#include <catch2/catch.hpp>
#include <cmath>
#include <limits>
#include <random>
#include <set>

namespace hri {
namespace {

constexpr std::int64_t kFrameUs = 33333;  // 30 fps

GestureStateDef st(double x, double y, double z, double d) { return {{x, y, z}, {d, d, d}}; }

GestureDefinition def(const std::string& name, std::vector<GestureStateDef> states,
                      const std::string& owner = "") {
  GestureDefinition d;
  d.name = name;
  d.owner = owner;
  d.states = std::move(states);
  return d;
}

// A trajectory: hold at `from` for hold_s, then straight lines through `points` at speed_mps,
// then hold at the last point for end_hold_s. 30 fps, starting at time t0.
struct Path {
  std::vector<TimedPosition> p;
  std::int64_t t = 1'000'000;
  Vec3 at;
  explicit Path(Vec3 start = {0.3, 1.2, -2.0}) : at(start) {}
  Path& hold(double s) {
    for (double e = 0; e < s; e += kFrameUs / 1e6) add(at);
    return *this;
  }
  Path& line(Vec3 rel_to, double speed_mps = 0.5) {
    const Vec3 from = at, to = origin + rel_to;
    const double len = norm(to - from);
    const int n = std::max(1, static_cast<int>(std::ceil(len / speed_mps * 30)));
    for (int i = 1; i <= n; ++i) add(from + (static_cast<double>(i) / n) * (to - from));
    return *this;
  }
  void add(Vec3 q) {
    p.push_back({t, q});
    at = q;
    t += kFrameUs;
  }
  Vec3 origin = at;
};

struct Report {
  std::vector<MotionGesture> gestures;
  std::vector<std::int64_t> at_us;  // push time at which each was returned
};

Report run(MotionGestureRecognizer& r, const std::vector<TimedPosition>& path, bool flush = true) {
  Report out;
  for (const auto& q : path)
    if (auto g = r.push(q.time_us, q.position_m, true)) {
      out.gestures.push_back(*g);
      out.at_us.push_back(q.time_us);
    }
  if (flush && !path.empty())
    if (auto g = r.flush(path.back().time_us)) {
      out.gestures.push_back(*g);
      out.at_us.push_back(path.back().time_us);
    }
  return out;
}

TEST_CASE("A transition needs leaving the current state and entering the next (4.12)") {
  // Overlapping states: at x = 0.12 the hand is inside both, so it stays in state 0 until it
  // leaves state 0 (x > 0.18), where it is inside state 1.
  MotionGestureRecognizer r(HandSide::kRight);
  REQUIRE(r.set_definitions(
               {def("line", {st(0.10, 0, 0, 0.08), st(0.15, 0, 0, 0.08), st(0.30, 0, 0, 0.05)})})
              .ok());
  Path a;
  a.hold(0.5).line({0.12, 0, 0});
  run(r, a.p, false);
  CHECK(r.progress() == std::vector<int>{0});
  a.p.clear();
  a.line({0.20, 0, 0});
  run(r, a.p, false);
  CHECK(r.progress() == std::vector<int>{1});
  a.p.clear();
  a.line({0.30, 0, 0}).hold(1.5);
  const auto rep = run(r, a.p);
  REQUIRE(rep.gestures.size() == 1);
  CHECK(rep.gestures[0].name == "line");
  CHECK(rep.gestures[0].prs == Approx(1.0));
  CHECK(rep.gestures[0].hand == HandSide::kRight);
}

TEST_CASE("Positions are relative to the pause, wherever it is") {
  MotionGestureRecognizer r(HandSide::kRight);
  REQUIRE(r.set_definitions({def("up", {st(0, 0.1, 0, 0.05), st(0, 0.2, 0, 0.05)})}).ok());
  for (Vec3 start : {Vec3{0, 0, -1.5}, Vec3{-0.4, 1.6, -3.0}}) {
    Path a(start);
    a.hold(0.5).line({0, 0.2, 0}).hold(1.5);
    const auto rep = run(r, a.p);
    REQUIRE(rep.gestures.size() == 1);
    CHECK(rep.gestures[0].name == "up");
  }
  // Moving without a pause first starts nothing.
  Path b;
  b.line({0, 0.2, 0}, 0.5);
  CHECK(run(r, b.p).gestures.empty());
}

TEST_CASE("Among finished recognisers the smallest error wins (4.13)") {
  MotionGestureRecognizer r(HandSide::kRight);
  REQUIRE(r.set_definitions({def("offset", {st(0.1, 0.03, 0, 0.07), st(0.2, 0.03, 0, 0.07)}),
                             def("exact", {st(0.1, 0, 0, 0.07), st(0.2, 0, 0, 0.07)})})
              .ok());
  Path a;
  a.hold(0.5).line({0.2, 0, 0}).hold(1.5);
  const auto rep = run(r, a.p);
  REQUIRE(rep.gestures.size() == 1);
  const auto& g = rep.gestures[0];
  CHECK(g.name == "exact");
  REQUIRE(g.candidates.size() == 2);
  CHECK(g.candidates[0].name == "exact");
  CHECK(g.candidates[0].finished);
  CHECK(g.candidates[1].finished);
  CHECK(g.candidates[0].prs == Approx(1.0));
  CHECK(g.candidates[1].prs == Approx(1.0));
  CHECK(g.candidates[0].error < g.candidates[1].error);
  CHECK(g.candidates[1].error - g.candidates[0].error > 0.02);  // the 3 cm offset shows
}

TEST_CASE("A gesture that is the prefix of another waits for T_thr") {
  MotionOptions o;
  MotionGestureRecognizer r(HandSide::kRight, o);
  const auto a = def("A", {st(0.1, 0, 0, 0.05), st(0.2, 0, 0, 0.05)});
  auto b = a;
  b.name = "B";
  b.states.push_back(st(0.2, 0.1, 0, 0.05));
  b.states.push_back(st(0.2, 0.2, 0, 0.05));
  REQUIRE(r.set_definitions({a, b}).ok());

  SECTION("B's motion reports B, not A") {
    Path p;
    p.hold(0.5).line({0.2, 0, 0}).line({0.2, 0.2, 0}).hold(1.5);
    const auto rep = run(r, p.p);
    REQUIRE(rep.gestures.size() == 1);
    CHECK(rep.gestures[0].name == "B");
    bool saw_a = false;
    for (const auto& c : rep.gestures[0].candidates)
      if (c.name == "A") {
        saw_a = true;
        CHECK(!c.finished);  // it overshot its final state
      }
    CHECK(saw_a);
  }
  SECTION("A's motion alone reports A, T_thr after its last transition") {
    Path p;
    p.hold(0.5).line({0.2, 0, 0});
    std::int64_t moved_until = p.t;
    p.hold(2.0);
    const auto rep = run(r, p.p, false);
    REQUIRE(rep.gestures.size() == 1);
    CHECK(rep.gestures[0].name == "A");
    // Reported no earlier than T_thr after the hand stopped (the last transition is just before).
    CHECK(rep.at_us[0] >= moved_until + static_cast<std::int64_t>(0.7 * o.t_thr_s * 1e6));
    CHECK(rep.at_us[0] <= moved_until + static_cast<std::int64_t>(o.t_thr_s * 1e6) + 2 * kFrameUs);
    for (const auto& c : rep.gestures[0].candidates)
      if (c.name == "B") CHECK(c.prs == Approx(0.5));
  }
}

TEST_CASE("A person's definitions override the generic ones of the same name") {
  MotionGestureRecognizer r(HandSide::kRight);
  REQUIRE(r.set_definitions({def("g", {st(0.1, 0, 0, 0.05), st(0.2, 0, 0, 0.05)}),
                             def("g", {st(0, 0.1, 0, 0.05), st(0, 0.2, 0, 0.05)}, "ann"),
                             def("h", {st(0, -0.1, 0, 0.05), st(0, -0.2, 0, 0.05)})})
              .ok());
  auto motion = [](Vec3 d) {
    Path p;
    p.hold(0.5).line(d).hold(1.5);
    return p.p;
  };
  const auto along_x = motion({0.2, 0, 0}), along_y = motion({0, 0.2, 0}),
             down = motion({0, -0.2, 0});
  for (const std::string person : {"", "bob"}) {
    r.set_person(person);
    auto rx = run(r, along_x);
    REQUIRE(rx.gestures.size() == 1);
    CHECK(rx.gestures[0].owner.empty());
    CHECK(run(r, along_y).gestures.empty());
  }
  r.set_person("ann");
  CHECK(run(r, along_x).gestures.empty());
  auto ry = run(r, along_y);
  REQUIRE(ry.gestures.size() == 1);
  CHECK(ry.gestures[0].name == "g");
  CHECK(ry.gestures[0].owner == "ann");
  auto rd = run(r, down);  // generic gestures ann has not defined are still there
  REQUIRE(rd.gestures.size() == 1);
  CHECK(rd.gestures[0].name == "h");
  CHECK(rd.gestures[0].owner.empty());
}

TEST_CASE("The left hand mirrors definitions that ask for it") {
  auto d = def("out", {st(0.1, 0, 0, 0.05), st(0.2, 0, 0, 0.05)});
  auto fixed = def("fixed", {st(0, 0.1, 0.1, 0.05), st(0, 0.2, 0.2, 0.05)});
  fixed.mirror_left = false;
  fixed.hand = GestureHand::kRight;
  MotionGestureRecognizer left(HandSide::kLeft);
  REQUIRE(left.set_definitions({d, fixed}).ok());
  REQUIRE(left.active_definitions().size() == 1);  // "fixed" is for the right hand only
  Path p;
  p.hold(0.5).line({-0.2, 0, 0}).hold(1.5);
  auto rep = run(left, p.p);
  REQUIRE(rep.gestures.size() == 1);
  CHECK(rep.gestures[0].name == "out");
  CHECK(rep.gestures[0].hand == HandSide::kLeft);
}

TEST_CASE("A periodic definition takes any number of repetitions as one gesture") {
  auto wave = def("wave", {st(0.1, 0, 0, 0.06), st(-0.1, 0, 0, 0.06), st(0, 0, 0, 0.04)});
  wave.cycle_from = 0;
  MotionGestureRecognizer r(HandSide::kRight);
  REQUIRE(r.set_definitions({wave}).ok());
  for (int cycles : {1, 3}) {
    Path p;
    p.hold(0.5);
    for (int c = 0; c < cycles; ++c) p.line({0.12, 0, 0}, 0.8).line({-0.12, 0, 0}, 0.8);
    p.line({0, 0, 0}, 0.8).hold(1.5);
    auto rep = run(r, p.p);
    REQUIRE(rep.gestures.size() == 1);
    CHECK(rep.gestures[0].name == "wave");
  }
}

TEST_CASE("A long tracking gap ends the gesture; an untracked frame alone does not") {
  MotionGestureRecognizer r(HandSide::kRight);
  REQUIRE(r.set_definitions({def("up", {st(0, 0.1, 0, 0.05), st(0, 0.2, 0, 0.05)})}).ok());
  Path p;
  p.hold(0.5).line({0, 0.2, 0});
  for (const auto& q : p.p) REQUIRE(!r.push(q.time_us, q.position_m, true));
  CHECK(!r.push(p.t, {}, false));
  auto g = r.push(p.t + 1'000'000, {}, false);
  REQUIRE(g);
  CHECK(g->name == "up");
}

TEST_CASE("Bad definitions are refused, naming the gesture") {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  MotionGestureRecognizer r(HandSide::kRight);
  REQUIRE(r.set_definitions({def("good", {st(0.1, 0, 0, 0.05)})}).ok());
  auto expect_bad = [&](const GestureDefinition& d, const std::string& words) {
    Status s = r.set_definitions({d});
    CHECK(s.code() == Status::Code::kInvalidArgument);
    CHECK_THAT(s.message(), Catch::Contains(d.name.empty() ? "name" : d.name));
    CHECK_THAT(s.message(), Catch::Contains(words));
  };
  expect_bad(def("empty", {}), "no states");
  expect_bad(def("nan_centre", {st(nan, 0, 0, 0.05)}), "not finite");
  expect_bad(def("zero_threshold", {{{0.1, 0, 0}, {0.05, 0, 0.05}}}), "> 0");
  expect_bad(def("negative", {st(0.1, 0, 0, -0.05)}), "> 0");
  auto cyc = def("cycle", {st(0.1, 0, 0, 0.05)});
  cyc.cycle_from = 3;
  expect_bad(cyc, "cycle_from");
  expect_bad(def("", {st(0.1, 0, 0, 0.05)}), "no name");
  CHECK(r.active_definitions().size() == 1);  // unchanged
  CHECK(r.active_definitions()[0].name == "good");

  auto parsed = [](const std::string& text) { return parse_gesture_definitions(text, "ann"); };
  CHECK(parsed("{").status().code() == Status::Code::kInvalidArgument);
  CHECK_THAT(parsed(R"({"format":"x","gestures":[]})").status().message(),
             Catch::Contains("hri-gestures/1"));
  auto no_states = parsed(R"({"format":"hri-gestures/1","gestures":[{"name":"w","states":[]}]})");
  CHECK_THAT(no_states.status().message(), Catch::Contains("'w'"));
  CHECK_THAT(no_states.status().message(), Catch::Contains("no states"));
  auto bad_thr = parsed(
      R"({"format":"hri-gestures/1","gestures":[{"name":"w","states":[
          {"centre_m":[0,0,0],"threshold_m":[0.1,0,0.1]}]}]})");
  CHECK_THAT(bad_thr.status().message(), Catch::Contains("> 0"));
  auto bad_num = parsed(
      R"({"format":"hri-gestures/1","gestures":[{"name":"w","states":[
          {"centre_m":[0,"a",0],"threshold_m":[0.1,0.1,0.1]}]}]})");
  CHECK_THAT(bad_num.status().message(), Catch::Contains("non-number"));
  CHECK(bad_num.status().field() == "/gestures/0/states/0/centre_m");
}

TEST_CASE("Definitions round-trip through JSON, and the built-in set is the documented one") {
  const auto& b = builtin_gesture_definitions();
  std::set<std::string> names;
  for (const auto& d : b) {
    names.insert(d.name);
    CHECK(d.owner.empty());
  }
  CHECK(names ==
        std::set<std::string>{"wave_hand", "draw_triangle", "come_here", "pick_up", "put_down"});
  auto again = parse_gesture_definitions(gesture_definitions_to_json(b), "");
  REQUIRE(again.ok());
  REQUIRE(again->size() == b.size());
  for (std::size_t i = 0; i < b.size(); ++i) {
    CHECK((*again)[i].name == b[i].name);
    CHECK((*again)[i].cycle_from == b[i].cycle_from);
    CHECK((*again)[i].mirror_left == b[i].mirror_left);
    REQUIRE((*again)[i].states.size() == b[i].states.size());
    for (std::size_t s = 0; s < b[i].states.size(); ++s) {
      CHECK((*again)[i].states[s].centre_m.y == b[i].states[s].centre_m.y);
      CHECK((*again)[i].states[s].threshold_m.x == b[i].states[s].threshold_m.x);
    }
  }
  auto owned = parse_gesture_definitions(gesture_definitions_to_json(b), "ann");
  REQUIRE(owned.ok());
  CHECK((*owned)[0].owner == "ann");
}

// A square of side `side` drawn from the pause point: right, up, left, down, with noise.
std::vector<TimedPosition> square(double side, double speed, std::uint32_t seed, Vec3 start) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0, 0.004);
  Path p(start);
  p.hold(0.4).line({side, 0, 0}, speed).line({side, side, 0}, speed).line({0, side, 0}, speed);
  p.line({0, 0, 0}, speed).hold(0.6);
  for (auto& q : p.p) q.position_m = q.position_m + Vec3{n(rng), n(rng), n(rng)};
  return p.p;
}

TEST_CASE("learn_gesture_definition recovers a drawn square") {
  auto learnt = learn_gesture_definition(
      {square(0.2, 0.3, 1, {0.1, 1.3, -2.0}), square(0.22, 0.4, 2, {-0.2, 1.1, -2.2})}, "square",
      "ann");
  REQUIRE(learnt.ok());
  CHECK(learnt->owner == "ann");
  CHECK(learnt->states.size() >= 4);
  // Each corner (and the return to the start) is close to some state centre.
  for (Vec3 corner : {Vec3{0.21, 0, 0}, Vec3{0.21, 0.21, 0}, Vec3{0, 0.21, 0}, Vec3{0, 0, 0}}) {
    double best = 1e9;
    for (const auto& s : learnt->states) best = std::min(best, norm(s.centre_m - corner));
    CHECK(best < 0.04);
  }
  CHECK(norm(learnt->states.back().centre_m) < 0.04);  // ends where it started

  MotionGestureRecognizer r(HandSide::kRight);
  auto line = learnt.value();
  REQUIRE(r.set_definitions({line}).ok());
  r.set_person("ann");
  auto rep = run(r, square(0.21, 0.35, 7, {0.4, 1.0, -1.8}));
  REQUIRE(rep.gestures.size() == 1);
  CHECK(rep.gestures[0].name == "square");
  CHECK(rep.gestures[0].owner == "ann");
  // Three sides of the square, or a square drawn the other way round, are not a square.
  Path three;
  three.hold(0.4).line({0.2, 0, 0}, 0.3).line({0.2, 0.2, 0}, 0.3).line({0, 0.2, 0}, 0.3).hold(1);
  CHECK(run(r, three.p).gestures.empty());
  Path reverse;
  reverse.hold(0.4).line({0, 0.2, 0}, 0.3).line({0.2, 0.2, 0}, 0.3).line({0.2, 0, 0}, 0.3);
  reverse.line({0, 0, 0}, 0.3).hold(1);
  CHECK(run(r, reverse.p).gestures.empty());
}

TEST_CASE("learn_gesture_definition refuses empty or still demonstrations") {
  CHECK(learn_gesture_definition({}, "x", "").status().code() == Status::Code::kInvalidArgument);
  auto empty = learn_gesture_definition({{}}, "x", "");
  CHECK(empty.status().code() == Status::Code::kInvalidArgument);
  CHECK_THAT(empty.status().message(), Catch::Contains("empty"));
  Path still;
  still.hold(1.0);
  auto s = learn_gesture_definition({still.p}, "x", "");
  CHECK_THAT(s.status().message(), Catch::Contains("does not move"));
}

// An "L": up `up` m, then 0.3 m to the side (side = +1 right, -1 left), back down the same way;
// the up stroke at `up_speed`, the side stroke at `side_speed` (people differ in what they take
// time over), with 1 cm noise.
std::vector<TimedPosition> ell(double side, double up_speed, double side_speed, int seed,
                               Vec3 start, double up = 0.4) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0, 0.01);
  Path p(start);
  p.hold(0.4).line({0, up, 0}, up_speed).line({0.3 * side, up, 0}, side_speed);
  p.line({0, up, 0}, side_speed).line({0, 0, 0}, up_speed).hold(0.6);
  for (auto& q : p.p) q.position_m = q.position_m + Vec3{n(rng), n(rng), n(rng)};
  return p.p;
}

double distance_to_ell(const Vec3& c, double side) {
  auto seg = [](const Vec3& p, const Vec3& a, const Vec3& b) {
    const Vec3 ab = b - a;
    const double u = std::clamp(dot(p - a, ab) / dot(ab, ab), 0.0, 1.0);
    return norm(p - (a + u * ab));
  };
  return std::min(seg(c, {0, 0, 0}, {0, 0.4, 0}), seg(c, {0, 0.4, 0}, {0.3 * side, 0.4, 0}));
}

TEST_CASE("DTW-aligned learning recovers a shape from noisy demonstrations of uneven pace") {
  // People raise the hand 0.3-0.5 m before the side stroke: the corner sits at different
  // arc-length fractions of their paths.
  std::vector<std::vector<TimedPosition>> demos;
  for (int i = 0; i < 6; ++i)
    demos.push_back(
        ell(1, 0.3 + 0.15 * i, 0.9 - 0.1 * i, i, {0.1 * i, 1.0, -2.0}, i % 2 ? 0.3 : 0.5));
  LearnOptions o;
  o.dtw_align = true;
  auto learnt = learn_gesture_definition(demos, "ell", "bob", o);
  REQUIRE(learnt.ok());
  REQUIRE(learnt->states.size() >= 4);
  double worst = 0;
  for (const auto& st : learnt->states) worst = std::max(worst, distance_to_ell(st.centre_m, 1));
  CHECK(worst < 0.06);  // every centre lies on the mean L (up 0.4 m)
  double corner = 1e9;
  for (const auto& st : learnt->states)
    corner = std::min(corner, norm(st.centre_m - Vec3{0.3, 0.4, 0}));
  CHECK(corner < 0.06);  // the far end of the side stroke is a state
  // Arc-length alignment averages the up stroke of one demonstration with the side stroke of
  // another (their shares of the path differ), so some centre falls off the L.
  auto by_fraction = learn_gesture_definition(demos, "ell", "bob", {});
  REQUIRE(by_fraction.ok());
  double worst_fraction = 0;
  for (const auto& st : by_fraction->states)
    worst_fraction = std::max(worst_fraction, distance_to_ell(st.centre_m, 1));
  WARN("learnt L: worst centre off the L " << worst << " m (DTW) vs " << worst_fraction
                                           << " m (arc-length fractions)");
  CHECK(worst_fraction > worst);

  LearnOptions wide_end = o;
  wide_end.final_threshold_scale = 2;
  auto wide = learn_gesture_definition(demos, "ell", "bob", wide_end);
  REQUIRE(wide.ok());
  REQUIRE(wide->states.size() == learnt->states.size());
  CHECK(wide->states.back().threshold_m.y == Approx(2 * learnt->states.back().threshold_m.y));
  CHECK(wide->states[1].threshold_m.y == Approx(learnt->states[1].threshold_m.y));

  MotionGestureRecognizer r(HandSide::kRight);
  REQUIRE(r.set_definitions({learnt.value()}).ok());
  r.set_person("bob");
  auto rep = run(r, ell(1, 0.5, 0.5, 99, {-0.3, 1.2, -1.8}));
  REQUIRE(rep.gestures.size() == 1);
  CHECK(rep.gestures[0].name == "ell");
  CHECK(run(r, ell(-1, 0.5, 0.5, 98, {-0.3, 1.2, -1.8})).gestures.empty());  // the mirror image
}

TEST_CASE("learn_gesture_variants separates two ways of performing one gesture") {
  std::vector<std::vector<TimedPosition>> demos;
  for (int i = 0; i < 4; ++i) {
    demos.push_back(ell(1, 0.4 + 0.1 * i, 0.5, 10 + i, {0, 1.0, -2.0}));
    demos.push_back(ell(-1, 0.5, 0.4 + 0.1 * i, 20 + i, {0, 1.0, -2.0}));
  }
  auto vs = learn_gesture_variants(demos, "ell", "", 2);
  REQUIRE(vs.ok());
  REQUIRE(vs->size() == 2);
  std::set<int> sides;
  for (const auto& v : *vs) {
    double worst_right = 0, worst_left = 0;
    for (const auto& st : v.states) {
      worst_right = std::max(worst_right, distance_to_ell(st.centre_m, 1));
      worst_left = std::max(worst_left, distance_to_ell(st.centre_m, -1));
    }
    if (worst_right < 0.05) sides.insert(1);
    if (worst_left < 0.05) sides.insert(-1);
  }
  CHECK(sides == std::set<int>{-1, 1});  // one variant per side, neither an average of both
  CHECK(learn_gesture_variants(demos, "ell", "", 0).status().code() ==
        Status::Code::kInvalidArgument);
}

TEST_CASE("Conditioning: smoothing makes a jittery rest a pause; a fixed rate fills jumps") {
  const auto line = def(
      "up", {st(0, 0.1, 0, 0.06), st(0, 0.2, 0, 0.06), st(0, 0.3, 0, 0.06), st(0, 0.4, 0, 0.06)});
  // Rest with +-5 cm jitter every frame (a skeleton joint at rest), then up 0.4 m and stop.
  Path jitter;
  jitter.hold(0.6).line({0, 0.4, 0}, 0.4).hold(1.5);
  for (std::size_t i = 0; i < 18; ++i) jitter.p[i].position_m.x += (i % 2 ? 0.05 : -0.05);
  MotionOptions strict;
  MotionGestureRecognizer raw(HandSide::kRight, strict);
  REQUIRE(raw.set_definitions({line}).ok());
  CHECK(run(raw, jitter.p).gestures.empty());  // never paused before the stroke
  MotionOptions smooth;
  smooth.smooth_s = 0.15;
  MotionGestureRecognizer sm(HandSide::kRight, smooth);
  REQUIRE(sm.set_definitions({line}).ok());
  auto rep = run(sm, jitter.p);
  REQUIRE(rep.gestures.size() == 1);
  CHECK(rep.gestures[0].name == "up");

  // The same stroke seen at 3 fps: 0.13 m between positions jumps over whole states.
  Path slow;
  slow.hold(0.6).line({0, 0.4, 0}, 0.4).hold(1.5);
  std::vector<TimedPosition> sparse;
  for (std::size_t i = 0; i < slow.p.size(); i += 10) sparse.push_back(slow.p[i]);
  MotionGestureRecognizer plain(HandSide::kRight, strict);
  REQUIRE(plain.set_definitions({line}).ok());
  MotionOptions rated;
  rated.rate_hz = 30;
  rated.pause_s = 0.5;
  MotionGestureRecognizer fill(HandSide::kRight, rated);
  REQUIRE(fill.set_definitions({line}).ok());
  CHECK(run(plain, sparse).gestures.empty());
  auto filled = run(fill, sparse);
  REQUIRE(filled.gestures.size() == 1);
  CHECK(filled.gestures[0].name == "up");
}

TEST_CASE("A slow stroke is not a pause that drifts along with the hand") {
  // 0.12 m/s: 2.4 cm in 0.2 s, so every window of it is within the 3 cm pause radius.
  const auto line = def("down_right", {st(0, -0.1, 0, 0.05), st(0, -0.2, 0, 0.05),
                                       st(0.1, -0.2, 0, 0.05), st(0.2, -0.2, 0, 0.05)});
  Path slow;
  slow.hold(0.5).line({0, -0.2, 0}, 0.12).line({0.2, -0.2, 0}, 0.12).hold(1.5);
  MotionOptions moves;  // drifting_pause_moves by default
  MotionGestureRecognizer r(HandSide::kRight, moves);
  REQUIRE(r.set_definitions({line}).ok());
  auto rep = run(r, slow.p);
  REQUIRE(rep.gestures.size() == 1);
  CHECK(rep.gestures[0].name == "down_right");
  MotionOptions follows;
  follows.drifting_pause_moves = false;
  MotionGestureRecognizer old(HandSide::kRight, follows);
  REQUIRE(old.set_definitions({line}).ok());
  CHECK(run(old, slow.p).gestures.empty());  // the anchor followed the hand down the stroke
}

}  // namespace
}  // namespace hri

namespace hri {
namespace {

TEST_CASE("A definition scaled to a larger person recognises that person's larger motion") {
  // Learnt for a reference arm; a person with arms 1.5 times as long moves 1.5 times as far.
  const GestureDefinition unit =
      def("swipe", {st(0.2, 0, 0, 0.06), st(0.4, 0, 0, 0.06), st(0.6, 0, 0, 0.06)});
  Path big;
  big.hold(0.5).line({0.9, 0, 0}).hold(1.5);
  MotionGestureRecognizer r(HandSide::kRight);
  REQUIRE(r.set_definitions({unit}).ok());
  CHECK(run(r, big.p).gestures.empty());  // at the reference size it overshoots its cells
  auto scaled = scaled_gesture_definition(unit, 1.5);
  REQUIRE(scaled.ok());
  CHECK(scaled->states[2].centre_m.x == Approx(0.9));
  CHECK(scaled->states[2].threshold_m.y == Approx(0.09));
  REQUIRE(r.set_definitions({*scaled}).ok());
  const auto rep = run(r, big.p);
  REQUIRE(rep.gestures.size() == 1);
  CHECK(rep.gestures[0].name == "swipe");
  for (double bad : {0.0, -1.0, std::numeric_limits<double>::quiet_NaN()}) {
    auto s = scaled_gesture_definition(unit, bad);
    REQUIRE_FALSE(s.ok());
    CHECK_THAT(s.status().message(), Catch::Contains("swipe"));
  }
}

}  // namespace
}  // namespace hri
