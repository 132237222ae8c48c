// Typed payloads of the Pointing issue's event types (DESIGN "Events and who owns them"): the
// world model (object.registered, object.moved, object.removed, place.defined, place.removed,
// robot.pose), the deictic vectors (pointing.vector, gaze.sample, attention.vector) and the
// profile facet it learns, profile.pointing. Schemas: schema/<type>.v1.json.
//
// Coordinates are the room frame (metres, z up, floor z = 0; headings in degrees about +z, 0 =
// +x), as in perception/frame.h. Times are µs of world time (DESIGN "Time"): a pointing vector's
// occurred_at is its output time minus its duration; a gaze sample's is the tracker's output time
// minus its delay.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "storage/events/event.h"
#include "storage/events/sensing_events.h"  // Point3

namespace hri {

inline constexpr char kObjectRegistered[] = "object.registered";
inline constexpr char kObjectMoved[] = "object.moved";
inline constexpr char kObjectRemoved[] = "object.removed";
inline constexpr char kPlaceDefined[] = "place.defined";
inline constexpr char kPlaceRemoved[] = "place.removed";
inline constexpr char kRobotPose[] = "robot.pose";
inline constexpr char kPointingVector[] = "pointing.vector";
inline constexpr char kGazeSample[] = "gaze.sample";
inline constexpr char kAttentionVector[] = "attention.vector";
inline constexpr char kProfilePointing[] = "profile.pointing";

// An object of the world model (thesis 6.2.4.1: "type, colour, location, size and movability").
// object.registered adds it or replaces the object with the same id.
struct ObjectRegistered {
  std::string object_id;       // unique ("cup1")
  std::string type;            // lower case noun ("cup")
  std::string colour;          // lower case colour word ("red"), "" when it has none worth naming
  Point3 position;             // centre of its base, room metres
  Point3 size{0.1, 0.1, 0.1};  // extent x, y, height, metres
  bool movable = true;
  std::string place;  // name of the place it belongs to ("kitchen"), "" none
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(ObjectRegistered, object_id, type, colour, position,
                                                size, movable, place)

struct ObjectMoved {
  std::string object_id;
  Point3 position;
  std::optional<std::string> place;  // set: its new place ("" none); absent: unchanged
};
inline void to_json(nlohmann::json& j, const ObjectMoved& m) {
  j = {{"object_id", m.object_id}, {"position", m.position}};
  if (m.place) j["place"] = *m.place;
}
inline void from_json(const nlohmann::json& j, ObjectMoved& m) {
  m.object_id = j.value("object_id", "");
  m.position = j.value("position", Point3{});
  if (j.contains("place"))
    m.place = j.at("place").get<std::string>();
  else
    m.place.reset();
}

struct ObjectRemoved {
  std::string object_id;
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(ObjectRemoved, object_id)

// A named spot: where the robot stands when it goes there ("go to the kitchen").
// place.defined adds it or replaces the place with the same name.
struct PlaceDefined {
  std::string name;  // lower case ("kitchen")
  double x = 0, y = 0;
  double yaw_deg = 0;  // heading to stand at
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(PlaceDefined, name, x, y, yaw_deg)

struct PlaceRemoved {
  std::string name;
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(PlaceRemoved, name)

// Where the robot base is, posted by the navigation stack (occurred_at: when it was there). The
// camera's pose in the room is this pose composed with the configured camera mount.
struct RobotPose {
  double x = 0, y = 0;  // base centre on the floor, room metres
  double yaw_deg = 0;   // base heading
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(RobotPose, x, y, yaw_deg)

struct FloorSpot {
  double x = 0, y = 0;  // where the ray meets the floor, room metres
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(FloorSpot, x, y)

// One stable, meaningful pointing gesture (thesis 5.3): the mean direction of its group of
// per-frame vectors. occurred_at = output time − duration.
struct PointingVector {
  std::string person_id;
  std::string method;     // eye_hand | forearm
  std::string hand;       // left | right
  Point3 origin;          // the hand (eye_hand: the line's hand end; forearm: the hand), room m
  Point3 direction;       // unit vector, room frame
  double duration_s = 0;  // how long it was held
  double variance = 0;    // within-group variance of the grouped vectors, rad²
  double quality = 0;     // 5.5, 0..1
  Point3 eye;             // the eye / face end of the line (eye_hand), room metres
  std::optional<FloorSpot> floor;  // where the ray meets the floor, when it does
  Micros output_at = 0;            // when the recogniser reported it
};
inline void to_json(nlohmann::json& j, const PointingVector& p) {
  j = {{"person_id", p.person_id}, {"method", p.method},       {"hand", p.hand},
       {"origin", p.origin},       {"direction", p.direction}, {"duration_s", p.duration_s},
       {"variance", p.variance},   {"quality", p.quality},     {"eye", p.eye},
       {"output_at", p.output_at}};
  if (p.floor) j["floor"] = *p.floor;
}
inline void from_json(const nlohmann::json& j, PointingVector& p) {
  p.person_id = j.value("person_id", "");
  p.method = j.value("method", "");
  p.hand = j.value("hand", "");
  p.origin = j.value("origin", Point3{});
  p.direction = j.value("direction", Point3{});
  p.duration_s = j.value("duration_s", 0.0);
  p.variance = j.value("variance", 0.0);
  p.quality = j.value("quality", 0.0);
  p.eye = j.value("eye", Point3{});
  p.output_at = j.value("output_at", Micros{0});
  if (j.contains("floor") && !j.at("floor").is_null())
    p.floor = j.at("floor").get<FloorSpot>();
  else
    p.floor.reset();
}

// One sample of an external head-pose / eye-gaze tracker (the thesis used faceLAB, 6.2.2).
// occurred_at = the tracker's output time − delay_ms.
struct GazeSample {
  std::string person_id;
  std::string tracker;         // the tracker's name ("facelab")
  Point3 head_position;        // head centre, room metres
  Point3 head_direction;       // unit, room frame
  double head_confidence = 0;  // 0..1
  Point3 eye_position;         // between the eyes, room metres (zero: not reported)
  Point3 gaze_direction;       // unit, room frame (zero: not reported)
  double gaze_confidence = 0;  // 0..1
  double delay_ms = 0;         // the tracker's processing delay
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(GazeSample, person_id, tracker, head_position,
                                                head_direction, head_confidence, eye_position,
                                                gaze_direction, gaze_confidence, delay_ms)

// A stable attention direction (6.2.2): 6.1's combination of head and gaze, median-filtered and
// grouped as pointing is; always meaningful.
struct AttentionVector {
  std::string person_id;
  std::string source;  // gaze_tracker | head_pose (built-in estimate from the RGB-D face)
  Point3 origin;       // eyes, room metres
  Point3 direction;    // unit, room frame
  double duration_s = 0;
  double variance = 0;  // rad²
  double quality = 0;   // 5.5, 0..1
  Micros output_at = 0;
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(AttentionVector, person_id, source, origin,
                                                direction, duration_s, variance, quality, output_at)

// The pointing-preference counts C_{m,j,k} of one person (the envelope's user_id; thesis 5.4):
// "count" adds `correct` confirmed selections made with `method` to an object at height level
// `height` and distance level `distance`; "clear" drops them all.
struct ProfilePointing {
  std::string op = "count";  // count | clear
  std::string method;        // eye_hand | forearm
  std::string height;        // low (< 0.7 m) | medium | high (> 1.5 m)
  std::string distance;      // near (< 1.5 m) | middle | far (> 3 m)
  int correct = 1;
  std::string learned_from;  // confirmation | api
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(ProfilePointing, op, method, height, distance,
                                                correct, learned_from)

}  // namespace hri
