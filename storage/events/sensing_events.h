// Typed payloads of the Sensing issue's event types (DESIGN "Events and who owns them"):
// sensor.status, person.appeared, face.tracked, person.left. Schemas: schema/<type>.v1.json.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

#include "storage/events/event.h"

namespace hri {

inline constexpr char kSensorStatus[] = "sensor.status";
inline constexpr char kPersonAppeared[] = "person.appeared";
inline constexpr char kFaceTracked[] = "face.tracked";
inline constexpr char kPersonLeft[] = "person.left";

struct Point3 {
  double x = 0, y = 0, z = 0;  // metres
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(Point3, x, y, z)

struct PixelBox {
  double x = 0, y = 0, w = 0, h = 0;  // pixels in the colour image, top-left corner and size
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(PixelBox, x, y, w, h)

struct SensorStatus {
  std::string source;  // the source spec ("kinect", "sim:demo")
  std::string state;   // started | stalled | lost | recovered | ended | stopped | error
  std::string message;
  std::int64_t frames = 0;      // frames received so far
  std::int64_t dropped = 0;     // frames skipped
  std::int64_t bad_frames = 0;  // frames that failed to decode or had the wrong size or type
  double fps = 0;               // over the last few seconds
  std::int64_t width = 0, height = 0;
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(SensorStatus, source, state, message, frames,
                                                dropped, bad_frames, fps, width, height)

struct PersonAppeared {
  std::string person_id;   // stable for the person's stay
  std::string face_id;     // the face track that found them
  Point3 position;         // face centre, room metres (z up, floor 0)
  Point3 camera_position;  // face centre, camera metres (x right, y down, z forward)
  double height_m = 0;     // top of the head above the floor
  PixelBox box;
  std::int64_t frame = 0;  // frame index within its source
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(PersonAppeared, person_id, face_id, position,
                                                camera_position, height_m, box, frame)

struct FaceTracked {
  std::string person_id;
  std::string face_id;
  std::string state;  // detected | tracking
  Point3 position;
  Point3 camera_position;
  double height_m = 0;
  PixelBox box;
  double skin_fraction = 0;  // 0..1
  double confidence = 0;     // 0..1
  std::int64_t frame = 0;
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(FaceTracked, person_id, face_id, state, position,
                                                camera_position, height_m, box, skin_fraction,
                                                confidence, frame)

struct PersonLeft {
  std::string person_id;
  std::string face_id;
  std::string reason;  // not_seen | out_of_range | source_ended | source_lost
  Point3 last_position;
  Micros last_seen_at = 0;  // frame time of the last sighting
  double duration_s = 0;    // how long they were present
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(PersonLeft, person_id, face_id, reason,
                                                last_position, last_seen_at, duration_s)

}  // namespace hri
