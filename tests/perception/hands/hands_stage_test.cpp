// The hands stage inside perception's per-frame path, on simulated sequences: the real face
// tracker and presence find the person, the stage tracks both hands and recognises postures and
// motion gestures, and the events it emits are checked against the simulator's truth.
#include "perception/hands/hands_stage.h"

#include <catch2/catch.hpp>
#include <fstream>
#include <functional>
#include <map>
#include <set>

#include "perception/hands/teaching.h"
#include "perception/source_kinds.h"
#include "perception/vision/face_tracker.h"
#include "storage/events/catalogue.h"
#include "storage/events/hands_events.h"
#include "tests/test_util.h"

using namespace hri;

namespace {

struct Run {
  std::vector<Event> events;
  std::vector<nlohmann::json> truth;  // per frame
  int frames = 0;
  std::set<int> face_tracks;  // the face tracker's track numbers
  double widest_face = 0;     // largest face box width / the truth's, of the first person
};

// `after_frame`, when given, runs after the stage has seen each frame (with the frame's time).
Run run_scenario(const std::string& scenario, std::uint64_t seed, HandsStage& stage,
                 int max_frames = 1 << 30,
                 const std::function<void(std::int64_t)>& after_frame = {}) {
  SourceOptions so;
  so.realtime = false;
  so.fast_speech = true;
  so.seed = seed;
  auto src = open_sim_source(scenario, so);
  REQUIRE(src.ok());
  auto faces = FaceTracker::create();
  REQUIRE(faces.ok());
  PresenceOptions po;
  po.id_seed = seed;
  PresenceTracker presence(po);
  Run run;
  while (run.frames < max_frames) {
    auto f = (*src)->next(std::chrono::milliseconds(1000));
    if (!f.ok()) break;
    auto obs = (*faces)->process(**f);
    REQUIRE(obs.ok());
    (void)presence.update(**f, *obs);
    for (Event& e : stage.process(*f, presence.people())) run.events.push_back(std::move(e));
    if (after_frame) after_frame((*f)->time_us);
    run.truth.push_back(nlohmann::json::parse((*f)->truth_json));
    const auto& people = run.truth.back()["people"];
    for (const FaceObservation& o : *obs) {
      run.face_tracks.insert(o.track);
      if (!people.empty() && people[0].contains("face_box") && people[0]["face_box"].size() == 4)
        run.widest_face =
            std::max(run.widest_face, o.box.w / people[0]["face_box"][2].get<double>());
    }
    ++run.frames;
  }
  for (Event& e : stage.flush(run.truth.empty() ? 0 : run.truth.back()["time_us"].get<Micros>()))
    run.events.push_back(std::move(e));
  return run;
}

std::vector<const Event*> of_type(const Run& r, const char* type) {
  std::vector<const Event*> out;
  for (const Event& e : r.events)
    if (e.type == type) out.push_back(&e);
  return out;
}

// Anna (demo 6's height, skin, hair, long sleeves; the default shirt) 2.3 m before the camera,
// facing it, doing `script`.
nlohmann::json anna_scene(const std::string& name, double seconds, const nlohmann::json& script) {
  return {{"format", "hri-scenario/1"},
          {"name", name},
          {"duration_s", seconds},
          {"people",
           {{{"id", "anna"},
             {"height_m", 1.64},
             {"sleeves", "long"},
             {"skin", "light_medium"},
             {"hair", "brown"},
             {"start", {{"x", 2.3}, {"y", -0.3}, {"facing_deg", 180}}}}}},
          {"script", script}};
}

// A fist held with the right hand for `seconds`, from scene time `t` (t < 0: after the script's
// previous entry).
nlohmann::json fist_at(double t, double seconds) {
  nlohmann::json hold = {
      {"action", "hold_posture"}, {"posture", "fist"}, {"hand", "right"}, {"duration_s", seconds}};
  if (t >= 0) hold["t"] = t;
  return hold;
}

// Anna as above, dressed as in demo 6 (red shirt, black trousers), walks in from the room's far
// corner to 2.3 m before the camera, facing it, stands `stand_s`, then holds a fist for
// `hold_s`. `room`: the scene's room (null: the default one); `speed_mps` 0: the walk's default.
nlohmann::json walk_in_fist(const std::string& name, double seconds, double stand_s, double hold_s,
                            const nlohmann::json& room = nullptr, double speed_mps = 0) {
  nlohmann::json walk = {
      {"t", 0.5}, {"action", "walk_to"}, {"x", 2.3}, {"y", -0.3}, {"face", "camera"}};
  if (speed_mps > 0) walk["speed_mps"] = speed_mps;
  nlohmann::json scene =
      anna_scene(name, seconds,
                 nlohmann::json::array(
                     {walk, {{"action", "stand"}, {"duration_s", stand_s}}, fist_at(-1, hold_s)}));
  nlohmann::json& anna = scene["people"][0];
  anna["shirt"] = "red";
  anna["trousers"] = "black";
  anna["start"] = {{"x", 3.4}, {"y", -2.3}, {"facing_deg", 120}};
  if (!room.is_null()) scene["room"] = room;
  return scene;
}

struct Taught {
  PostureTemplate stop;   // Anna's own "stop", from a live capture of her fist
  std::string person_id;  // the person presence made of her (the same for the same seed)
  std::size_t shots = 0;
};

// A live capture of `capture_s` from the raise, over the scene, made into her own "stop" the
// way the API's teacher does (every shot, the medoid).
Taught taught_stop(const std::string& path, std::uint64_t seed, double capture_s) {
  const TeachingOptions teach;
  auto stage = HandsStage::create({});
  REQUIRE(stage.ok());
  auto shots =
      (*stage)->capture(capture_s, teach.max_frames, teach.live_raise_wait_s, teach.live_settle_s);
  Run warm = run_scenario(path, seed, **stage);
  REQUIRE(shots.wait_for(std::chrono::seconds(0)) == std::future_status::ready);
  auto capture = shots.get();
  REQUIRE(capture.ok());
  std::vector<FramePtr> frames;
  std::vector<std::optional<HandObservation>> hands;
  for (const auto& sh : capture->shots) {
    frames.push_back(sh.frame);
    hands.emplace_back(HandObservation{sh.hand.u_px, sh.hand.v_px, sh.hand.depth_m});
  }
  auto own = posture_template_from_frames(frames, hands, "stop", "", "anna");
  REQUIRE(own.ok());
  REQUIRE_FALSE(of_type(warm, kHandTracked).empty());
  return {*own, of_type(warm, kHandTracked).front()->payload["person_id"], capture->shots.size()};
}

// One person 1.8 m before the camera, facing it, holding `posture` with the right hand from the
// start until half a second before the scene's end.
nlohmann::json hold_scenario(const std::string& posture, double seconds) {
  return {{"format", "hri-scenario/1"},
          {"name", "hold"},
          {"duration_s", seconds},
          {"people", {{{"id", "ann"}, {"start", {{"x", 1.8}, {"y", 0.0}, {"facing_deg", 180}}}}}},
          {"script",
           {{{"t", 0.0},
             {"id", "palm"},
             {"action", "hold_posture"},
             {"posture", posture},
             {"duration_s", seconds - 0.5}}}}};
}

}  // namespace

TEST_CASE("HandsStageEmitsValidEventsAtTheHandRateOnTheGesturesScenario", "[hands][stage]") {
  auto stage = HandsStage::create({});
  REQUIRE(stage.ok());
  Run run = run_scenario("gestures", 2, **stage);
  REQUIRE(run.frames > 1000);
  const Catalogue& cat = Catalogue::builtin();
  for (const Event& e : run.events) {
    Event copy = e;
    copy.source = "perception";
    copy.session = "s";
    INFO(e.type << " " << e.payload.dump());
    REQUIRE(cat.validate(copy).ok());
  }
  const auto tracked = of_type(run, kHandTracked);
  // 15 Hz per hand over the ~40 s the person is in view.
  CHECK(tracked.size() >= static_cast<size_t>(2 * 15 * 0.8 * run.frames / 30.0));
  const auto motions = of_type(run, kGestureMotion);
  const auto postures = of_type(run, kGesturePosture);
  std::map<std::string, int> motion_names, posture_names;
  for (const Event* e : motions) ++motion_names[e->payload["name"].get<std::string>()];
  for (const Event* e : postures) ++posture_names[e->payload["name"].get<std::string>()];
  std::string ms, ps;
  for (auto& [k, v] : motion_names) ms += k + "=" + std::to_string(v) + " ";
  for (auto& [k, v] : posture_names) ps += k + "=" + std::to_string(v) + " ";
  WARN("gestures scenario, seed 2: motion " << ms << "| postures " << ps);
  CHECK(motions.size() >= 3);
  CHECK(postures.size() >= 2);
}

TEST_CASE("APersonsOwnPostureTemplateOverridesTheGenericOneForThem", "[hands][stage]") {
  // One pass to find the person and take their held open hand as "ann"'s own "open_hand".
  const nlohmann::json scenario = hold_scenario("open_hand", 4.0);
  test::TempDir dir;
  const std::string path = dir.file("hold.json");
  std::ofstream(path) << scenario.dump();

  auto first = HandsStage::create({});
  REQUIRE(first.ok());
  auto shots = (*first)->capture(2.0);
  Run warm = run_scenario(path, 3, **first);
  REQUIRE(shots.wait_for(std::chrono::seconds(0)) == std::future_status::ready);
  auto capture = shots.get();
  REQUIRE(capture.ok());
  REQUIRE_FALSE(capture->shots.empty());
  const auto& shot = capture->shots[capture->shots.size() / 2];
  auto own = make_posture_template(*shot.frame, {shot.hand.u_px, shot.hand.v_px, shot.hand.depth_m},
                                   "open_hand", "", "ann");
  REQUIRE(own.ok());

  // Generic only: whatever matches, it is a generic template and no user is named.
  auto generic = run_scenario(path, 3, **first);
  for (const Event* e : of_type(generic, kGesturePosture)) {
    CHECK(e->payload["owner"] == "");
    CHECK_FALSE(e->user_id.has_value());
  }

  // With ann's template and the person identified as ann, hers replaces the generic one of the
  // same name: every open_hand reported is ann's.
  auto second = HandsStage::create({});
  REQUIRE(second.ok());
  std::vector<PostureTemplate> set = generic_posture_templates();
  set.push_back(*own);
  REQUIRE((*second)->set_postures(set).ok());
  PostureTemplate wrong_size = *own;
  wrong_size.edges.resize(10);
  set.push_back(wrong_size);
  CHECK((*second)->set_postures(set).code() == Status::Code::kInvalidArgument);
  // Presence ids are reproducible with the seed: the first run's person is the second's.
  REQUIRE_FALSE(of_type(warm, kHandTracked).empty());
  const std::string person = of_type(warm, kHandTracked).front()->payload["person_id"];
  (*second)->set_identity(person, "ann");
  Run mine = run_scenario(path, 3, **second);
  const auto postures = of_type(mine, kGesturePosture);
  REQUIRE_FALSE(postures.empty());
  for (const Event* e : postures) {
    CHECK(e->user_id == std::optional<std::string>("ann"));
    if (e->payload["name"] == "open_hand") {
      INFO(e->payload.dump());
      CHECK(e->payload["owner"] == "ann");
    }
  }
  // And on the frame it was taught from, hers is the match.
  PostureRecognizer direct;
  REQUIRE(direct.set_templates(set).code() == Status::Code::kInvalidArgument);
  set.pop_back();
  REQUIRE(direct.set_templates(set).ok());
  direct.set_person("ann");
  auto r = direct.recognize(*shot.frame, {shot.hand.u_px, shot.hand.v_px, shot.hand.depth_m});
  REQUIRE(r.ok());
  CHECK(r->name == "open_hand");
  CHECK(r->owner == "ann");
}

TEST_CASE("AFistTaughtLiveAsSomeonesStopIsTheirStop", "[hands][stage][teaching]") {
  // Demo 6's teaching, offline: asked for their posture, the person listens to the robot and
  // raises a fist 2.3 m away 4.5 s later; a live capture of 4 s from the raise makes their own
  // "stop" the way the API's teacher does (every shot, the medoid), and a second pass with them
  // identified should read their fist as their stop. (Captured from the request, the window held
  // only the person's torso: twelve torso outlines became their "stop", and their fist read as
  // the generic one.)
  test::TempDir dir;
  const std::string path = dir.file("fist.json");
  std::ofstream(path)
      << anna_scene("fist", 11.0, nlohmann::json::array({fist_at(4.5, 5.0)})).dump();
  const Taught taught = taught_stop(path, 5, 4.0);
  REQUIRE(taught.shots >= 5);
  auto second = HandsStage::create({});
  REQUIRE(second.ok());
  std::vector<PostureTemplate> set = generic_posture_templates();
  set.push_back(taught.stop);
  REQUIRE((*second)->set_postures(set).ok());
  (*second)->set_identity(taught.person_id, "anna");
  Run mine = run_scenario(path, 5, **second);
  std::map<std::string, int> names;
  std::string scores;
  for (const Event* e : of_type(mine, kGesturePosture)) {
    ++names[e->payload["name"].get<std::string>() + "/" + e->payload["owner"].get<std::string>()];
    scores += e->payload["scores"].dump().substr(0, 300) + "\n";
  }
  std::string seen;
  for (const auto& [k, v] : names) seen += k + "=" + std::to_string(v) + " ";
  INFO("shots " << taught.shots << "; postures: " << seen << "\n" << scores);
  CHECK(names["stop/anna"] > 0);
  CHECK(names["fist/"] == 0);
}

TEST_CASE("AFistStillHeldWhenItsTeachingEndsIsNoSign", "[hands][stage][teaching]") {
  // The live teaching's end: the person's own "stop" arrives while they still hold the fist they
  // showed. That fist is the demonstration, not a stop to the robot (served live, demo 6 said
  // "Stopping." right after the lesson); the same fist raised again is their stop.
  test::TempDir dir;
  const std::string path = dir.file("fist_twice.json");
  std::ofstream(path) << anna_scene("fist_twice", 12.0,
                                    nlohmann::json::array({fist_at(1.0, 5.0), fist_at(8.0, 3.5)}))
                             .dump();
  const Taught taught = taught_stop(path, 5, 3.0);
  // The lesson again, her template applied the moment the capture ends (as the teacher's
  // profile.postures event does), while her fist is still up for another ~2 s.
  auto second = HandsStage::create({});
  REQUIRE(second.ok());
  (*second)->set_identity(taught.person_id, "anna");
  const TeachingOptions teach;
  auto lesson =
      (*second)->capture(3.0, teach.max_frames, teach.live_raise_wait_s, teach.live_settle_s);
  std::int64_t taught_at = -1;
  Run run = run_scenario(path, 5, **second, 1 << 30, [&](std::int64_t t) {
    if (taught_at >= 0 || lesson.wait_for(std::chrono::seconds(0)) != std::future_status::ready)
      return;
    REQUIRE(lesson.get().ok());
    std::vector<PostureTemplate> set = generic_posture_templates();
    set.push_back(taught.stop);
    REQUIRE((*second)->set_postures(set).ok());
    taught_at = t;
  });
  REQUIRE(taught_at > 0);
  const std::int64_t t0 = run.truth.front()["time_us"].get<std::int64_t>();
  const double taught_s = (taught_at - t0) / 1e6;
  int during_first = 0, second_hold = 0;
  for (const Event* e : of_type(run, kGesturePosture)) {
    if (e->payload.value("owner", "") != "anna") continue;
    ((e->occurred_at - t0) / 1e6 < 7.5 ? during_first : second_hold) += 1;
  }
  INFO("taught at " << taught_s << " s; her stop in the first hold " << during_first
                    << ", in the second " << second_hold);
  CHECK(taught_s < 5.5);  // the fist was still up when the template came
  CHECK(during_first == 0);
  CHECK(second_hold > 0);
}

TEST_CASE("HandsStageRefusesBadOptionsByName", "[hands][stage]") {
  for (auto set :
       std::vector<void (*)(HandsOptions&)>{[](HandsOptions& o) { o.hand_rate_hz = 0; },
                                            [](HandsOptions& o) { o.posture_repeat_s = -1; },
                                            [](HandsOptions& o) { o.motion_threshold_scale = 0; },
                                            [](HandsOptions& o) { o.tracker.particles = 0; }}) {
    HandsOptions o;
    set(o);
    auto s = HandsStage::create(o);
    CHECK(s.status().code() == Status::Code::kInvalidArgument);
  }
}

TEST_CASE("EvenSampleKeepsABoundedEvenSpreadOfAStream", "[hands][stage]") {
  EvenSample<int> few(12);
  for (int i = 0; i < 5; ++i) few.offer(i);
  CHECK(few.take() == std::vector<int>{0, 1, 2, 3, 4});
  EvenSample<int> many(12);
  for (int i = 0; i < 10000; ++i) many.offer(i);
  CHECK(many.seen() == 10000);
  const std::vector<int> kept = many.take();
  REQUIRE(kept.size() == 12);
  CHECK(kept.front() < 1000);
  CHECK(kept.back() > 8000);
  for (size_t i = 1; i < kept.size(); ++i) {
    CHECK(kept[i] > kept[i - 1]);
    CHECK(kept[i] - kept[i - 1] <= 2 * 10000 / 12);
  }
}

TEST_CASE("APersonWhoWalkedInAndRaisesAFistHasItReadNotTheirForehead", "[hands][stage]") {
  // Demo 6's teaching offline: the person walks in, stands 7 s with their hands down, then holds
  // a fist. While the hands are down nothing is raised: no posture, and a live posture capture
  // waiting 3 s for a raised hand says so instead of cutting shapes from whatever the trackers
  // rest on. Before a filter on the head scattered (HandTrackerOptions::on_head_m), the right
  // hand's filter settled on the forehead during the walk, just above the face box, and stayed
  // there through the hold: the fist was never tracked and no posture was reported.
  const nlohmann::json scenario = walk_in_fist("walk_in_fist", 18.0, 7.0, 5.0);
  test::TempDir dir;
  const std::string path = dir.file("walk_in_fist.json");
  std::ofstream(path) << scenario.dump();
  auto stage = HandsStage::create({});
  REQUIRE(stage.ok());
  auto waiting = (*stage)->capture(2.0, 12, 3.0, 0.5);
  Run run = run_scenario(path, 7, **stage);
  REQUIRE(waiting.wait_for(std::chrono::seconds(0)) == std::future_status::ready);
  auto got = waiting.get();
  CHECK(got.status().code() == Status::Code::kInvalidArgument);
  CHECK_THAT(got.status().message(), Catch::Contains("no raised hand"));
  const Micros hold_from = run.truth.front()["time_us"].get<Micros>() + 10'000'000;  // walk + stand
  std::map<std::string, int> names;
  for (const Event* e : of_type(run, kGesturePosture)) {
    CHECK(e->occurred_at >= hold_from);
    ++names[e->payload["name"].get<std::string>()];
  }
  std::string seen;
  for (const auto& [k, v] : names) seen += k + "=" + std::to_string(v) + " ";
  INFO("postures: " << seen);
  CHECK(names["fist"] >= 3);  // held ~5 s, reported every posture_repeat_s
}

TEST_CASE("APalmHeldBeforeTheChinKeepsItsFilterAndTheFaceItsBox", "[hands][stage]") {
  // The live posture-teaching test's scene: an open palm held before the chin at 1.8 m. Without
  // FaceTrackerOptions::depth_band_m, CAMSHIFT's window spread over the palm beside the face (48 to
  // 104 px in four frames), the face track was lost and found again 64 times, and the hand
  // tracker's face region, which is that box, covered the palm: 4 of 135 right-hand reports were
  // on it (the CI failure of stop 20: the capture found no raised hand).
  const nlohmann::json scenario = hold_scenario("open_palm", 10.0);
  test::TempDir dir;
  const std::string path = dir.file("hold.json");
  std::ofstream(path) << scenario.dump();
  auto stage = HandsStage::create({});
  REQUIRE(stage.ok());
  Run run = run_scenario(path, 3, **stage);
  REQUIRE(run.frames >= 280);
  INFO("face tracks " << run.face_tracks.size() << ", widest face box " << run.widest_face
                      << " x the truth's");
  CHECK(run.face_tracks.size() == 1);
  CHECK(run.widest_face <= 1.6);
  // The right hand's reports, after the first second, within 10 cm of the held palm.
  std::map<int, const nlohmann::json*> truth_at;
  for (const auto& t : run.truth) truth_at[t["frame"].get<int>()] = &t;
  int right = 0, near = 0;
  for (const Event* e : of_type(run, kHandTracked)) {
    const auto& p = e->payload;
    if (p["hand"] != "right" || p["frame"].get<int>() < 30) continue;
    ++right;
    if (!p["tracked"].get<bool>()) continue;
    const auto& t = *truth_at.at(p["frame"].get<int>());
    const auto& h = t["people"][0]["hands"]["right"]["position"];
    const double d = std::hypot(p["position"]["x"].get<double>() - h[0].get<double>(),
                                p["position"]["y"].get<double>() - h[1].get<double>(),
                                p["position"]["z"].get<double>() - h[2].get<double>());
    near += d <= 0.10;
  }
  WARN(near << " of " << right << " right-hand reports within 10 cm of the palm; face tracks "
            << run.face_tracks.size() << ", widest box " << run.widest_face << " x the truth's");
  REQUIRE(right >= 100);
  CHECK(near >= 0.8 * right);
}

TEST_CASE("AFistRaisedAfterWalkingInIsFollowedNotTheOtherElbow", "[hands][stage]") {
  // Demo 6's Anna (long red sleeves, a wooden shelf behind her) walks up to the camera, stands,
  // then raises a fist. On arrival her right hand's filter could settle on her left sleeve at the
  // elbow, 0.27-0.29 m from her left hand and mostly under the confidence to be reported, and
  // stay there while the fist was held (same_arm_line_m: the elbow is on the left arm's line).
  const nlohmann::json shelf = {{"min", {-0.5, -2.5}},
                                {"max", {4.3, 2.5}},
                                {"height_m", 2.6},
                                {"furniture",
                                 {{{"id", "shelf1"},
                                   {"kind", "shelf"},
                                   {"position", {4.05, -1.2}},
                                   {"size", {0.4, 1.0, 1.6}},
                                   {"colour", "wood"}}}}};
  const nlohmann::json scenario = walk_in_fist("arrive_fist", 11.0, 2.5, 3.0, shelf, 0.8);
  test::TempDir dir;
  const std::string path = dir.file("arrive_fist.json");
  std::ofstream(path) << scenario.dump();
  int seeds_followed = 0;
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    HandsOptions o;
    o.seed = seed;
    auto stage = HandsStage::create(o);
    REQUIRE(stage.ok());
    Run run = run_scenario(path, seed, **stage);
    std::map<int, const nlohmann::json*> truth_at;
    for (const auto& t : run.truth) truth_at[t["frame"].get<int>()] = &t;
    int raised = 0, near = 0;
    for (const Event* e : of_type(run, kHandTracked)) {
      const auto& p = e->payload;
      if (p["hand"] != "right") continue;
      const auto& t = *truth_at.at(p["frame"].get<int>());
      if (t["people"].empty()) continue;
      const auto& h = t["people"][0]["hands"]["right"]["position"];
      if (h[2].get<double>() < 1.25) continue;  // the fist held before her chest
      ++raised;
      if (!p["tracked"].get<bool>()) continue;
      near += std::hypot(p["position"]["x"].get<double>() - h[0].get<double>(),
                         p["position"]["y"].get<double>() - h[1].get<double>(),
                         p["position"]["z"].get<double>() - h[2].get<double>()) <= 0.10;
    }
    WARN("seed " << seed << ": " << near << " of " << raised
                 << " right-hand reports of the raised fist within 10 cm");
    seeds_followed += raised > 0 && near >= 0.6 * raised;
  }
  CHECK(seeds_followed == 6);
}
