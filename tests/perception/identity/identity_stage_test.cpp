// Live identification through the whole perception pipeline on simulated scenes: enrolment by
// the stage's capture (learning mode), identification when a person appears and again when they
// come back, the height cue telling two people with alike faces apart, strangers unknown, and
// events attributed to the identified person.
#include "perception/identity/identity_stage.h"

#include <catch2/catch.hpp>
#include <condition_variable>
#include <mutex>

#include "perception/pipeline.h"
#include "storage/events/people_events.h"
#include "tests/perception/sim/sim_test_util.h"

using namespace hri;
using namespace hri::simtest;
using json = nlohmann::json;
using namespace std::chrono_literals;

namespace {

class Sink : public EventSink {
 public:
  Status emit(std::vector<Event> batch) override {
    std::lock_guard lock(mu_);
    for (auto& e : batch) events_.push_back(std::move(e));
    return Status::Ok();
  }
  std::vector<Event> of_type(const std::string& type) {
    std::lock_guard lock(mu_);
    std::vector<Event> out;
    for (const auto& e : events_)
      if (e.type == type) out.push_back(e);
    return out;
  }
  std::vector<Event> all() {
    std::lock_guard lock(mu_);
    return events_;
  }

 private:
  std::mutex mu_;
  std::vector<Event> events_;
};

// One person standing 2.3 m from the camera, facing it, for `duration_s`; `leave_at` > 0: they
// walk out of view then and come back `back_after` seconds later.
json scene(const std::string& id, double height, const std::string& skin, double duration_s,
           double leave_at = 0, double back_after = 0) {
  json s = base_scenario(duration_s);
  json p = standing_person(2.3, skin);
  p["id"] = id;
  p["height_m"] = height;
  s["people"] = json::array({p});
  s["script"] = json::array();
  if (leave_at > 0) {
    s["script"].push_back({{"person", id},
                           {"t", leave_at},
                           {"action", "walk_to"},
                           {"x", 2.3},
                           {"y", 4.0},
                           {"face", "keep"}});
    s["script"].push_back({{"person", id},
                           {"t", leave_at + back_after},
                           {"action", "walk_to"},
                           {"x", 2.3},
                           {"y", 0.0},
                           {"face", "camera"}});
  }
  return s;
}

struct Run {
  std::vector<Event> events;
  std::vector<StorableFace> captured;
};

// Plays the scene through perception with identification on and `gallery`; with `capture` > 0
// the stage's learning mode takes that many crops of the person first.
Run play(const json& scenario, std::vector<GalleryEntry> gallery, int capture = 0,
         std::uint64_t seed = 1) {
  Sink sink;
  PerceptionOptions o;
  o.identity.enabled = true;
  o.hands.enabled = false;
  o.attention.enabled = false;
  o.presence.id_seed = seed;
  auto p = Perception::create(source_from(scenario, fast_options(seed)), sink, o);
  REQUIRE(p.ok());
  IdentityStage* id = (*p)->identity();
  REQUIRE(id);
  id->set_gallery(std::move(gallery));
  std::future<Result<std::vector<StorableFace>>> fut;
  if (capture > 0) fut = id->capture("", capture, 2.5);
  (*p)->start();
  for (int i = 0; i < 600 && !(*p)->finished(); ++i) std::this_thread::sleep_for(50ms);
  (*p)->stop();
  Run r;
  r.events = sink.all();
  if (capture > 0) {
    REQUIRE(fut.wait_for(1s) == std::future_status::ready);
    auto got = fut.get();
    int tracked = 0;
    for (const auto& e : r.events) tracked += e.type == "face.tracked";
    INFO(got.status().to_string() << "; face.tracked events: " << tracked);
    REQUIRE(got.ok());
    r.captured = std::move(*got);
  }
  return r;
}

std::vector<FaceTemplate> templates_of(const std::vector<StorableFace>& faces) {
  std::vector<FaceTemplate> out;
  for (const auto& f : faces) {
    auto t = decode_template(f.template_text);
    REQUIRE(t.ok());
    out.push_back(std::move(*t));
  }
  return out;
}

std::vector<UserIdentified> identified(const std::vector<Event>& events) {
  std::vector<UserIdentified> out;
  for (const auto& e : events)
    if (e.type == kUserIdentified) out.push_back(e.payload.get<UserIdentified>());
  return out;
}

}  // namespace

TEST_CASE("IdentityStageLearnsAFaceAndIdentifiesThePersonWhenTheyAppear", "[identity][sim]") {
  // Enrol by learning mode (nobody is enrolled yet: the person is unknown).
  Run learn = play(scene("anna", 1.60, "medium", 3), {}, 3);
  REQUIRE(learn.captured.size() == 3);
  CHECK(learn.captured[0].png.size() > 100);  // the aligned crop, for consent that keeps images
  auto first = identified(learn.events);
  REQUIRE(first.size() == 1);
  CHECK(first[0].status == "unknown");

  // Next time she is recognised, and what perception says about her carries her user id.
  Run again = play(scene("anna", 1.60, "medium", 3),
                   {{"u-anna", 1.60, templates_of(learn.captured)}}, 0, 2);
  auto ids = identified(again.events);
  REQUIRE(ids.size() == 1);
  CHECK(ids[0].status == "identified");
  CHECK(ids[0].user_id == "u-anna");
  CHECK(ids[0].person_id != "");
  CHECK(ids[0].faces >= 1);
  int attributed = 0;
  for (const auto& e : again.events)
    if (e.type == "face.tracked" && e.user_id == std::optional<std::string>("u-anna")) ++attributed;
  CHECK(attributed > 0);
}

TEST_CASE("IdentityStageReidentifiesAPersonWhoLeftAndCameBack", "[identity][sim]") {
  Run learn = play(scene("anna", 1.60, "medium", 3), {}, 3);
  Run r = play(scene("anna", 1.60, "medium", 12, 2.5, 4.0),
               {{"u-anna", 1.60, templates_of(learn.captured)}}, 0, 3);
  auto ids = identified(r.events);
  INFO(ids.size() << " decisions");
  REQUIRE(ids.size() >= 2);
  for (const auto& d : ids) CHECK(d.user_id == "u-anna");
  CHECK(r.events.size() > 0);
}

TEST_CASE("TheHeightCueTellsTwoPeopleWithAlikeFacesApart", "[identity][sim]") {
  // Same skin and hair: the simulator renders the same face; only their heights differ. Their
  // enrolment crops are pooled so that the faces are as alike as twins' (identical galleries):
  // only the measured height can tell them apart.
  Run a = play(scene("anna", 1.60, "medium", 3), {}, 3);
  Run b = play(scene("beth", 1.85, "medium", 3), {}, 3);
  std::vector<FaceTemplate> faces = templates_of(a.captured);
  for (auto& t : templates_of(b.captured)) faces.push_back(std::move(t));
  std::vector<GalleryEntry> gallery = {{"u-anna", 1.60, faces}, {"u-beth", 1.85, faces}};
  SECTION("different heights: the height decides") {
    auto ids = identified(play(scene("beth", 1.85, "medium", 3), gallery, 0, 4).events);
    REQUIRE(ids.size() == 1);
    CHECK(ids[0].user_id == "u-beth");
    CHECK(ids[0].method == "face+height");
    ids = identified(play(scene("anna", 1.60, "medium", 3), gallery, 0, 5).events);
    REQUIRE(ids.size() == 1);
    CHECK(ids[0].user_id == "u-anna");
    CHECK(ids[0].method == "face+height");
  }
  SECTION("the same height: ambiguous, with both as candidates (the dialogue asks)") {
    gallery[1].height_m = 1.60;
    auto ids = identified(play(scene("anna", 1.60, "medium", 3), gallery, 0, 6).events);
    REQUIRE(ids.size() == 1);
    CHECK(ids[0].status == "ambiguous");
    CHECK(ids[0].user_id.empty());
    REQUIRE(ids[0].candidates.size() == 2);
  }
}
