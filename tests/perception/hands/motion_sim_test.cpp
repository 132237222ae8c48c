// The generic motion gestures (perception/models/gestures.json) against the simulator's own
// performance of them: the bundled `gestures` scenario's hand positions (gesture frame) through
// both hands' recognisers, over several seeds (each seed draws new sizes and speeds).
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include "perception/hands/motion_eval.h"
#include "perception/source_kinds.h"

namespace hri {
namespace {

// Seeds 1-8 were looked at while shaping gestures.json, choosing T_thr and finding the slow-stroke
// case (drifting_pause_moves: seed 7's slow triangle) (the tuning split); the bound is asserted
// on seeds 9-32, which were not.
TEST_CASE("The generic definitions recognise the simulator's gestures (posed hands, seeds 9-32)") {
  SimMotionScore total;
  for (std::uint64_t seed = 9; seed <= 32; ++seed) {
    auto sim = simulated_hand_track("gestures", seed);
    REQUIRE(sim.ok());
    // wave, triangle, beckon, pick up, put down; the closing left wave starts about 40 s into the
    // 42 s scenario and is cut off, so it is not counted.
    REQUIRE(sim->second.size() == 6);
    total.add(score_motion_track(sim->first, sim->second, builtin_gesture_definitions()));
  }
  std::string per;
  for (const auto& [name, v] : total.per_gesture)
    per += " " + name + "=" + std::to_string(v.first) + "/" + std::to_string(v.second);
  std::string wrong;
  for (const auto& w : total.wrong) wrong += " [" + w + "]";
  WARN("sim motion (seeds 9-32): recognised " << total.recognised << "/" << total.gestures << " = "
                                              << total.rate() << ";" << per << "; false reports "
                                              << total.false_reports << wrong);
  CHECK(total.rate() >= 0.95);  // measured 0.992 (120/121; 0.942 before slow strokes)
  CHECK(total.false_reports <= 2);
}

TEST_CASE("The tuning seeds 1-8, printed beside the held-out figure") {
  SimMotionScore total;
  for (std::uint64_t seed = 1; seed <= 8; ++seed) {
    auto sim = simulated_hand_track("gestures", seed);
    REQUIRE(sim.ok());
    total.add(score_motion_track(sim->first, sim->second, builtin_gesture_definitions()));
  }
  std::string per;
  for (const auto& [name, v] : total.per_gesture)
    per += " " + name + "=" + std::to_string(v.first) + "/" + std::to_string(v.second);
  std::string wrong;
  for (const auto& w : total.wrong) wrong += " [" + w + "]";
  WARN("sim motion (tuning seeds 1-8): recognised "
       << total.recognised << "/" << total.gestures << " = " << total.rate() << ";" << per
       << "; false reports " << total.false_reports << wrong);
  CHECK(total.rate() >= 0.85);
}

TEST_CASE("The same through the rendered source's ground truth (truth_json, one seed)") {
  SourceOptions so;
  so.realtime = false;
  so.fast_speech = true;
  so.seed = 3;
  auto src = open_sim_source("gestures", so);
  REQUIRE(src.ok());
  HandTrack track;
  std::vector<TruthGesture> truth;
  std::map<std::string, std::pair<std::int64_t, std::int64_t>> spans;  // action id -> times
  std::map<std::string, std::pair<std::string, HandSide>> kinds;
  std::map<std::string, bool> ended;  // reached its lowering phase (not cut off by the end)
  const std::map<std::string, std::string> names = {{"wave", "wave_hand"},
                                                    {"draw_triangle", "draw_triangle"},
                                                    {"beckon", "come_here"},
                                                    {"pick_up", "pick_up"},
                                                    {"put_down", "put_down"}};
  for (;;) {
    auto f = (*src)->next(std::chrono::milliseconds(1000));
    if (!f.ok()) break;
    const auto j = nlohmann::json::parse((*f)->truth_json);
    const auto& person = j["people"][0];
    for (const char* side : {"left", "right"}) {
      const auto& pos = person["hands"][side]["position"];
      const Vec3 c = (*f)->camera.to_camera({pos[0], pos[1], pos[2]});
      (std::string(side) == "left" ? track.left : track.right)
          .push_back({(*f)->time_us, {c.x, -c.y, -c.z}});
    }
    for (const auto& a : person["actions"]) {
      const std::string type = a["type"];
      if (!names.count(type)) continue;
      const std::string id = a["id"];
      auto& s = spans[id];
      if (s.first == 0) s.first = (*f)->time_us;
      s.second = (*f)->time_us;
      kinds[id] = {names.at(type), id == "wave_left" ? HandSide::kLeft : HandSide::kRight};
      ended[id] = a["phase"] == "lower";
    }
  }
  for (const auto& [id, s] : spans)
    truth.push_back({kinds[id].first, kinds[id].second, s.first, s.second, ended[id]});
  REQUIRE(truth.size() == 6);
  const auto score = score_motion_track(track, truth, builtin_gesture_definitions());
  std::string wrong;
  for (const auto& w : score.wrong) wrong += " [" + w + "]";
  WARN("sim motion (rendered truth, seed 3): recognised "
       << score.recognised << "/" << score.gestures << "; false reports " << score.false_reports
       << wrong);
  CHECK(score.recognised >= 5);
  CHECK(score.false_reports <= 1);
}

}  // namespace
}  // namespace hri
