// Presence from face tracks: person.appeared / face.tracked / person.left, the REP-155 ids, the
// body check that keeps a person present while their face is turned away, and event times.
#include "perception/presence.h"

#include <catch2/catch.hpp>

#include "storage/events/sensing_events.h"

using namespace hri;

namespace {

constexpr std::int64_t kT0 = 1'700'000'000'000'000;  // µs
constexpr std::int64_t kFrameUs = 33'333;

// A frame with a wall at 4 m and, when `body`, a person-sized slab at `z` metres around the
// column `u` (face at row 150 and the torso below it).
Frame scene(std::int64_t index, bool body, double z = 2.0, int u = 320) {
  Frame f = blank_frame(CameraModel{});
  f.index = index;
  f.time_us = kT0 + index * kFrameUs;
  for (auto& d : f.depth_mm) d = 4000;
  if (body)
    for (int y = 110; y < 480; ++y)
      for (int x = u - 60; x < u + 60; ++x)
        if (x >= 0 && x < 640) f.depth_mm[y * 640 + x] = static_cast<std::uint16_t>(z * 1000);
  return f;
}

FaceObservation face(const Frame& f, int track, double z = 2.0, double u = 320, double v = 150) {
  FaceObservation o;
  o.track = track;
  o.box = {u - 30, v - 30, 60, 60};
  o.detected = true;
  o.skin_fraction = 0.6;
  o.confidence = 0.9;
  o.depth_m = z;
  o.camera_position = f.camera.unproject(u, v, z);
  return o;
}

std::vector<Event> of_type(const std::vector<Event>& v, const char* type) {
  std::vector<Event> out;
  for (const auto& e : v)
    if (e.type == type) out.push_back(e);
  return out;
}

}  // namespace

TEST_CASE("FirstFaceMakesPersonAppearedAtTheFaceInRoomCoordinates", "[perception][presence]") {
  PresenceTracker p(PresenceOptions{.id_seed = 7});
  Frame f = scene(0, true);
  f.camera.height_m = 1.2;
  f.camera.tilt = 0.1;
  auto out = p.update(f, {face(f, 1)});
  auto appeared = of_type(out, kPersonAppeared);
  REQUIRE(appeared.size() == 1);
  CHECK(appeared[0].occurred_at == f.time_us);
  const auto a = appeared[0].payload.get<PersonAppeared>();
  const Vec3 want = f.camera.to_room(f.camera.unproject(320, 150, 2.0));
  CHECK(a.position.x == Approx(want.x));
  CHECK(a.position.y == Approx(want.y));
  CHECK(a.position.z == Approx(want.z));
  CHECK(a.height_m == Approx(want.z + 0.12));
  CHECK(a.person_id.rfind("person-", 0) == 0);
  CHECK(a.face_id.rfind("face-", 0) == 0);
  CHECK(of_type(out, kFaceTracked).size() == 1);
  CHECK(p.people().size() == 1);
}

TEST_CASE("FaceTrackedIsRateLimitedToAboutTenHertz", "[perception][presence]") {
  PresenceTracker p(PresenceOptions{.id_seed = 7});
  int tracked = 0;
  for (int i = 0; i < 90; ++i) {  // 3 s at 30 fps
    Frame f = scene(i, true);
    tracked += static_cast<int>(of_type(p.update(f, {face(f, 1)}), kFaceTracked).size());
  }
  CHECK(tracked == 30);
}

TEST_CASE("TurnedAwayPersonStaysWhileTheBodyIsThereAndLeavesWhenItGoes", "[perception][presence]") {
  PresenceOptions o;
  o.id_seed = 7;
  o.leave_after_s = 1.0;
  PresenceTracker p(o);
  std::string person;
  std::int64_t i = 0;
  for (; i < 30; ++i) {
    Frame f = scene(i, true);
    auto out = p.update(f, {face(f, 1)});
    if (i == 0) person = of_type(out, kPersonAppeared).at(0).payload["person_id"];
  }
  // Face gone (turned away) for 3 s, body still there: no person.left.
  for (; i < 120; ++i) {
    Frame f = scene(i, true);
    CHECK(of_type(p.update(f, {}), kPersonLeft).empty());
  }
  REQUIRE(p.people().size() == 1);
  CHECK_FALSE(p.people().begin()->second.face_visible);
  // The body goes at frame 120: person.left 1 s later, dated at the last sighting (frame 119).
  std::vector<Event> left;
  std::int64_t left_frame = -1;
  for (; i < 200 && left.empty(); ++i) {
    Frame f = scene(i, false);
    left = of_type(p.update(f, {}), kPersonLeft);
    if (!left.empty()) left_frame = i;
  }
  REQUIRE(left.size() == 1);
  CHECK(left_frame == 120 + 30);
  CHECK(left[0].occurred_at == kT0 + 119 * kFrameUs);
  const auto l = left[0].payload.get<PersonLeft>();
  CHECK(l.person_id == person);
  CHECK(l.reason == "not_seen");
  CHECK(l.duration_s == Approx(119 * kFrameUs / 1e6));
  CHECK(p.people().empty());
}

TEST_CASE("NewFaceTrackNearAPresentPersonKeepsTheirPersonId", "[perception][presence]") {
  PresenceTracker p(PresenceOptions{.id_seed = 7});
  Frame f0 = scene(0, true);
  auto first = p.update(f0, {face(f0, 1)});
  const std::string person = of_type(first, kPersonAppeared).at(0).payload["person_id"];
  const std::string face1 = of_type(first, kPersonAppeared).at(0).payload["face_id"];
  for (int i = 1; i < 10; ++i) p.update(scene(i, true), {});  // lost for 0.3 s
  Frame f = scene(10, true);
  auto out = p.update(f, {face(f, 2, 2.05, 330, 152)});  // re-detected, a new track
  CHECK(of_type(out, kPersonAppeared).empty());
  auto tracked = of_type(out, kFaceTracked);
  REQUIRE(tracked.size() == 1);
  CHECK(tracked[0].payload["person_id"] == person);
  CHECK(tracked[0].payload["face_id"] != face1);
}

TEST_CASE("TwoPeopleApartAreTwoPersonsAndADuplicateBoxIsNotAThird", "[perception][presence]") {
  PresenceTracker p(PresenceOptions{.id_seed = 7});
  Frame f = scene(0, true);
  auto out = p.update(f, {face(f, 1, 2.0, 160), face(f, 2, 2.5, 480), face(f, 3, 2.0, 165)});
  CHECK(of_type(out, kPersonAppeared).size() == 2);
  CHECK(p.people().size() == 2);
}

TEST_CASE("LeaveAllEndsEveryoneWithTheReasonGiven", "[perception][presence]") {
  PresenceTracker p(PresenceOptions{.id_seed = 7});
  Frame f = scene(0, true);
  p.update(f, {face(f, 1, 2.0, 160), face(f, 2, 2.5, 480)});
  auto out = p.leave_all(f.time_us + 1000, "source_ended");
  REQUIRE(out.size() == 2);
  for (const auto& e : out) {
    CHECK(e.type == kPersonLeft);
    CHECK(e.payload["reason"] == "source_ended");
  }
  CHECK(p.people().empty());
}

TEST_CASE("IdsAreReproducibleWithASeed", "[perception][presence]") {
  auto first_id = [](std::uint64_t seed) {
    PresenceTracker p(PresenceOptions{.id_seed = seed});
    Frame f = scene(0, true);
    return of_type(p.update(f, {face(f, 1)}), kPersonAppeared).at(0).payload["person_id"];
  };
  CHECK(first_id(3) == first_id(3));
  CHECK(first_id(3) != first_id(4));
}
