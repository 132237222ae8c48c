// play_motion: a simulated person moving with a recorded Bandai Namco clip (perception/sim/
// motion.h). Bad entries are refused at parse with their pointer, a missing clip at open with the
// file; with the shared data the truth joints keep the clip's bone lengths, a walk walks forward
// from the person's position and heading (in_place keeps it on the spot), and the rendered body
// is where the truth says. Skipped loudly without ../shared/data.
#include "perception/sim/motion.h"

#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "perception/sim/sim_source.h"
#include "sim_test_util.h"
#include "tests/test_util.h"

using nlohmann::json;
using namespace hri;
using namespace hri::sim;
using simtest::vec;

namespace {

const std::string kWalkSad = "bandai-namco-motion-emotion/data/dataset-1_walk_sad_001.bvh";

json motion_scenario(const json& entry, double duration_s = 3) {
  json j = simtest::base_scenario(duration_s);
  json p = simtest::standing_person(2.5);
  p["start"] = {{"x", 2.5}, {"y", 0.4}, {"facing_deg", 180}};
  p["imperfection"] = {{"sway_m", 0.0}};
  j["people"] = json::array({p});
  j["script"] = json::array({entry});
  return j;
}

Status parse_error(const json& j) {
  auto s = parse_scenario(j.dump(), "test.json");
  REQUIRE_FALSE(s.ok());
  return s.status();
}

bool have_data() {
  const std::string root = simtest::fast_options().data_root;
  if (std::filesystem::exists(root + "/" + kWalkSad)) return true;
  WARN("skipped: " << root << "/" << kWalkSad << " is absent (../shared/data not installed)");
  return false;
}

std::unique_ptr<SimSource> open(const json& j) {
  hri::test::TempDir dir;  // removed at once: the scenario is read at open
  const std::string path = dir.file("motion.json");
  std::ofstream(path) << j.dump();
  auto s = open_sim(path, simtest::fast_options());
  if (!s.ok()) FAIL(s.status().to_string());
  return std::move(s).value();
}

double dist(Vec3 a, Vec3 b) { return norm(a - b); }

}  // namespace

TEST_CASE("PlayMotionEntriesAreCheckedAtParse", "[sim][motion]") {
  json e = {{"action", "play_motion"}};
  Status s = parse_error(motion_scenario(e));
  CHECK(s.field() == "/script/0");
  CHECK(s.message().find("missing field 'clip'") != std::string::npos);
  for (const char* bad : {"/abs/clip.bvh", "a/../../etc/clip.bvh", "clip.txt", ""}) {
    INFO(bad);
    e["clip"] = bad;
    s = parse_error(motion_scenario(e));
    CHECK(s.field() == "/script/0/clip");
  }
  e["clip"] = kWalkSad;
  e["in_place"] = "yes";
  CHECK(parse_error(motion_scenario(e)).field() == "/script/0/in_place");
  e.erase("in_place");
  e["speed"] = 2;
  CHECK(parse_error(motion_scenario(e)).field() == "/script/0/speed");
  e.erase("speed");
  e["duration_s"] = 5;
  auto ok = parse_scenario(motion_scenario(e).dump(), "test.json");
  REQUIRE(ok.ok());
  CHECK(ok->script[0].kind == ActionKind::kPlayMotion);
  CHECK(ok->script[0].motion == -1);  // parsing reads no file
}

TEST_CASE("AMissingClipFailsTheOpenNamingTheEntryAndTheFile", "[sim][motion]") {
  hri::test::TempDir dir;
  const std::string path = dir.file("missing.json");
  std::ofstream(path) << motion_scenario({{"action", "play_motion"},
                                          {"clip", "no-such-set/clip_001.bvh"},
                                          {"duration_s", 2}})
                             .dump();
  SourceOptions o = simtest::fast_options();
  o.data_root = dir.path();
  auto s = open_sim(path, o);
  REQUIRE_FALSE(s.ok());
  CHECK(s.status().code() == Status::Code::kNotFound);
  CHECK(s.status().field() == "/script/0/clip");
  const std::string want =
      (std::filesystem::path(dir.path()) / "no-such-set/clip_001.bvh").string();
  CHECK(s.status().message().find(want) != std::string::npos);
  // A ScriptPlayer over a scenario whose clips were not loaded refuses instead of standing still.
  auto sc = load_scenario(path);
  REQUIRE(sc.ok());
  CHECK_THROWS_AS(ScriptPlayer(*sc, 1), std::invalid_argument);
}

TEST_CASE("TheClipLoopsAndKeepsItsBoneLengths", "[sim][motion]") {
  if (!have_data()) return;
  auto m = load_motion(simtest::fast_options().data_root, kWalkSad);
  REQUIRE(m.ok());
  CHECK(m->frame_time_s == Approx(1.0 / 30).epsilon(1e-3));
  CHECK(m->frames.size() == 347);
  const MotionPose a = m->at(2.0), b = m->at(2.0 + m->length_s());
  CHECK(dist(a.hips, b.hips) < 1e-9);
  CHECK(dist(a.hand[1], b.hand[1]) < 1e-9);
  // First frame: hips above the origin, facing +x, upright (+z), in metres.
  const MotionPose& f0 = m->frames.front();
  CHECK(std::hypot(f0.hips.x, f0.hips.y) < 1e-9);
  CHECK(pose_facing(f0) == Approx(0).margin(1e-9));
  CHECK(f0.head.z > 1.3);
  CHECK(f0.head.z < 1.7);
  CHECK(std::min(f0.ankle[0].z, f0.ankle[1].z) < 0.15);
  // Bandai's thigh is 39.08 cm, the shin 40.99 cm, in every frame.
  for (double t : {0.0, 3.3, 7.1}) {
    const MotionPose p = m->at(t);
    for (int s = 0; s < 2; ++s) {
      CHECK(dist(p.hip[s], p.knee[s]) == Approx(0.3908).margin(0.002));
      CHECK(dist(p.knee[s], p.ankle[s]) == Approx(0.4099).margin(0.002));
    }
  }
  // The person's left is the clip's _L: facing +x, left is +y.
  CHECK(f0.shoulder[0].y > f0.shoulder[1].y);
}

TEST_CASE("APersonWalksWithTheClipFromTheirPositionAndHeading", "[sim][motion]") {
  if (!have_data()) return;
  auto src = open(
      motion_scenario({{"action", "play_motion"}, {"clip", kWalkSad}, {"duration_s", 2.5}}, 3.0));
  const double scale = 1.50 / src->scenario().motions.at(0)->frames.front().neck.z;
  json first, later, end;
  FramePtr later_frame;
  for (int i = 0; i < 85; ++i) {
    FramePtr f = simtest::next_frame(*src);
    if (i == 0) first = simtest::truth_of(*f)["people"][0];
    if (i == 30) later = simtest::truth_of(*f)["people"][0], later_frame = f;
    if (i == 84) end = simtest::truth_of(*f)["people"][0];
  }
  const json& j0 = first["joints"];
  // Anchored: the hips above the start position, facing the start heading (180: towards -x).
  CHECK(vec(j0["pelvis"]).x == Approx(2.5).margin(0.01));
  CHECK(vec(j0["pelvis"]).y == Approx(0.4).margin(0.01));
  CHECK(std::abs(std::abs(first["facing_deg"].get<double>()) - 180) < 1.0);
  CHECK(first["walking"] == false);
  // Scaled to the person (neck height 1.50 m for 1.75 m), bones rigid.
  CHECK(vec(j0["neck"]).z == Approx(1.50).margin(0.005));
  const json& j2 = later["joints"];
  CHECK(dist(vec(j2["hip_l"]), vec(j2["knee_l"])) == Approx(0.3908 * scale).margin(0.004));
  CHECK(dist(vec(j2["knee_r"]), vec(j2["foot_r"])) == Approx(0.4099 * scale).margin(0.004));
  // The clip walks forward, i.e. towards -x here, and the truth says it is a play_motion.
  const Vec3 moved = vec(j2["pelvis"]) - vec(j0["pelvis"]);
  CHECK(moved.x < -0.4);
  CHECK(std::abs(moved.y) < 0.3);
  CHECK(later["actions"][0]["type"] == "play_motion");
  CHECK(dist(vec(j2["spine"]), vec(j2["pelvis"])) > 0.1);
  // The head centre lies on the clip's neck-head line, 0.13 m (scaled) above the neck.
  CHECK(dist(vec(j2["head"]), vec(j2["neck"])) == Approx(0.13).margin(0.002));
  // The rendered body is where the truth is: depth at the pelvis and head pixels.
  for (const char* joint : {"pelvis", "head"}) {
    INFO(joint);
    const Vec3 c = later_frame->camera.to_camera(vec(j2[joint]));
    const auto px = later_frame->camera.project(c);
    const int z = px[0] >= 0 && px[1] >= 0 && px[0] < 640 && px[1] < 480
                      ? later_frame->depth_at(static_cast<int>(px[0]), static_cast<int>(px[1]))
                      : -1;
    INFO("pixel " << px[0] << ", " << px[1] << " camera z " << c.z << " depth " << z);
    REQUIRE(px[0] >= 0);
    REQUIRE(px[1] >= 0);
    CHECK(z > 0);
    CHECK(std::abs(z / 1000.0 - c.z) < 0.15);
  }
  // After the motion (2.5 s) the person stands where it was anchored again.
  CHECK(vec(end["joints"]["pelvis"]).x == Approx(2.5).margin(0.02));
}

TEST_CASE("InPlaceKeepsTheClipOnTheSpot", "[sim][motion]") {
  if (!have_data()) return;
  auto src = open(motion_scenario(
      {{"action", "play_motion"}, {"clip", kWalkSad}, {"duration_s", 2.5}, {"in_place", true}},
      2.5));
  double far = 0, knee_travel = 0;
  Vec3 knee0;
  for (int i = 0; i < 70; ++i) {
    const json p = simtest::truth_of(*simtest::next_frame(*src))["people"][0];
    const Vec3 pelvis = vec(p["joints"]["pelvis"]), knee = vec(p["joints"]["knee_l"]);
    far = std::max(far, std::hypot(pelvis.x - 2.5, pelvis.y - 0.4));
    if (i == 0) knee0 = knee;
    knee_travel = std::max(knee_travel, dist(knee, knee0));
  }
  CHECK(far < 0.01);
  CHECK(knee_travel > 0.15);  // the legs still walk
}
