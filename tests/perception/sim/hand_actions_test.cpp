// The simulator's actions for the hand tracker's hard cases: cross_hands (both hands across
// each other and back) and hand_behind_body (a hand hidden behind the torso), as the truth
// reports them (README "script").
#include <catch2/catch.hpp>
#include <cmath>
#include <nlohmann/json.hpp>

#include "perception/sim/sim_source.h"
#include "sim_test_util.h"

using nlohmann::json;
using namespace hri;

namespace {

using simtest::vec;

json with_script(json script, double duration_s) {
  json s = simtest::base_scenario(duration_s);
  json p = simtest::standing_person(1.9);
  p["sleeves"] = "long";
  s["people"] = json::array({p});
  s["imperfection"] = {{"sway_m", 0.0}, {"gesture_speed_var", 0.0}, {"gesture_size_var", 0.0}};
  s["script"] = std::move(script);
  return s;
}

// Lateral offset of a hand from the body's mid line, + = towards the person's left. The person
// faces the camera (-x), so their left is -y.
double lateral(const json& person, const char* side) {
  return -(vec(person["hands"][side]["position"]).y - person["position"][1].get<double>());
}

}  // namespace

TEST_CASE("cross_hands moves each hand to the other side and back", "[sim][script][hands]") {
  // Timing with no speed variation: raise 0.6 + pause 0.3, motion 2 x 2.4 s, pause, lower.
  auto src = simtest::source_from(
      with_script(json::array({{{"t", 0.5}, {"action", "cross_hands"}, {"repeats", 2}}}), 8));
  double start_l = 0, start_r = 0, mid_l = 0, mid_r = 0, mid_right_nearer = 0;
  bool both_driven = true;
  for (int i = 0; i < 8 * 30; ++i) {
    const json t = simtest::truth_of(*simtest::next_frame(*src));
    const double ts = t["t_s"].get<double>();
    const json& p = t["people"][0];
    if (ts > 1.45 && ts < 1.55) {  // motion starts at 1.4 s: each hand on its own side
      start_l = lateral(p, "left"), start_r = lateral(p, "right");
    }
    if (ts > 2.55 && ts < 2.65) {  // half a cycle later: crossed over
      mid_l = lateral(p, "left"), mid_r = lateral(p, "right");
      // The right hand passes in front (nearer the camera, smaller x).
      mid_right_nearer =
          vec(p["hands"]["left"]["position"]).x - vec(p["hands"]["right"]["position"]).x;
    }
    if (ts > 0.6 && ts < 6.5)
      both_driven = both_driven && p["hands"]["left"]["action"] == "cross_hands" &&
                    p["hands"]["right"]["action"] == "cross_hands";
  }
  CHECK(start_l > 0.10);
  CHECK(start_r < -0.10);
  CHECK(mid_l < -0.10);
  CHECK(mid_r > 0.10);
  CHECK(mid_right_nearer > 0.05);
  CHECK(both_driven);
}

TEST_CASE("hand_behind_body hides the hand behind the torso and brings it back",
          "[sim][script][hands]") {
  auto src = simtest::source_from(with_script(
      json::array({{{"t", 0.5}, {"action", "hand_behind_body"}, {"duration_s", 1.5}}}), 5));
  bool behind_checked = false, back_checked = false;
  for (int i = 0; i < 5 * 30; ++i) {
    auto f = simtest::next_frame(*src);
    const json t = simtest::truth_of(*f);
    const double ts = t["t_s"].get<double>();
    const json& p = t["people"][0];
    const Vec3 hand = vec(p["hands"]["right"]["position"]);
    const Vec3 pelvis = vec(p["joints"]["pelvis"]);
    if (ts > 1.5 && ts < 2.6 && !behind_checked) {  // held behind from 1.3 s to 2.8 s
      behind_checked = true;
      // Behind the body: further from the camera (larger x) than the back of the torso.
      CHECK(hand.x - pelvis.x > 0.15);
      CHECK(p["hands"]["right"]["action"] == "hand_behind_body");
      // Out of view: what the camera sees at the hand's pixel is much nearer than the hand.
      const Vec3 c = f->camera.to_camera(hand);
      const auto px = f->camera.project(c);
      const int u = static_cast<int>(px[0]), v = static_cast<int>(px[1]);
      REQUIRE(u >= 0);
      REQUIRE(u < f->width());
      const double seen = f->depth_at(u, v) / 1000.0;
      CHECK(seen > 0);
      CHECK(seen < c.z - 0.15);
    }
    if (ts > 4.0 && !back_checked) {  // ended at 3.6 s: hanging at the side again
      back_checked = true;
      CHECK(std::abs(hand.x - pelvis.x) < 0.12);
      CHECK(p["hands"]["right"]["action"].is_null());
      CHECK(lateral(p, "right") < -0.15);
    }
  }
  CHECK(behind_checked);
  CHECK(back_checked);
}

TEST_CASE("cross_hands drives both hands: a 'hand' field is refused", "[sim][scenario][hands]") {
  json s = with_script(json::array({{{"action", "cross_hands"}, {"hand", "left"}}}), 3);
  auto r = sim::parse_scenario(s.dump(), "test");
  REQUIRE_FALSE(r.ok());
  CHECK(r.status().field() == "/script/0/hand");
}
