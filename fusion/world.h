// The world model (thesis 6.2.4.1; the Pointing issue): the objects and places the robot knows
// and where the robot is, folded from object.registered / object.moved / object.removed,
// place.defined / place.removed and robot.pose. `WorldState` is the plain fold, embedded by every
// reducer that needs the world (fusion and dialogue keep their own copy, so each reducer stays a
// function of the log alone); `WorldModel` is the projection "world" served at
// GET /api/v1/projections/world and read by the /api/v1/objects and /api/v1/places routes.
//
// Camera pose: the camera is mounted on the robot. camera_pose_at(t) composes the robot's pose at
// t (the latest robot.pose at or before t; the first one before any) with the camera mount: the
// mount's (x, y) offset is rotated by the robot's yaw and added to the robot's position, the yaw
// is the sum wrapped to (-180, 180], height and tilt are the mount's.
//
// Folding: object.registered adds or replaces; object.moved of an unknown id is ignored (apply
// returns false); object.removed / place.removed of an unknown id change nothing; robot.pose is
// kept in occurred_at order, the last kMaxPoses of them (a pose older than all kept ones when the
// history is full is dropped).
//
// Thread: a WorldState belongs to its owner's thread (the fusion thread for reducers).
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "storage/events/event.h"
#include "storage/events/pointing_events.h"
#include "storage/events/reducer.h"

namespace hri {

struct WorldObject {
  std::string id, type, colour;
  Point3 position;  // centre of its base, room metres
  Point3 size{0.1, 0.1, 0.1};
  bool movable = true;
  std::string place;
  Point3 centre() const { return {position.x, position.y, position.z + size.z / 2}; }
};
// JSON as the object.registered payload: {"object_id", "type", "colour", "position", "size",
// "movable", "place"} (from_json: object_id, type and position required, the rest default).
void to_json(nlohmann::json& j, const WorldObject& o);
void from_json(const nlohmann::json& j, WorldObject& o);

struct WorldPlace {
  std::string name;
  double x = 0, y = 0, yaw_deg = 0;
};
void to_json(nlohmann::json& j, const WorldPlace& p);
void from_json(const nlohmann::json& j, WorldPlace& p);

// Where the camera is mounted on the robot (configuration, robot frame: x forward, z up).
struct CameraMount {
  double x = 0, y = 0, height_m = 1.0;  // metres from the base centre
  double yaw_deg = 0, tilt_deg = 0;     // relative to the base heading; tilt + looks down
};

struct CameraPose {
  double x = 0, y = 0, height_m = 1.0, yaw_deg = 0, tilt_deg = 0;  // room frame
};

class WorldState {
 public:
  static constexpr size_t kMaxPoses = 1000;  // robot.pose history kept (100 s at 10 Hz)

  // The event types this fold reads.
  static bool reads(std::string_view type);
  // Folds one event; returns true when the world changed. Events of other types are ignored.
  bool apply(const Event& e);

  const std::map<std::string, WorldObject>& objects() const { return objects_; }
  const std::map<std::string, WorldPlace>& places() const { return places_; }
  const WorldObject* object(std::string_view id) const;
  const WorldPlace* place(std::string_view name) const;
  // The latest robot.pose at or before `t` (µs); the earliest pose when all are later; nullopt
  // when none arrived yet (then the robot is taken to stand at the room origin).
  std::optional<RobotPose> robot_pose_at(Micros t) const;
  CameraPose camera_pose_at(Micros t, const CameraMount& mount) const;

  // {"objects":[...],"places":[...],"robot":{x,y,yaw_deg,at}|null (the latest by time),
  //  "poses":[[at_us,x,y,yaw_deg],...]}; from_json(to_json()) gives an equal state. Corruption
  // for a snapshot that does not decode (the state is then unchanged).
  nlohmann::json to_json() const;
  Status from_json(const nlohmann::json& j);

 private:
  std::map<std::string, WorldObject> objects_;
  std::map<std::string, WorldPlace> places_;
  std::vector<std::pair<Micros, RobotPose>> poses_;  // occurred_at order; at most kMaxPoses
};

// The projection "world".
class WorldModel : public Reducer {
 public:
  std::string_view name() const override { return "world"; }
  void apply(const Event& e, std::vector<Event>* out) override;
  nlohmann::json snapshot() const override { return state_.to_json(); }
  Status restore(const nlohmann::json& j) override { return state_.from_json(j); }
  const WorldState& state() const { return state_; }

 private:
  WorldState state_;
};

}  // namespace hri
