// What the teaching routes need from perception (DESIGN "Folders": api/ declares small
// interfaces, perception implements what they need and server/ hands the implementation in).
//
//   POST   /api/v1/users/{id}/postures   {"name", "variant"?, one of "frames" | "recording" |
//   "live"} POST   /api/v1/users/{id}/gestures   {"name", one of "trajectories" | "recording" |
//   "live"} GET    /api/v1/users/{id}/postures | /gestures          the person's own, from
//   hand_profiles DELETE /api/v1/users/{id}/postures/{name}[?variant=v] | /gestures/{name}
//
// A POST turns the demonstration into a template or definition here, then appends the
// profile.postures / profile.gestures event (user_id = {id}, source "api") and answers 201 with
// its seq. The request forms are documented in api/README.md ("Teaching").
//
// Thread: the router calls these on its blocking-work thread (a live capture waits seconds for
// the camera); implementations must be thread-safe.
#pragma once

#include <functional>
#include <nlohmann/json.hpp>
#include <string>

#include "storage/events/status.h"

namespace hri {

struct Taught {
  nlohmann::json body;      // the template (hri-posture-template/1) or definition (hri-gestures/1)
  std::string taught_from;  // frames | recording | live | trajectories
  int demonstrations = 0;   // frames or performances used
};

class HandTeacher {
 public:
  virtual ~HandTeacher() = default;
  // `request` is the POST body. InvalidArgument (naming the field) for a malformed request or a
  // demonstration with no hand in it; Unavailable when a live capture has no camera. `ask` is
  // called once, just before a live capture starts (the request checked, a camera there), so
  // that the robot asks the person for the demonstration only when it will watch for it.
  virtual Result<Taught> posture(const std::string& user_id, const nlohmann::json& request,
                                 const std::function<void()>& ask) = 0;
  virtual Result<Taught> gesture(const std::string& user_id, const nlohmann::json& request,
                                 const std::function<void()>& ask) = 0;
};

}  // namespace hri
