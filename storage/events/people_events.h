// Typed payloads of the People issue's event types (DESIGN "Events and who owns them"):
// user.enrolled (a person becomes known, with their consent), user.identified (who a person in
// view is), user.erased (their personal data is gone), and the profile facets this issue defines:
// profile.person (hand-set fields) and profile.face (face templates and images). Schemas:
// schema/<type>.v1.json; their descriptions say who writes each and which fields are personal.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "storage/events/event.h"

namespace hri {

inline constexpr char kUserEnrolled[] = "user.enrolled";
inline constexpr char kUserIdentified[] = "user.identified";
inline constexpr char kUserErased[] = "user.erased";
inline constexpr char kProfilePerson[] = "profile.person";
inline constexpr char kProfileFace[] = "profile.face";

// What a person agreed may be kept about them, and who agreed when.
struct Consent {
  std::string given_by = "self";  // self | guardian | caregiver
  Micros given_at = 0;
  std::string recorded_by;  // the API client or component that recorded it
  std::vector<std::string> keeps = {"name", "face_templates"};  // name, face_templates,
                                                                // face_images, transcripts, audio
  int face_image_days = 0;                                      // 0: the server's default retention
  std::string note;
  bool keeps_item(const std::string& what) const {
    for (const auto& k : keeps)
      if (k == what) return true;
    return false;
  }
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(Consent, given_by, given_at, recorded_by, keeps,
                                                face_image_days, note)

struct UserEnrolled {
  std::string user_id;
  std::string name;  // personal
  double height_m = 0;
  Consent consent;
  std::string source = "api";  // api | dialogue
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(UserEnrolled, user_id, name, height_m, consent,
                                                source)

struct IdentityCandidateJson {
  std::string user_id;
  double score = 0;
  double height_m = 0;
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(IdentityCandidateJson, user_id, score, height_m)

struct UserIdentified {
  std::string person_id;
  std::string face_id;
  std::string user_id;             // "" unless status is identified
  std::string status = "unknown";  // identified | unknown | ambiguous | denied
  std::string method = "face";     // face | face+height | confirmed | enrolled | api
  double score = 0;
  double height_m = 0;
  std::vector<IdentityCandidateJson> candidates;
  int faces = 0;
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(UserIdentified, person_id, face_id, user_id, status,
                                                method, score, height_m, candidates, faces)

struct UserErased {
  std::string user_id;
  std::string requested_by;
  std::string reason = "request";
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(UserErased, user_id, requested_by, reason)

}  // namespace hri
