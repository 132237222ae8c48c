// The script player through the source: closed-loop answers to robot questions, timeouts,
// leaving, gestures and pointing with their imperfections, as the truth reports them.
#include <catch2/catch.hpp>
#include <cmath>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "perception/sim/body.h"
#include "perception/sim/sim_source.h"
#include "sim_test_util.h"

using nlohmann::json;
using namespace hri;
using namespace hri::sim;

namespace {

using simtest::vec;

Event robot_say(const std::string& text) {
  Event e;
  e.type = "robot.say";
  e.mode = Mode::kSimulated;
  e.payload = {{"text", text}};
  return e;
}

std::unique_ptr<SimSource> bundled(const std::string& name, const SourceOptions& o,
                                   void (*edit)(Scenario&) = nullptr) {
  auto s = load_scenario(name);
  REQUIRE(s.ok());
  if (edit) edit(*s);
  return std::make_unique<SimSource>(std::move(s).value(), o, "sim:" + name);
}

// Frames until `pred(truth)` holds; fails after `max_frames`.
template <typename Pred>
json run_until(SimSource& s, Pred pred, int max_frames) {
  for (int i = 0; i < max_frames; ++i) {
    auto f = s.next(std::chrono::milliseconds(1000));
    REQUIRE(f.ok());
    json t = simtest::truth_of(**f);
    if (pred(t)) return t;
  }
  FAIL("condition not reached in " << max_frames << " frames");
  return {};
}

}  // namespace

TEST_CASE("A robot question matching the wait gets the scripted answer", "[sim][script]") {
  auto src = bundled("demo", simtest::fast_options());
  // Until the wait is armed (after "bring me that cup").
  json t = run_until(
      *src, [](const json& t) { return t["waits"][0]["state"] == "waiting"; }, 900);
  CHECK(t["people"][0]["speech"].is_null());
  // A question that does not match changes nothing.
  src->observe(robot_say("hello, nice weather"));
  t = simtest::truth_of(*simtest::next_frame(*src));
  CHECK(t["waits"][0]["state"] == "waiting");
  CHECK(t["robot_heard"][0]["matched"] == 0);
  // The matching one.
  src->observe(robot_say("Do you want me to bring the cup number 1?"));
  t = simtest::truth_of(*simtest::next_frame(*src));
  CHECK(t["waits"][0]["state"] == "matched");
  CHECK(t["robot_heard"][0]["matched"] == 1);
  const std::int64_t matched_us = t["waits"][0]["resolved_us"];
  t = run_until(
      *src, [](const json& t) { return !t["people"][0]["speech"].is_null(); }, 60);
  CHECK(t["people"][0]["speech"]["text"] == "yes");
  const std::int64_t start_us = t["people"][0]["speech"]["start_us"];
  // The reaction delay (0.8 s), to within a frame.
  CHECK(std::abs(start_us - matched_us - 800000) <= 34000);
  bool nodded = false;
  for (const json& a : t["people"][0]["actions"]) nodded |= a["type"] == "turn_head";
  CHECK(nodded);
  // The answer's clip arrives once it has been spoken.
  std::vector<AudioClip> clips;
  for (int i = 0; i < 60 && clips.empty(); ++i) {
    simtest::next_frame(*src);
    for (auto& c : src->take_audio())
      if (c.text == "yes") clips.push_back(c);
  }
  REQUIRE(clips.size() == 1);
  CHECK(clips[0].start_us == start_us);
  CHECK(clips[0].speaker == "alice");
  CHECK(clips[0].samples.empty());  // fast_speech
}

TEST_CASE("With no matching question the wait times out and the script goes on", "[sim][script]") {
  auto src = bundled("demo", simtest::fast_options());
  json t = run_until(
      *src, [](const json& t) { return t["waits"][0]["state"] == "waiting"; }, 900);
  const std::int64_t armed = t["waits"][0]["armed_us"];
  t = run_until(
      *src, [](const json& t) { return t["waits"][0]["state"] != "waiting"; }, 900);
  CHECK(t["waits"][0]["state"] == "timed_out");
  CHECK(t["waits"][0]["resolved_us"].get<std::int64_t>() - armed == 15000000);
  bool said_yes = false, left = false;
  for (;;) {
    auto f = src->next(std::chrono::milliseconds(100));
    if (!f.ok()) break;
    const json u = simtest::truth_of(**f);
    said_yes |= u["people"][0].contains("speech") && !u["people"][0]["speech"].is_null();
    left |= !u["people"][0]["present"].get<bool>();
  }
  CHECK_FALSE(said_yes);
  CHECK(left);  // the leave at t = 34 s still happens
}

TEST_CASE("A person who leaves is no longer visible", "[sim][script]") {
  auto src = bundled("presence", simtest::fast_options());
  bool seen = false, turned_away = false;
  json last;
  for (;;) {
    auto f = src->next(std::chrono::milliseconds(100));
    if (!f.ok()) break;
    last = simtest::truth_of(**f);
    const json& p = last["people"][0];
    seen |= p["visible"].get<bool>() && !p["face_box"].is_null();
    turned_away |= p["visible"].get<bool>() && p["face_box"].is_null() &&
                   std::abs(p["head"]["yaw_rel_deg"].get<double>()) > 80;
  }
  CHECK(seen);
  CHECK(turned_away);
  const json& p = last["people"][0];
  CHECK_FALSE(p["present"].get<bool>());
  CHECK_FALSE(p["visible"].get<bool>());
  CHECK(p["pixels"] == 0);
}

TEST_CASE("Gestures move the hand the way the recognisers expect", "[sim][script]") {
  auto src = bundled("gestures", simtest::fast_options());
  struct Track {
    std::vector<Vec3> hand;  // body-local: forward, left, up
    std::vector<std::string> postures;
  };
  std::map<std::string, Track> tracks;
  for (;;) {
    auto f = src->next(std::chrono::milliseconds(100));
    if (!f.ok()) break;
    const json t = simtest::truth_of(**f);
    const json& p = t["people"][0];
    for (const json& a : p["actions"]) {
      if (!a.contains("id")) continue;
      const std::string side = a["id"] == "wave_left" ? "left" : "right";
      const Vec3 h = vec(p["hands"][side]["position"]);
      const Vec3 root{p["position"][0].get<double>(), p["position"][1].get<double>(), 0};
      const double yaw = p["facing_deg"].get<double>() * 3.14159265358979 / 180;
      const Vec3 F{std::cos(yaw), std::sin(yaw), 0}, L{-std::sin(yaw), std::cos(yaw), 0};
      if (a.value("phase", "") == "move" || a.value("phase", "") == "hold") {
        tracks[a["id"]].hand.push_back({dot(h - root, F), dot(h - root, L), h.z});
        tracks[a["id"]].postures.push_back(p["hands"][side]["posture"]);
      }
    }
  }
  auto extent = [](const std::vector<Vec3>& v, int axis) {
    double lo = 1e9, hi = -1e9;
    for (const Vec3& p : v) {
      const double c = axis == 0 ? p.x : axis == 1 ? p.y : p.z;
      lo = std::min(lo, c), hi = std::max(hi, c);
    }
    return hi - lo;
  };
  auto reversals = [](const std::vector<Vec3>& v, int axis) {
    int n = 0;
    double last = 0;
    for (std::size_t i = 1; i < v.size(); ++i) {
      const double d = axis == 0   ? v[i].x - v[i - 1].x
                       : axis == 1 ? v[i].y - v[i - 1].y
                                   : v[i].z - v[i - 1].z;
      if (std::abs(d) < 1e-4) continue;
      if (last != 0 && (d > 0) != (last > 0)) ++n;
      last = d;
    }
    return n;
  };
  // Wave: side to side above the shoulder, three cycles (five reversals at least).
  REQUIRE(tracks.count("wave"));
  CHECK(reversals(tracks["wave"].hand, 1) >= 5);
  CHECK(extent(tracks["wave"].hand, 1) > 0.1);
  for (const Vec3& h : tracks["wave"].hand) CHECK(h.z > 1.4);
  CHECK(reversals(tracks["wave_left"].hand, 1) >= 5);
  // Triangle: spans both directions of the frontal plane.
  CHECK(extent(tracks["triangle"].hand, 1) > 0.15);
  CHECK(extent(tracks["triangle"].hand, 2) > 0.12);
  CHECK(tracks["triangle"].postures.front() == "pointing");
  // Come here: towards the body and away, twice.
  CHECK(extent(tracks["beckon"].hand, 0) > 0.1);
  CHECK(reversals(tracks["beckon"].hand, 0) >= 2);
  // Pick up rises, put down falls.
  const auto& up = tracks["pick_up"].hand;
  const auto& down = tracks["put_down"].hand;
  CHECK(up.back().z - up.front().z > 0.2);
  CHECK(down.front().z - down.back().z > 0.2);
  // Held postures.
  for (const auto& [id, name] : std::vector<std::pair<std::string, std::string>>{
           {"palm", "stop"}, {"fist", "fist"}, {"finger", "one"}, {"v", "victory"}}) {
    REQUIRE_FALSE(tracks[id].postures.empty());
    for (const auto& p : tracks[id].postures) CHECK(p == name);
  }
}

TEST_CASE("Gesture size and speed vary with the seed within the stated range", "[sim][script]") {
  auto wave_length = [](std::uint64_t seed, double var) {
    auto s = load_scenario("gestures");
    REQUIRE(s.ok());
    s->people[0].imperfection.gesture_speed_var = var;
    ScriptPlayer player(*s, seed);
    player.step(0);
    player.step(1.0);
    REQUIRE(player.end_of(0));
    return *player.end_of(0) - *player.start_of(0);
  };
  // Nominal: lift 0.6 + pause 0.3, 3 cycles of 0.8 s, pause 0.3 + lower 0.6.
  CHECK(wave_length(1, 0.0) == Approx(4.2));
  CHECK(wave_length(2, 0.0) == Approx(4.2));
  std::vector<double> lengths;
  for (std::uint64_t seed = 1; seed <= 12; ++seed) lengths.push_back(wave_length(seed, 0.4));
  const auto [lo, hi] = std::minmax_element(lengths.begin(), lengths.end());
  CHECK(*hi - *lo > 0.3);
  CHECK(*lo >= 1.8 + 2.4 / 1.4 - 1e-9);
  CHECK(*hi <= 1.8 + 2.4 / 0.6 + 1e-9);
}

TEST_CASE("Pointing truth: the target, the ray, the hand behind the fingertip",
          "[sim][script][pointing]") {
  auto check_run = [](double sigma, std::vector<double>& errors) {
    auto s = load_scenario("pointing");
    REQUIRE(s.ok());
    s->people[0].imperfection.aim_sigma_deg = sigma;
    s->people[0].imperfection.sway_m = 0;
    SimSource src(std::move(s).value(), simtest::fast_options(3), "sim:pointing");
    std::set<std::string> targets;
    for (;;) {
      auto f = src.next(std::chrono::milliseconds(100));
      if (!f.ok()) break;
      const json t = simtest::truth_of(**f);
      const json& pt = t["people"][0]["pointing"];
      if (pt.is_null() || pt["phase"] != "hold") continue;
      const std::string side = pt["hand"];
      const json& hand = t["people"][0]["hands"][side];
      CHECK(hand["posture"] == "pointing");
      CHECK(norm(vec(hand["fingertip"]) - vec(hand["position"])) == Approx(0.08).margin(0.002));
      const Vec3 o = vec(pt["ray"]["origin"]), d = vec(pt["ray"]["direction"]);
      const Vec3 target = vec(pt["target_point"]);
      errors.push_back(angle_between_deg(d, target - o));
      CHECK(pt["aim_error_deg"].get<double>() == Approx(errors.back()).margin(0.3));
      if (pt["method"] == "eye_hand") {
        CHECK(norm(o - vec(t["people"][0]["joints"]["eyes"])) < 1e-3);
        const double dev = pt["forearm_vs_eye_line_deg"];
        CHECK(dev > 3);
        CHECK(dev < 30);
      } else {
        CHECK(norm(o - vec(t["people"][0]["joints"]["elbow_" + side.substr(0, 1)])) < 1e-3);
      }
      targets.insert(pt["target"].is_string() ? pt["target"].get<std::string>() : "floor");
    }
    CHECK(targets == std::set<std::string>{"cup1", "cup2", "bottle1", "book1", "floor"});
  };
  std::vector<double> exact, scattered;
  check_run(0.0, exact);
  for (double e : exact) CHECK(e < 1.5);
  check_run(3.0, scattered);
  double mean = 0;
  for (double e : scattered) mean += e;
  mean /= scattered.size();
  CHECK(mean > 1.0);
  CHECK(mean < 9.0);
}
