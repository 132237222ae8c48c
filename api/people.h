// What the people routes need from the rest of the server (DESIGN "Folders": api/ declares small
// interfaces, perception and server/ implement them, server/ hands them in):
//
//   GET    /api/v1/users                       everyone enrolled, who is in view, who was erased
//   POST   /api/v1/users                       {name, consent, height_m?, user_id?} → user.enrolled
//   GET    /api/v1/users/{id}                  the whole profile (fusion's "people" projection)
//   PUT    /api/v1/users/{id}                  {name, height_m?, fusion_weights?, language?,
//                                              notes?} → profile.person op replace
//   PATCH  /api/v1/users/{id}                  any of those → profile.person op set
//   DELETE /api/v1/users/{id}                  erasure (api/erasure.h)
//   GET    /api/v1/users/{id}/faces            the person's faces (ids, sources, times)
//   POST   /api/v1/users/{id}/faces            {"images": [base64 PNG/JPEG/PGM, ...]} or
//                                              {"live": {"count"?, "timeout_s"?}} → profile.face
//   DELETE /api/v1/users/{id}/faces/{face_id}  profile.face op remove
//
// The request forms and errors are in api/README.md ("People").
//
// Thread: the router calls these on its blocking-work thread (a live capture waits seconds for
// the camera); implementations must be thread-safe.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "storage/events/status.h"

namespace hri {

// One face ready to store: the recogniser's template and the aligned crop it came from.
struct EnrolledFace {
  std::string template_text;  // encoded template (perception/identity)
  int template_version = 1;
  std::string image_png;  // the aligned, normalised crop as PNG bytes
  double quality = 0;     // 0..1
};

class PeopleService {
 public:
  virtual ~PeopleService() = default;
  // A face from uploaded image bytes: InvalidArgument when the bytes are not an image, NotFound
  // when no face is found in it.
  virtual Result<EnrolledFace> face_from_image(const std::string& bytes) = 0;
  // Learning mode: `count` crops of the person in front of the camera (the one identified as
  // `user_id` if they are in view, else the only person in view) within `timeout_s`.
  // Unavailable when there is no camera; NotFound when nobody is in view.
  virtual Result<std::vector<EnrolledFace>> faces_live(const std::string& user_id, int count,
                                                       double timeout_s) = 0;
};

}  // namespace hri
