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

// Feeds frames first..first+n-1 with the faces `make` gives, each with a body at its depth
// under it (people have one: presence asks for it); returns every event.
template <typename Make>
std::vector<Event> feed(PresenceTracker& p, std::int64_t first, int n, Make make) {
  std::vector<Event> all;
  for (std::int64_t i = first; i < first + n; ++i) {
    Frame f = scene(i, true);
    const std::vector<FaceObservation> faces = make(f);
    for (const auto& o : faces) {
      const int u = static_cast<int>(o.box.x + o.box.w / 2), v = static_cast<int>(o.box.y);
      for (int y = std::max(0, v); y < 480; ++y)
        for (int x = std::max(0, u - 50); x < std::min(640, u + 50); ++x)
          f.depth_mm[y * 640 + x] = static_cast<std::uint16_t>(o.depth_m * 1000);
    }
    for (auto& e : p.update(f, faces)) all.push_back(std::move(e));
  }
  return all;
}

std::vector<Event> of_type(const std::vector<Event>& v, const char* type) {
  std::vector<Event> out;
  for (const auto& e : v)
    if (e.type == type) out.push_back(e);
  return out;
}

}  // namespace

TEST_CASE("AFaceSeenInThreeFramesIsAPersonDatedAtTheFirstAtTheFaceInRoomCoordinates",
          "[perception][presence]") {
  PresenceTracker p(PresenceOptions{.id_seed = 7});
  std::vector<Event> out;
  Frame first;
  for (int i = 0; i < 3; ++i) {
    Frame f = scene(i, true);
    f.camera.height_m = 1.2;
    f.camera.tilt = 0.1;
    if (i == 0) first = f;
    out = p.update(f, {face(f, 1, 2.0 + 0.01 * i)});
    if (i < 2) CHECK(of_type(out, kPersonAppeared).empty());
  }
  auto appeared = of_type(out, kPersonAppeared);
  REQUIRE(appeared.size() == 1);
  CHECK(appeared[0].occurred_at == first.time_us);
  const auto a = appeared[0].payload.get<PersonAppeared>();
  const Vec3 want = first.camera.to_room(first.camera.unproject(320, 150, 2.0));
  CHECK(a.position.x == Approx(want.x));
  CHECK(a.position.y == Approx(want.y));
  CHECK(a.position.z == Approx(want.z));
  CHECK(a.height_m == Approx(want.z + 0.12));
  CHECK(a.frame == 0);
  CHECK(a.person_id.rfind("person-", 0) == 0);
  CHECK(a.face_id.rfind("face-", 0) == 0);
  CHECK(of_type(out, kFaceTracked).size() == 1);
  CHECK(p.people().size() == 1);
}

TEST_CASE("AFaceSeenInOneFrameOnlyIsNobody", "[perception][presence]") {
  PresenceTracker p(PresenceOptions{.id_seed = 7});
  Frame f = scene(0, true);
  CHECK(p.update(f, {face(f, 1)}).empty());
  auto out = feed(p, 1, 30, [](const Frame&) { return std::vector<FaceObservation>{}; });
  CHECK(out.empty());
  CHECK(p.people().empty());
  CHECK(p.unconfirmed() == 1);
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
    if (auto a = of_type(out, kPersonAppeared); !a.empty()) person = a[0].payload["person_id"];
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
  auto first = feed(p, 0, 3, [](const Frame& f) { return std::vector{face(f, 1)}; });
  const std::string person = of_type(first, kPersonAppeared).at(0).payload["person_id"];
  const std::string face1 = of_type(first, kPersonAppeared).at(0).payload["face_id"];
  for (int i = 3; i < 10; ++i) p.update(scene(i, true), {});  // lost for 0.23 s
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
  auto out = feed(p, 0, 3, [](const Frame& f) {
    return std::vector{face(f, 1, 2.0, 160), face(f, 2, 2.5, 480), face(f, 3, 2.0, 165)};
  });
  CHECK(of_type(out, kPersonAppeared).size() == 2);
  CHECK(p.people().size() == 2);
}

TEST_CASE("LeaveAllEndsEveryoneWithTheReasonGiven", "[perception][presence]") {
  PresenceTracker p(PresenceOptions{.id_seed = 7});
  feed(p, 0, 3, [](const Frame& f) {
    return std::vector{face(f, 1, 2.0, 160), face(f, 2, 2.5, 480)};
  });
  auto out = p.leave_all(scene(3, true).time_us, "source_ended");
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
    auto out = feed(p, 0, 3, [](const Frame& f) { return std::vector{face(f, 1)}; });
    return of_type(out, kPersonAppeared).at(0).payload["person_id"];
  };
  CHECK(first_id(3) == first_id(3));
  CHECK(first_id(3) != first_id(4));
}

TEST_CASE("AFaceAtTheFloorIsNotAPerson", "[perception][presence]") {
  PresenceTracker p(PresenceOptions{.id_seed = 7});
  Frame f = scene(0, true);
  f.camera.height_m = 1.0;
  // Row 450 at 2 m is (450 - 239.5) · 2 / 525 ≈ 0.8 m below the camera: 0.2 m above the floor.
  auto out = p.update(f, {face(f, 1, 2.0, 320, 450)});
  CHECK(out.empty());
  CHECK(p.people().empty());
}

TEST_CASE("AFaceWithNoBodyUnderItIsNotAPersonUnlessItIsLowAsSomeoneLying",
          "[perception][presence]") {
  // A round skin-coloured thing on a table: depth at 2 m around the "face" only; under it, the
  // wall at 4 m (the space under the table top).
  auto object_scene = [](std::int64_t index) {
    Frame f = scene(index, false);
    for (int y = 115; y < 190; ++y)
      for (int x = 285; x < 355; ++x) f.depth_mm[y * 640 + x] = 2000;
    return f;
  };
  PresenceTracker p(PresenceOptions{.id_seed = 7});
  std::vector<Event> out;
  for (int i = 0; i < 10; ++i) {
    Frame f = object_scene(i);
    for (auto& e : p.update(f, {face(f, 1)})) out.push_back(std::move(e));
  }
  CHECK(of_type(out, kPersonAppeared).empty());
  CHECK(p.people().empty());
  // The same face with a body under it is a person (the torso found in a later frame counts).
  Frame f = scene(10, true);
  out = p.update(f, {face(f, 1)});
  CHECK(of_type(out, kPersonAppeared).size() == 1);
  // Switched off, the object is a person too.
  PresenceTracker off(PresenceOptions{.torso_check_above_m = 0, .id_seed = 7});
  out.clear();
  for (int i = 0; i < 3; ++i) {
    Frame g = object_scene(i);
    for (auto& e : off.update(g, {face(g, 1)})) out.push_back(std::move(e));
  }
  CHECK(of_type(out, kPersonAppeared).size() == 1);
  // Someone lying on the floor (face 0.39 m up: row 400 at 2 m, camera at 1 m) needs no torso
  // under the face: their body is beside it.
  PresenceTracker lying(PresenceOptions{.id_seed = 7});
  out.clear();
  for (int i = 0; i < 3; ++i) {
    Frame g = scene(i, false);
    g.camera.height_m = 1.0;
    for (int y = 370; y < 430; ++y)
      for (int x = 290; x < 350; ++x) g.depth_mm[y * 640 + x] = 2000;
    for (auto& e : lying.update(g, {face(g, 1, 2.0, 320, 400)})) out.push_back(std::move(e));
  }
  CHECK(of_type(out, kPersonAppeared).size() == 1);
}

TEST_CASE("ARaisedHandBelowATrackedFaceIsNotASecondPerson", "[perception][presence]") {
  PresenceTracker p(PresenceOptions{.id_seed = 7});
  feed(p, 0, 3, [](const Frame& f) { return std::vector{face(f, 1, 2.5, 320, 120)}; });
  // A beckoning hand 0.3 m nearer, ~0.3 m lower and ~0.25 m aside: the same person's hand.
  auto out = feed(p, 3, 3, [](const Frame& f) {
    return std::vector{face(f, 1, 2.5, 320, 120), face(f, 2, 2.2, 380, 190)};
  });
  CHECK(of_type(out, kPersonAppeared).empty());
  CHECK(p.people().size() == 1);
  // The same box at the face's depth and a metre aside is somebody else.
  out = feed(p, 6, 3, [](const Frame& f) {
    return std::vector{face(f, 1, 2.5, 320, 120), face(f, 3, 2.5, 560, 190)};
  });
  CHECK(of_type(out, kPersonAppeared).size() == 1);
}
