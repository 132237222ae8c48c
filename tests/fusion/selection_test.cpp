// Object selection (fusion/selection.h): the preference table and its fallbacks (5.3, 5.4), the
// PRS of pointing (5.6-5.8) and attention (6.2) with numbers computed by hand, the top-n list,
// learning from a confirmation, and the profile.pointing fold with erasure.
//
// The scene of most cases: the hand (and the eyes for attention) at (0, 0, 1.2), the person
// standing at the origin; object "a" centred at (2, 0, 1.2) (straight ahead, 2 m: medium height,
// middle distance), object "b" centred at (2, 2, 1.2) (45° to the left, 2.83 m: medium, middle).
#include "fusion/selection.h"

#include <catch2/catch.hpp>
#include <cmath>
#include <numbers>

using namespace hri;
using json = nlohmann::json;

namespace {

constexpr Micros kT0 = 1'700'000'000'000'000;
constexpr double kDeg = std::numbers::pi / 180;

Event event(const char* type, json payload, std::optional<std::string> user = {}) {
  Event e;
  e.type = type;
  e.source = "test";
  e.occurred_at = kT0;
  e.user_id = std::move(user);
  e.payload = std::move(payload);
  return e;
}

// An object whose centre is `centre` (its base half its 0.1 m height lower).
void add(WorldState* w, const std::string& id, Point3 centre) {
  ObjectRegistered r;
  r.object_id = id;
  r.type = "cup";
  r.position = {centre.x, centre.y, centre.z - 0.05};
  r.size = {0.1, 0.1, 0.1};
  REQUIRE(w->apply(event(kObjectRegistered, r)));
}

WorldState scene() {
  WorldState w;
  add(&w, "a", {2, 0, 1.2});
  add(&w, "b", {2, 2, 1.2});
  return w;
}

// A vector from the hand in the horizontal plane, `deg` to the left of +x.
PointingVector vec(const char* method, double deg, double quality) {
  PointingVector v;
  v.person_id = "p1";
  v.method = method;
  v.origin = {0, 0, 1.2};
  v.direction = {std::cos(deg * kDeg), std::sin(deg * kDeg), 0};
  v.quality = quality;
  return v;
}

const Point3 kPerson{0, 0, 0};

const ObjectPrs& prs_of(const SelectionResult& r, const std::string& id) {
  for (const auto& o : r.all)
    if (o.object_id == id) return o;
  FAIL("no object " << id);
  throw 0;
}

Event count_event(const std::string& user, const char* method, const char* height,
                  const char* distance, int correct) {
  ProfilePointing p;
  p.method = method;
  p.height = height;
  p.distance = distance;
  p.correct = correct;
  p.learned_from = "api";
  return event(kProfilePointing, p, user);
}

}  // namespace

TEST_CASE("LevelsFollowTheThesisBoundaries", "[fusion][selection]") {
  CHECK(height_level(0.69) == HeightLevel::kLow);
  CHECK(height_level(0.7) == HeightLevel::kMedium);  // 0.7 <= medium <= 1.5
  CHECK(height_level(1.5) == HeightLevel::kMedium);
  CHECK(height_level(1.51) == HeightLevel::kHigh);
  CHECK(distance_level(1.49) == DistanceLevel::kNear);
  CHECK(distance_level(1.5) == DistanceLevel::kMiddle);
  CHECK(distance_level(3.0) == DistanceLevel::kMiddle);
  CHECK(distance_level(3.01) == DistanceLevel::kFar);
  CHECK(parse_pointing_method("forearm") == PointingMethod::kForearm);
  CHECK_FALSE(parse_pointing_method("nose").has_value());
  CHECK(to_string(HeightLevel::kHigh) == "high");
  CHECK(parse_distance_level("far") == DistanceLevel::kFar);
  CHECK_FALSE(parse_height_level("tall").has_value());
}

TEST_CASE("GenericPreferencesAreTable5_4", "[fusion][selection]") {
  const PreferenceCounts& g = generic_preferences();
  using H = HeightLevel;
  using D = DistanceLevel;
  const auto eye = PointingMethod::kEyeHand, fore = PointingMethod::kForearm;
  // Table 5-4 (rows near/middle/far, columns low/medium/high), eye/face-hand : forearm.
  CHECK(method_preference(g, eye, H::kLow, D::kNear) == Approx(0.6019));
  CHECK(method_preference(g, fore, H::kLow, D::kNear) == Approx(0.3981));
  CHECK(method_preference(g, eye, H::kMedium, D::kNear) == Approx(0.5657));
  CHECK(method_preference(g, eye, H::kHigh, D::kNear) == Approx(0.7759));
  CHECK(method_preference(g, eye, H::kLow, D::kMiddle) == Approx(0.6113));
  CHECK(method_preference(g, fore, H::kMedium, D::kMiddle) == Approx(0.4247));
  CHECK(method_preference(g, eye, H::kHigh, D::kMiddle) == Approx(0.7683));
  CHECK(method_preference(g, eye, H::kLow, D::kFar) == Approx(0.8398));
  CHECK(method_preference(g, eye, H::kMedium, D::kFar) == Approx(0.8187));
  CHECK(method_preference(g, fore, H::kHigh, D::kFar) == Approx(0.0769));
  // Counts = ratio x 100 per cell.
  CHECK(g.c[0][2][2] == Approx(92.31));
  CHECK(g.c[1][0][0] == Approx(39.81));
}

TEST_CASE("PreferencesFallBackFromTheCellToTheOverallToTheGenericTable", "[fusion][selection]") {
  using H = HeightLevel;
  using D = DistanceLevel;
  const auto eye = PointingMethod::kEyeHand, fore = PointingMethod::kForearm;
  PreferenceCounts p;
  p.c[0][0][0] = 3;  // eye_hand, low, near
  p.c[1][0][0] = 1;  // forearm, low, near
  p.c[1][1][1] = 4;  // forearm, medium, middle
  CHECK(p.total(eye) == 3);
  CHECK(p.total(fore) == 5);
  // 5.4 in a cell with counts: 3 / (3 + 1) and 0 / (0 + 4).
  CHECK(method_preference(p, eye, H::kLow, D::kNear) == Approx(0.75));
  CHECK(method_preference(p, eye, H::kMedium, D::kMiddle) == 0);
  CHECK(method_preference(p, fore, H::kMedium, D::kMiddle) == 1);
  // No count at (high, far): the person's overall 5.3, 3 / 8 and 5 / 8.
  CHECK(method_preference(p, eye, H::kHigh, D::kFar) == Approx(0.375));
  CHECK(method_preference(p, fore, H::kHigh, D::kFar) == Approx(0.625));
  // No count at all: the generic table.
  CHECK(method_preference(PreferenceCounts{}, eye, H::kHigh, D::kFar) == Approx(0.9231));
}

TEST_CASE("AngleToIsTheAngleBetweenTheVectorAndTheLine", "[fusion][selection]") {
  CHECK(angle_to_deg({0, 0, 0}, {1, 0, 0}, {1, 1, 0}) == Approx(45));
  CHECK(angle_to_deg({0, 0, 0}, {2, 0, 0}, {1, 1, 0}) == Approx(45));  // length does not matter
  CHECK(angle_to_deg({1, 1, 1}, {0, 0, -1}, {1, 1, 0}) == Approx(0).margin(1e-12));
  CHECK(angle_to_deg({0, 0, 0}, {1, 0, 0}, {-3, 0, 0}) == Approx(180));
  CHECK(angle_to_deg({0, 0, 0}, {0, 0, 0}, {1, 0, 0}) == 180);  // no direction
  CHECK(angle_to_deg({1, 2, 3}, {1, 0, 0}, {1, 2, 3}) == 0);    // the object at the hand
}

TEST_CASE("PointingPrsFollowsEquations5_6To5_8", "[fusion][selection]") {
  // eye_hand at 10° (q 0.8), forearm at -20° (q 0.5), generic preferences at (medium, middle):
  // eye 0.5753, forearm 0.4247, so p(eye) = 0.8 x 0.5753 = 0.46024, p(forearm) = 0.5 x 0.4247
  // = 0.21235 (5.7). Object a: angles 10° and 20°, x = 10/12 and 20/20, N = 0.281912 and
  // 0.241971 (5.8), p(a) = 0.46024 x 0.281912 + 0.21235 x 0.241971 = 0.181130 (5.6).
  // Object b (45°): angles 35° and 65°, N(35/12) = 0.00567088, N(65/20) = 0.00202905,
  // p(b) = 0.00304083.
  const WorldState w = scene();
  const auto r = pointing_prs({vec("eye_hand", 10, 0.8), vec("forearm", -20, 0.5)}, w, kPerson,
                              generic_preferences());
  REQUIRE(r.all.size() == 2);
  const ObjectPrs& a = prs_of(r, "a");
  REQUIRE(a.terms.size() == 2);
  CHECK(a.terms[0].method == "eye_hand");
  CHECK(a.terms[0].angle_deg == Approx(10));
  CHECK(a.terms[0].p_method == Approx(0.46024));
  CHECK(a.terms[0].p_given == Approx(0.281912));
  CHECK(a.terms[1].method == "forearm");
  CHECK(a.terms[1].angle_deg == Approx(20));
  CHECK(a.terms[1].p_method == Approx(0.21235));
  CHECK(a.terms[1].p_given == Approx(0.241971));
  CHECK(a.prs == Approx(0.181130));
  CHECK(prs_of(r, "b").prs == Approx(0.00304083));
  REQUIRE(r.top.size() == 2);
  CHECK(r.top[0].object_id == "a");
}

TEST_CASE("PersonalPreferencesCanChangeTheSelection", "[fusion][selection]") {
  // eye_hand at 30° (15° from b, 30° from a), forearm at 5° (5° from a, 40° from b), q = 1.
  // Generic (medium, middle): p(a) = 0.5753 N(2.5) + 0.4247 N(0.25) = 0.174302,
  //                           p(b) = 0.5753 N(1.25) + 0.4247 N(2) = 0.128008: a.
  // A person who only ever pointed with the eye-hand line (3 counts at low/near, none at
  // medium/middle, so their 5.3 gives eye 1, forearm 0): p(a) = N(2.5) = 0.0175283,
  // p(b) = N(1.25) = 0.182649: b.
  const WorldState w = scene();
  const std::vector<PointingVector> g = {vec("eye_hand", 30, 1), vec("forearm", 5, 1)};
  const auto generic = pointing_prs(g, w, kPerson, generic_preferences());
  CHECK(prs_of(generic, "a").prs == Approx(0.174302));
  CHECK(prs_of(generic, "b").prs == Approx(0.128008));
  CHECK(generic.top[0].object_id == "a");
  PreferenceCounts eye_only;
  eye_only.c[0][0][0] = 3;
  const auto personal = pointing_prs(g, w, kPerson, eye_only);
  CHECK(prs_of(personal, "a").prs == Approx(0.0175283));
  CHECK(prs_of(personal, "b").prs == Approx(0.182649));
  CHECK(personal.top[0].object_id == "b");
}

TEST_CASE("TopNIsBestFirstWithTiesById", "[fusion][selection]") {
  WorldState w;
  add(&w, "c", {2, 0, 1.2});   // straight ahead
  add(&w, "b", {2, 2, 1.2});   // 45° left
  add(&w, "a", {2, -2, 1.2});  // 45° right: ties with b
  add(&w, "d", {-2, 0, 1.2});  // behind
  SelectionParams params;
  params.top_n = 3;
  const auto r = pointing_prs({vec("eye_hand", 0, 1)}, w, kPerson, generic_preferences(), params);
  REQUIRE(r.all.size() == 4);
  CHECK(r.all[0].object_id == "a");  // `all` in id order
  REQUIRE(r.top.size() == 3);
  CHECK(r.top[0].object_id == "c");
  CHECK(r.top[1].object_id == "a");
  CHECK(r.top[2].object_id == "b");
  CHECK(r.top[1].prs == r.top[2].prs);
  // A vector of an unknown method contributes nothing.
  const auto none = pointing_prs({vec("elbow", 0, 1)}, w, kPerson, generic_preferences());
  CHECK(none.all[0].prs == 0);
  CHECK(none.all[0].terms.empty());
}

TEST_CASE("AttentionPrsFollowsEquation6_2", "[fusion][selection]") {
  // Looking straight at a with q 0.9: p(a) = 0.9 N(0) = 0.9 x 0.398942 = 0.359048; b is 45° off,
  // x = 45/15 = 3: p(b) = 0.9 N(3) = 0.00398866.
  AttentionVector att;
  att.source = "gaze_tracker";
  att.origin = {0, 0, 1.2};
  att.direction = {1, 0, 0};
  att.quality = 0.9;
  const auto r = attention_prs(att, scene());
  CHECK(prs_of(r, "a").prs == Approx(0.359048));
  CHECK(prs_of(r, "b").prs == Approx(0.00398866));
  REQUIRE(prs_of(r, "b").terms.size() == 1);
  CHECK(prs_of(r, "b").terms[0].method == "attention");
  CHECK(prs_of(r, "b").terms[0].angle_deg == Approx(45));
  CHECK(prs_of(r, "b").terms[0].p_method == 0.9);
  CHECK(r.top[0].object_id == "a");
}

TEST_CASE("AConfirmationCountsTheVectorsThatPickedTheObject", "[fusion][selection]") {
  const WorldState w = scene();
  const std::vector<PointingVector> g = {vec("eye_hand", 30, 1), vec("forearm", 5, 1)};
  // The eye-hand line was nearest b (15° against 30°), the forearm nearest a.
  auto b = learn_from_confirmation(g, w, kPerson, "b");
  REQUIRE(b.size() == 1);
  CHECK(b[0].op == "count");
  CHECK(b[0].method == "eye_hand");
  CHECK(b[0].height == "medium");
  CHECK(b[0].distance == "middle");
  CHECK(b[0].correct == 1);
  CHECK(b[0].learned_from == "confirmation");
  auto a = learn_from_confirmation(g, w, kPerson, "a");
  REQUIRE(a.size() == 1);
  CHECK(a[0].method == "forearm");
  CHECK(learn_from_confirmation(g, w, kPerson, "ghost").empty());
  // A vector that picked neither (pointing at 90°, nearer b) teaches nothing about a.
  CHECK(learn_from_confirmation({vec("eye_hand", 90, 1)}, w, kPerson, "a").empty());

  // The learned counts fold into the person's profile and their preference follows.
  PointingProfiles profiles;
  for (const auto& p : b) CHECK(profiles.apply(event(kProfilePointing, p, "ann")));
  CHECK(method_preference(profiles.counts_for("ann"), PointingMethod::kEyeHand,
                          HeightLevel::kMedium, DistanceLevel::kMiddle) == 1);
}

TEST_CASE("PointingProfilesFoldCountsClearAndErasure", "[fusion][selection]") {
  PointingProfiles p;
  CHECK(&p.counts_for("ann") == &generic_preferences());
  CHECK(&p.counts_for("") == &generic_preferences());
  CHECK(p.apply(count_event("ann", "eye_hand", "low", "near", 2)));
  CHECK(p.apply(count_event("ann", "eye_hand", "low", "near", 3)));
  CHECK(p.apply(count_event("ann", "forearm", "high", "far", 1)));
  CHECK(p.apply(count_event("bob", "forearm", "low", "near", 4)));
  CHECK(p.counts_for("ann").c[0][0][0] == 5);  // counts add
  CHECK(p.counts_for("ann").c[1][2][2] == 1);
  CHECK(p.counts_for("bob").c[1][0][0] == 4);
  // Ignored: no user, a zero count, another type.
  CHECK_FALSE(p.apply(count_event("", "eye_hand", "low", "near", 1)));
  CHECK_FALSE(p.apply(
      event(kProfilePointing,
            {{"op", "count"}, {"method", "eye_hand"}, {"height", "low"}, {"distance", "near"}})));
  CHECK_FALSE(p.apply(count_event("ann", "eye_hand", "low", "near", 0)));
  CHECK_FALSE(p.apply(event("speech.utterance", {{"text", "x"}}, "ann")));

  // Snapshot round trip through the projection.
  PointingProfilesModel model;
  CHECK(model.name() == "pointing_profiles");
  std::vector<Event> out;
  model.apply(count_event("ann", "eye_hand", "low", "near", 5), &out);
  model.apply(count_event("ann", "forearm", "high", "far", 1), &out);
  model.apply(count_event("bob", "forearm", "low", "near", 4), &out);
  CHECK(out.empty());
  CHECK(model.snapshot() == p.to_json());
  PointingProfilesModel restored;
  REQUIRE(restored.restore(json::parse(model.snapshot().dump())).ok());
  CHECK(restored.snapshot() == model.snapshot());
  CHECK(restored.restore(json{{"users", {{"x", {{"counts", {{{"method", "nose"}}}}}}}}}).code() ==
        Status::Code::kCorruption);
  CHECK(restored.snapshot() == model.snapshot());

  // clear drops the person's counts; user.erased drops the person (envelope or payload user_id).
  CHECK(p.apply(event(kProfilePointing, {{"op", "clear"}}, "ann")));
  CHECK(&p.counts_for("ann") == &generic_preferences());
  CHECK_FALSE(p.apply(event(kProfilePointing, {{"op", "clear"}}, "ann")));
  CHECK(p.apply(event("user.erased", json::object(), "bob")));
  CHECK(&p.counts_for("bob") == &generic_preferences());
  CHECK(p.apply(count_event("cy", "forearm", "low", "near", 1)));
  CHECK(p.apply(event("user.erased", {{"user_id", "cy"}})));
  CHECK(p.users().empty());
}
