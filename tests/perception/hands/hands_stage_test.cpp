// The hands stage inside perception's per-frame path, on simulated sequences: the real face
// tracker and presence find the person, the stage tracks both hands and recognises postures and
// motion gestures, and the events it emits are checked against the simulator's truth.
#include "perception/hands/hands_stage.h"

#include <catch2/catch.hpp>
#include <fstream>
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

Run run_scenario(const std::string& scenario, std::uint64_t seed, HandsStage& stage,
                 int max_frames = 1 << 30) {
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
  const nlohmann::json scenario = {{"format", "hri-scenario/1"},
                                   {"name", "fist"},
                                   {"duration_s", 11.0},
                                   {"people",
                                    {{{"id", "anna"},
                                      {"height_m", 1.64},
                                      {"sleeves", "long"},
                                      {"skin", "light_medium"},
                                      {"hair", "brown"},
                                      {"start", {{"x", 2.3}, {"y", -0.3}, {"facing_deg", 180}}}}}},
                                   {"script",
                                    {{{"t", 4.5},
                                      {"action", "hold_posture"},
                                      {"posture", "fist"},
                                      {"hand", "right"},
                                      {"duration_s", 5.0}}}}};
  test::TempDir dir;
  const std::string path = dir.file("fist.json");
  std::ofstream(path) << scenario.dump();
  auto first = HandsStage::create({});
  REQUIRE(first.ok());
  const TeachingOptions teach;
  auto shots =
      (*first)->capture(4.0, teach.max_frames, teach.live_raise_wait_s, teach.live_settle_s);
  Run warm = run_scenario(path, 5, **first);
  REQUIRE(shots.wait_for(std::chrono::seconds(0)) == std::future_status::ready);
  auto capture = shots.get();
  REQUIRE(capture.ok());
  REQUIRE(capture->shots.size() >= 5);
  std::vector<FramePtr> frames;
  std::vector<std::optional<HandObservation>> hands;
  for (const auto& sh : capture->shots) {
    frames.push_back(sh.frame);
    hands.emplace_back(HandObservation{sh.hand.u_px, sh.hand.v_px, sh.hand.depth_m});
  }
  auto own = posture_template_from_frames(frames, hands, "stop", "", "anna");
  REQUIRE(own.ok());
  auto second = HandsStage::create({});
  REQUIRE(second.ok());
  std::vector<PostureTemplate> set = generic_posture_templates();
  set.push_back(*own);
  REQUIRE((*second)->set_postures(set).ok());
  REQUIRE_FALSE(of_type(warm, kHandTracked).empty());
  (*second)->set_identity(of_type(warm, kHandTracked).front()->payload["person_id"], "anna");
  Run mine = run_scenario(path, 5, **second);
  std::map<std::string, int> names;
  std::string scores;
  for (const Event* e : of_type(mine, kGesturePosture)) {
    ++names[e->payload["name"].get<std::string>() + "/" + e->payload["owner"].get<std::string>()];
    scores += e->payload["scores"].dump().substr(0, 300) + "\n";
  }
  std::string seen;
  for (const auto& [k, v] : names) seen += k + "=" + std::to_string(v) + " ";
  INFO("shots " << capture->shots.size() << "; postures: " << seen << "\n" << scores);
  CHECK(names["stop/anna"] > 0);
  CHECK(names["fist/"] == 0);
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
  const nlohmann::json scenario = {
      {"format", "hri-scenario/1"},
      {"name", "walk_in_fist"},
      {"duration_s", 18.0},
      {"people",
       {{{"id", "anna"},
         {"height_m", 1.64},
         {"shirt", "red"},
         {"trousers", "black"},
         {"sleeves", "long"},
         {"skin", "light_medium"},
         {"hair", "brown"},
         {"start", {{"x", 3.4}, {"y", -2.3}, {"facing_deg", 120}}}}}},
      {"script",
       {{{"t", 0.5}, {"action", "walk_to"}, {"x", 2.3}, {"y", -0.3}, {"face", "camera"}},
        {{"action", "stand"}, {"duration_s", 7.0}},
        {{"action", "hold_posture"},
         {"posture", "fist"},
         {"hand", "right"},
         {"duration_s", 5.0}}}}};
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
