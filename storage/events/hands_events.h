// Typed payloads of the Hands issue's event types (DESIGN "Events and who owns them"):
// hand.tracked, gesture.motion, gesture.posture, and the two profile facets it learns,
// profile.postures and profile.gestures. Schemas: schema/<type>.v1.json.
//
// Profile facets are increments: each event adds (or replaces) one named posture template or
// gesture definition of the person in the envelope's user_id, or removes one; the People issue's
// profile projection and fusion/hand_profiles.h fold them. A template or definition is opaque
// JSON here (its format belongs to perception: "hri-posture-template/1", "hri-gestures/1").
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "storage/events/event.h"
#include "storage/events/sensing_events.h"  // Point3

namespace hri {

inline constexpr char kHandTracked[] = "hand.tracked";
inline constexpr char kGestureMotion[] = "gesture.motion";
inline constexpr char kGesturePosture[] = "gesture.posture";
inline constexpr char kProfilePostures[] = "profile.postures";
inline constexpr char kProfileGestures[] = "profile.gestures";

struct HandTracked {
  std::string person_id;
  std::string hand;        // left | right (the person's own)
  bool tracked = false;    // false: the tracker lost this hand (sent once when it is lost)
  Point3 position;         // palm centre, room metres
  Point3 camera_position;  // palm centre, camera metres
  double u = 0, v = 0;     // its pixel
  double confidence = 0;   // 0..1
  std::int64_t frame = 0;
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(HandTracked, person_id, hand, tracked, position,
                                                camera_position, u, v, confidence, frame)

struct MotionCandidateScore {
  std::string name;
  std::string owner;  // "" = a generic definition, else the user id whose definition it is
  double prs = 0;     // 6.6: finished transitions / all states
  double error = 0;   // 4.13
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(MotionCandidateScore, name, owner, prs, error)

struct GestureMotion {
  std::string person_id;
  std::string hand;
  std::string name;   // the winning definition
  std::string owner;  // whose definition matched ("" generic)
  double prs = 0;
  double error = 0;
  Micros start_at = 0, end_at = 0;               // the gesture's first and last positions
  std::vector<MotionCandidateScore> candidates;  // every recogniser that moved, best first
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(GestureMotion, person_id, hand, name, owner, prs,
                                                error, start_at, end_at, candidates)

struct PostureTemplateScore {
  std::string name, variant, owner;
  double score = 0;  // 4.24 bilateral RMS chamfer distance, pixels of the 96x128 image
  double prs = 0;    // 6.5: min score / this score
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(PostureTemplateScore, name, variant, owner, score,
                                                prs)

struct GesturePosture {
  std::string person_id;
  std::string hand;
  std::string name, variant, owner;          // the best template and whose it is
  int stable_frames = 0;                     // consecutive frames with this result
  Point3 position;                           // the hand, room metres
  std::vector<PostureTemplateScore> scores;  // best first (at most the 5 best)
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(GesturePosture, person_id, hand, name, variant,
                                                owner, stable_frames, position, scores)

struct ProfilePostures {
  std::string op = "add";              // add (or replace the same name and variant) | remove
  std::string name;                    // the posture's meaning ("stop", "two", a person's own word)
  std::string variant;                 // "" or a, b, … when one meaning has several shapes
  nlohmann::json template_ = nullptr;  // add: hri-posture-template/1 (key "template")
  std::string taught_from;             // frames | recording | live | dialogue
};
inline void to_json(nlohmann::json& j, const ProfilePostures& p) {
  j = {{"op", p.op}, {"name", p.name}, {"variant", p.variant}, {"taught_from", p.taught_from}};
  if (!p.template_.is_null()) j["template"] = p.template_;
}
inline void from_json(const nlohmann::json& j, ProfilePostures& p) {
  p.op = j.value("op", "add");
  p.name = j.value("name", "");
  p.variant = j.value("variant", "");
  p.template_ = j.contains("template") ? j.at("template") : nlohmann::json(nullptr);
  p.taught_from = j.value("taught_from", "");
}

struct ProfileGestures {
  std::string op = "add";  // add (or replace the same name) | remove
  std::string name;
  nlohmann::json definition = nullptr;  // add: one gesture of hri-gestures/1
  std::string taught_from;              // trajectories | recording | live | dialogue
  int demonstrations = 0;               // how many performances it was learnt from
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(ProfileGestures, op, name, definition, taught_from,
                                                demonstrations)

}  // namespace hri
