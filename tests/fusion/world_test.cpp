// The world model fold (fusion/world.h): objects, places, the robot's pose history, the camera
// pose, and the snapshot round trip of the "world" projection.
#include "fusion/world.h"

#include <catch2/catch.hpp>

using namespace hri;
using json = nlohmann::json;

namespace {

constexpr Micros kT0 = 1'700'000'000'000'000;

Event event(const char* type, json payload, Micros at = kT0) {
  Event e;
  e.type = type;
  e.source = "test";
  e.occurred_at = at;
  e.payload = std::move(payload);
  return e;
}

Event registered(const std::string& id, Point3 position, std::string colour = "red") {
  ObjectRegistered r;
  r.object_id = id;
  r.type = "cup";
  r.colour = std::move(colour);
  r.position = position;
  r.size = {0.08, 0.08, 0.12};
  return event(kObjectRegistered, r);
}

Event moved(const std::string& id, Point3 position, std::optional<std::string> place = {}) {
  ObjectMoved m{id, position, std::move(place)};
  return event(kObjectMoved, m);
}

Event pose(double x, double y, double yaw, Micros at) {
  return event(kRobotPose, RobotPose{x, y, yaw}, at);
}

}  // namespace

TEST_CASE("ObjectsAreRegisteredReplacedMovedAndRemoved", "[fusion][world]") {
  WorldState w;
  CHECK(w.apply(registered("cup1", {1, 2, 0.7})));
  CHECK(w.apply(registered("cup2", {3, 0, 0})));
  REQUIRE(w.objects().size() == 2);
  const WorldObject* cup1 = w.object("cup1");
  REQUIRE(cup1);
  CHECK(cup1->type == "cup");
  CHECK(cup1->colour == "red");
  CHECK(cup1->position.z == 0.7);
  CHECK(cup1->centre().z == Approx(0.76));  // base 0.7 + half of 0.12
  CHECK(cup1->place.empty());

  // Registering the same id again replaces it; the same object again changes nothing.
  CHECK(w.apply(registered("cup1", {1, 2, 0.7}, "blue")));
  CHECK(w.object("cup1")->colour == "blue");
  CHECK_FALSE(w.apply(registered("cup1", {1, 2, 0.7}, "blue")));

  // Moved with a place sets it; moved without one keeps it.
  CHECK(w.apply(moved("cup1", {0, 0, 0.9}, "kitchen")));
  CHECK(w.object("cup1")->position.z == 0.9);
  CHECK(w.object("cup1")->place == "kitchen");
  CHECK(w.apply(moved("cup1", {0.5, 0, 0.9})));
  CHECK(w.object("cup1")->position.x == 0.5);
  CHECK(w.object("cup1")->place == "kitchen");
  CHECK(w.object("cup1")->colour == "blue");  // a move keeps the other attributes
  CHECK(w.apply(moved("cup1", {0.5, 0, 0.9}, "")));
  CHECK(w.object("cup1")->place.empty());

  // An unknown id is ignored.
  const json before = w.to_json();
  CHECK_FALSE(w.apply(moved("ghost", {1, 1, 1})));
  CHECK_FALSE(w.apply(event(kObjectRemoved, ObjectRemoved{"ghost"})));
  CHECK(w.to_json() == before);
  CHECK(w.object("ghost") == nullptr);

  CHECK(w.apply(event(kObjectRemoved, ObjectRemoved{"cup2"})));
  CHECK(w.object("cup2") == nullptr);
  CHECK(w.objects().size() == 1);
}

TEST_CASE("PlacesAreDefinedReplacedAndRemoved", "[fusion][world]") {
  WorldState w;
  CHECK(w.apply(event(kPlaceDefined, PlaceDefined{"kitchen", 4, 1, 90})));
  REQUIRE(w.place("kitchen"));
  CHECK(w.place("kitchen")->yaw_deg == 90);
  CHECK(w.apply(event(kPlaceDefined, PlaceDefined{"kitchen", 5, 1, 0})));
  CHECK(w.place("kitchen")->x == 5);
  CHECK_FALSE(w.apply(event(kPlaceDefined, PlaceDefined{"kitchen", 5, 1, 0})));
  CHECK_FALSE(w.apply(event(kPlaceRemoved, PlaceRemoved{"garden"})));
  CHECK(w.apply(event(kPlaceRemoved, PlaceRemoved{"kitchen"})));
  CHECK(w.place("kitchen") == nullptr);
}

TEST_CASE("OtherTypesAndUndecodablePayloadsAreIgnored", "[fusion][world]") {
  WorldState w;
  CHECK_FALSE(WorldState::reads("speech.utterance"));
  CHECK(WorldState::reads(kRobotPose));
  CHECK_FALSE(w.apply(event("speech.utterance", {{"text", "hello"}})));
  CHECK_FALSE(w.apply(event(kObjectRegistered, {{"object_id", 7}})));  // a number, not a string
  CHECK(w.objects().empty());
}

TEST_CASE("RobotPoseAtTakesTheLatestAtOrBeforeTheTime", "[fusion][world]") {
  WorldState w;
  CHECK_FALSE(w.robot_pose_at(kT0).has_value());
  CHECK(w.apply(pose(0, 0, 0, kT0 + 100)));
  CHECK(w.apply(pose(1, 0, 90, kT0 + 200)));
  CHECK(w.apply(pose(0.5, 0, 45, kT0 + 150)));  // posted late: sorted in by its time
  CHECK(w.robot_pose_at(kT0 + 50)->x == 0);     // before all: the earliest
  CHECK(w.robot_pose_at(kT0 + 100)->x == 0);
  CHECK(w.robot_pose_at(kT0 + 149)->x == 0);
  CHECK(w.robot_pose_at(kT0 + 160)->yaw_deg == 45);
  CHECK(w.robot_pose_at(kT0 + 200)->yaw_deg == 90);
  CHECK(w.robot_pose_at(kT0 + 10'000)->x == 1);
  // Two poses at one time: the one folded later wins.
  CHECK(w.apply(pose(2, 0, 0, kT0 + 200)));
  CHECK(w.robot_pose_at(kT0 + 200)->x == 2);
  CHECK(w.to_json()["robot"] == json{{"x", 2.0}, {"y", 0.0}, {"yaw_deg", 0.0}, {"at", kT0 + 200}});
}

TEST_CASE("PoseHistoryKeepsTheLatestThousand", "[fusion][world]") {
  WorldState w;
  const int n = static_cast<int>(WorldState::kMaxPoses) + 5;
  for (int i = 0; i < n; ++i) w.apply(pose(i, 0, 0, kT0 + i));
  CHECK(w.to_json()["poses"].size() == WorldState::kMaxPoses);
  CHECK(w.robot_pose_at(kT0)->x == 5);  // poses 0..4 were dropped; the earliest kept is 5
  CHECK(w.robot_pose_at(kT0 + n)->x == n - 1);
  // Older than everything kept, with the history full: dropped.
  CHECK_FALSE(w.apply(pose(-1, 0, 0, kT0 - 1)));
  CHECK(w.robot_pose_at(kT0)->x == 5);
}

TEST_CASE("CameraPoseComposesTheRobotPoseWithTheMount", "[fusion][world]") {
  CameraMount mount;
  mount.x = 0.2;
  mount.y = 0.1;
  mount.height_m = 1.1;
  mount.yaw_deg = 10;
  mount.tilt_deg = 15;
  WorldState w;
  // No pose yet: the robot stands at the origin facing +x, so the camera is at the mount offset.
  CameraPose c0 = w.camera_pose_at(kT0, mount);
  CHECK(c0.x == Approx(0.2));
  CHECK(c0.y == Approx(0.1));
  CHECK(c0.yaw_deg == Approx(10));
  // Robot at (1, 2) facing +y (yaw 90): the offset (0.2, 0.1) turns into (-0.1, 0.2), so the
  // camera is at (0.9, 2.2), heading 90 + 10 = 100; height and tilt are the mount's.
  w.apply(pose(1, 2, 90, kT0));
  CameraPose c = w.camera_pose_at(kT0 + 5, mount);
  CHECK(c.x == Approx(0.9));
  CHECK(c.y == Approx(2.2));
  CHECK(c.yaw_deg == Approx(100));
  CHECK(c.height_m == 1.1);
  CHECK(c.tilt_deg == 15);
  // Yaw wraps to (-180, 180]: 175 + 10 = 185 is -175.
  w.apply(pose(0, 0, 175, kT0 + 10));
  CHECK(w.camera_pose_at(kT0 + 10, mount).yaw_deg == Approx(-175));
  CHECK(w.camera_pose_at(kT0 + 9, mount).yaw_deg == Approx(100));  // the pose at that time
}

TEST_CASE("WorldSnapshotRoundTripsExactly", "[fusion][world]") {
  WorldModel a;
  CHECK(a.name() == "world");
  std::vector<Event> out;
  a.apply(registered("cup1", {1.0 / 3, 2, 0.7}), &out);
  a.apply(moved("cup1", {0.1, 0.2, 0.30000000000000004}, "kitchen"), &out);
  a.apply(registered("book", {2, -1, 1.6}, ""), &out);
  a.apply(event(kPlaceDefined, PlaceDefined{"kitchen", 4.25, 1e-7, -33.3}), &out);
  for (int i = 0; i < 20; ++i) a.apply(pose(i * 0.1, -i * 0.01, i * 7.7, kT0 + i * 1000), &out);
  CHECK(out.empty());  // a projection derives nothing

  WorldModel b;
  REQUIRE(b.restore(json::parse(a.snapshot().dump())).ok());  // through text, as checkpoints go
  CHECK(b.snapshot() == a.snapshot());
  CHECK(b.state().object("cup1")->position.z == 0.30000000000000004);
  CHECK(b.state().robot_pose_at(kT0 + 5500)->yaw_deg ==
        a.state().robot_pose_at(kT0 + 5500)->yaw_deg);
  // And both fold on alike.
  a.apply(pose(9, 9, 9, kT0 + 3500), &out);
  b.apply(pose(9, 9, 9, kT0 + 3500), &out);
  CHECK(b.snapshot() == a.snapshot());

  // A snapshot that does not decode is refused and leaves the state alone.
  const json before = b.snapshot();
  Status s =
      b.restore(json{{"objects", json::array({{{"object_id", "x"}}})}, {"places", json::array()}});
  CHECK(s.code() == Status::Code::kCorruption);
  CHECK(b.snapshot() == before);
}
