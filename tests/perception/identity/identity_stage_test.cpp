// Live identification through the whole perception pipeline on simulated scenes: enrolment by
// the stage's capture (learning mode), identification when a person appears and again when they
// come back, the height cue telling two people with alike faces apart, and
// events attributed to the identified person.
#include <catch2/catch.hpp>
#include <condition_variable>
#include <mutex>

#include "perception/identity/identity_sim.h"
#include "perception/pipeline.h"
#include "storage/events/people_events.h"

using namespace hri;
using json = nlohmann::json;
using namespace std::chrono_literals;

namespace {

struct Run {
  std::vector<Event> events;
  std::vector<StorableFace> captured;
};

Run play(const std::string& id, double height, double duration_s, std::vector<GalleryEntry> gallery,
         int capture = 0, std::uint64_t seed = 1, double leave_at = 0, double back_after = 0) {
  auto r = play_identity_scene(id, height, "medium", duration_s, std::move(gallery), capture, seed,
                               leave_at, back_after);
  INFO(r.status().to_string());
  REQUIRE(r.ok());
  return {std::move(r->events), std::move(r->captured)};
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
  Run learn = play("anna", 1.60, 3, {}, 3);
  REQUIRE(learn.captured.size() == 3);
  CHECK(learn.captured[0].png.size() > 100);  // the aligned crop, for consent that keeps images
  auto first = identified(learn.events);
  REQUIRE(first.size() == 1);
  CHECK(first[0].status == "unknown");

  // Next time she is recognised, and what perception says about her carries her user id.
  Run again = play("anna", 1.60, 3, {{"u-anna", 1.60, templates_of(learn.captured)}}, 0, 2);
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
  Run learn = play("anna", 1.60, 3, {}, 3);
  Run r = play("anna", 1.60, 12, {{"u-anna", 1.60, templates_of(learn.captured)}}, 0, 3, 2.5, 4.0);
  auto ids = identified(r.events);
  INFO(ids.size() << " decisions");
  REQUIRE(ids.size() >= 2);
  for (const auto& d : ids) CHECK(d.user_id == "u-anna");
  // The second decision is about the face that came back (a new track), not the first again.
  CHECK(ids.back().face_id != ids.front().face_id);
}

TEST_CASE("WithWaitForGalleryAPersonInViewIsIdentifiedOnceTheGalleryArrives", "[identity][sim]") {
  Run learn = play("anna", 1.60, 3, {}, 3);
  // In real time, the gallery handed over 1.5 s after the start (her face is in view from the
  // first frames): one decision, after it, naming her, rather than "unknown" at once.
  auto r = play_identity_scene("anna", 1.60, "medium", 3.5,
                               {{"u-anna", 1.60, templates_of(learn.captured)}}, 0, 4, 0, 0, 1.5);
  INFO(r.status().to_string());
  REQUIRE(r.ok());
  auto ids = identified(r->events);
  REQUIRE(ids.size() == 1);
  CHECK(ids[0].status == "identified");
  CHECK(ids[0].user_id == "u-anna");
  std::int64_t first_face = 0;
  for (const auto& e : r->events)
    if (e.type == "face.tracked") {
      first_face = e.occurred_at;
      break;
    }
  const std::int64_t decided = [&] {
    for (const auto& e : r->events)
      if (e.type == kUserIdentified) return e.occurred_at;
    return std::int64_t{0};
  }();
  CHECK(first_face > 0);
  CHECK(decided - first_face > 1000000);  // waited for the gallery (about 1.5 s of scene time)
}

TEST_CASE("TheHeightCueTellsTwoPeopleWithAlikeFacesApart", "[identity][sim]") {
  // hri eval identity's simulated protocol (perception/identity/identity_sim.h) on one pair of
  // different heights and one of the same height.
  auto r = eval_identity_sim({{1.60, 1.85, "medium"}, {1.60, 1.60, "medium"}}, 7);
  INFO(r.status().to_string());
  REQUIRE(r.ok());
  INFO(r->rows.dump());
  CHECK(r->probes == 4);
  CHECK(r->expected_height == 2);
  CHECK(r->height_decided == 2);
  CHECK(r->expected_ambiguous == 2);
  CHECK(r->ambiguous == 2);
  CHECK(r->wrong == 0);
}
