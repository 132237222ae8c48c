// The online emotion stage through the real `hri serve` (issue 10): a model trained here with
// `hri emotion train` on the shared Bandai Namco clips (never committed: CC BY-NC-ND), a clip
// converted at run time and posted as body.skeleton events, emotion.estimate events attributed to
// the identified user, the alert rule end to end and GET /api/v1/emotions.
#include <signal.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "perception/emotion/classifier.h"
#include "perception/emotion/dataset.h"
#include "tests/integration/hri_process.h"
#include "tests/integration/http_call.h"
#include "tests/support/api_client.h"
#include "tests/test_util.h"

using namespace hri;
using namespace hri::test;
using json = nlohmann::json;

namespace {

const std::string kBandai = HRI_SOURCE_DIR "/../shared/data/bandai-namco-motion-emotion";
constexpr std::int64_t kT0 = 1'700'000'000'000'000;

// Frame f of the clip as a body.skeleton event (kinect20 names, metres, +Y up).
json skeleton_event(const emotion::Clip& clip, std::size_t f, const std::string& person,
                    std::int64_t t0, const std::string& user = "") {
  json joints = json::array();
  const auto& names = emotion::kinect_joint_names();
  for (int j = 0; j < emotion::kJointCount; ++j) {
    const Point3& p = clip.frames[f].joints[j];
    joints.push_back({{"name", names[j]}, {"position", {{"x", p.x}, {"y", p.y}, {"z", p.z}}}});
  }
  json e = {{"type", "body.skeleton"},
            {"occurred_at", t0 + static_cast<std::int64_t>(f * clip.dt_s * 1e6)},
            {"session", "tracker-test"},
            {"source", "tracker"},
            {"payload", {{"person_id", person}, {"joint_set", "kinect20"}, {"joints", joints}}}};
  if (!user.empty()) e["user_id"] = user;
  return e;
}

void post_clip(const HriServer& s, const emotion::Clip& clip, const std::string& person,
               std::int64_t t0, const std::string& user = "") {
  json batch = json::array();
  for (std::size_t f = 0; f < clip.frames.size(); ++f) {
    batch.push_back(skeleton_event(clip, f, person, t0, user));
    if (batch.size() == 90 || f + 1 == clip.frames.size()) {
      call(s, "POST", "/api/v1/events", batch, 201);
      batch = json::array();
    }
  }
}

// The events of `type` once at least `n` are there (or what there is after 20 s).
json wait_events(const HriServer& s, const std::string& type, std::size_t n) {
  json events;
  for (int i = 0; i < 200; ++i) {
    events = call(s, "GET", "/api/v1/events?limit=1000&type=" + type, nullptr, 200)["events"];
    if (events.size() >= n) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return events;
}

}  // namespace

TEST_CASE("ServeEstimatesEmotionsFromPostedSkeletonsAndRaisesTheAlert", "[integration][emotion]") {
  if (!std::filesystem::exists(kBandai)) {
    WARN("skipped: " << kBandai << " is absent (../shared/data not installed)");
    return;
  }
  TempDir dir;
  const std::string model = dir.file("emotion.json");
  auto trained =
      run_hri({"emotion", "train", "--data", kBandai, "--out", model}, std::chrono::seconds(300));
  INFO(trained.out);
  REQUIRE(trained.exit_code == 0);

  // The longest negative clip that the model itself calls negative by the offline rule (this
  // test is about the online plumbing, not the accuracy: hri eval emotion measures that), and
  // a neutral one.
  auto set = emotion::load_clips(kBandai);
  REQUIRE(set.ok());
  auto m = emotion::Classifier::load(model);
  REQUIRE(m.ok());
  const auto& classes = emotion::emotion_classes();
  auto offline = [&](const emotion::Clip& c) {
    std::vector<std::string> contents;
    std::vector<int> d;
    for (const auto& s : emotion::clip_samples(c, 0, &contents)) d.push_back(m->predict(s.x));
    return classes[emotion::vote(d, static_cast<int>(classes.size()))];
  };
  const emotion::Clip* negative = nullptr;
  const emotion::Clip* neutral = nullptr;
  for (const auto& c : set->clips) {
    const std::string truth = classes[c.label];
    const std::string said = offline(c);
    if ((truth == "sad" || truth == "angry") && said == truth &&
        (!negative || c.frames.size() > negative->frames.size()))
      negative = &c;
    if (truth == "neutral" && said == truth && c.frames.size() * c.dt_s >= 4 && !neutral)
      neutral = &c;
  }
  REQUIRE(negative);
  REQUIRE(neutral);
  INFO("negative clip " << negative->stem << ", neutral clip " << neutral->stem);
  const double negative_s = negative->frames.size() * negative->dt_s;
  REQUIRE(negative_s > 6);

  {
    std::ofstream cfg(dir.file("cfg.json"));
    cfg << json{{"emotion_model", model}, {"emotion_alert_s", 3}}.dump();
  }
  HriServer s({"--db", dir.file("hri.db"), "--config", dir.file("cfg.json")});
  json health = call(s, "GET", "/api/v1/health", nullptr, 200);
  CHECK(health["emotion"]["state"] == "loaded");

  // p1 is ann by the identification; p2 arrives with the envelope's user.
  call(s, "POST", "/api/v1/events",
       json::array({{{"type", "user.identified"},
                     {"occurred_at", kT0 - 1000},
                     {"user_id", "ann"},
                     {"payload",
                      {{"person_id", "p1"},
                       {"user_id", "ann"},
                       {"status", "identified"},
                       {"method", "face"}}}}}),
       201);
  post_clip(s, *negative, "p1", kT0);
  post_clip(s, *neutral, "p2", kT0, "bob");

  // The follower has read every skeleton (and appended what they gave) ...
  const auto skeletons =
      static_cast<std::int64_t>(negative->frames.size() + neutral->frames.size());
  for (int i = 0; i < 200; ++i) {
    health = call(s, "GET", "/api/v1/health", nullptr, 200);
    if (health["emotion"]["skeletons"] == skeletons) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  health = call(s, "GET", "/api/v1/health", nullptr, 200);
  CHECK(health["emotion"]["skeletons"] == skeletons);
  CHECK(health["emotion"]["rejected"] == 0);
  const auto appended = health["emotion"]["estimates"].get<std::size_t>();
  json est = wait_events(s, "emotion.estimate", appended);
  json alerts = wait_events(s, "alert.raised", 1);
  CHECK(est.size() == appended);
  // ... at most one estimate per person per second of the skeletons' time, after the first
  // window.
  const auto max_p1 = static_cast<std::size_t>(negative_s) + 1;
  std::vector<json> p1, p2;
  for (const auto& e : est) {
    CHECK(e["source"] == "emotion");
    CHECK(e["session"] == "tracker-test");
    CHECK(e["caused_by"].size() == 1);
    (e["payload"]["person_id"] == "p1" ? p1 : p2).push_back(e);
  }
  REQUIRE(p1.size() >= 4);
  CHECK(p1.size() <= max_p1);
  REQUIRE_FALSE(p2.empty());
  int negative_votes = 0;
  for (const auto& e : p1) {
    CHECK(e["user_id"] == "ann");
    negative_votes += e["payload"]["label"] == "sad" || e["payload"]["label"] == "angry";
  }
  CHECK(negative_votes * 2 >= static_cast<int>(p1.size()));
  CHECK((p1.back()["payload"]["label"] == "sad" || p1.back()["payload"]["label"] == "angry"));
  for (const auto& e : p2) CHECK(e["user_id"] == "bob");

  // The negative state persisted past emotion_alert_s: one alert, ann's.
  REQUIRE(alerts.size() == 1);
  CHECK(alerts[0]["user_id"] == "ann");
  CHECK(alerts[0]["payload"]["person_id"] == "p1");
  CHECK(alerts[0]["payload"]["threshold_s"] == 3.0);
  CHECK(alerts[0]["payload"]["duration_s"].get<double>() >= 3.0);

  // The API: ann's history and alert; bob's without one; a bad parameter names itself.
  json ann = call(s, "GET", "/api/v1/emotions?user=ann", nullptr, 200);
  REQUIRE(ann["people"].size() == 1);
  CHECK(ann["people"][0]["person_id"] == "p1");
  CHECK(ann["people"][0]["history"].size() == p1.size());
  CHECK(ann["people"][0]["alerts"] == 1);
  REQUIRE(ann["alerts"].size() == 1);
  CHECK(ann["alerts"][0]["seq"] == alerts[0]["seq"]);
  json bob = call(s, "GET", "/api/v1/emotions?person=p2", nullptr, 200);
  REQUIRE(bob["people"].size() == 1);
  CHECK(bob["people"][0]["user_id"] == "bob");
  CHECK(bob["alerts"].empty());
  const std::int64_t late = kT0 + 3'000'000;
  json later =
      call(s, "GET", "/api/v1/emotions?user=ann&from=" + std::to_string(late), nullptr, 200);
  for (const auto& h : later["people"][0]["history"]) CHECK(h["at"].get<std::int64_t>() >= late);
  CHECK(later["people"][0]["history"].size() < p1.size());
  CHECK(call(s, "GET", "/api/v1/emotions", nullptr, 200)["people"].size() == 2);
  json bad = call(s, "GET", "/api/v1/emotions?when=now", nullptr, 400);
  CHECK(bad["error"]["field"] == "/query/when");
  call(s, "POST", "/api/v1/emotions", json::object(), 405);

  // A skeleton that does not map is counted, named and skipped.
  json bad_skeleton = skeleton_event(*neutral, 0, "p3", kT0 + 60'000'000);
  bad_skeleton["payload"]["joints"].erase(3);  // Head
  call(s, "POST", "/api/v1/events", json::array({bad_skeleton}), 201);
  for (int i = 0; i < 50 && health["emotion"]["rejected"] == 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    health = call(s, "GET", "/api/v1/health", nullptr, 200);
  }
  CHECK(health["emotion"]["rejected"] == 1);
  CHECK(health["emotion"]["last_error"].get<std::string>().find("Head") != std::string::npos);
  CHECK(s.stop_with(SIGTERM) == 0);
}

TEST_CASE("ServeWithoutAnEmotionModelSaysSoAndEstimatesNothing", "[integration][emotion]") {
  TempDir dir;
  HriServer s({"--db", dir.file("hri.db")});
  json health = call(s, "GET", "/api/v1/health", nullptr, 200);
  CHECK(health["emotion"]["state"] == "no model");
  json ev = {
      {"type", "body.skeleton"},
      {"occurred_at", kT0},
      {"payload",
       {{"person_id", "p1"},
        {"joints",
         json::array({{{"name", "Head"}, {"position", {{"x", 0}, {"y", 1.7}, {"z", 2}}}}})}}}};
  call(s, "POST", "/api/v1/events", json::array({ev}), 201);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  CHECK(call(s, "GET", "/api/v1/events?type=emotion.estimate", nullptr, 200)["events"].empty());
  CHECK(call(s, "GET", "/api/v1/emotions", nullptr, 200)["people"].empty());
}
