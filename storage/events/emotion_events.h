// Typed payloads of the Emotion issue's event types (DESIGN "Events and who owns them"):
// body.skeleton (external skeleton trackers through POST /api/v1/events, the simulator's
// ground truth), emotion.estimate (perception's emotion stage) and alert.raised (fusion's
// emotion alert rule). Schemas: schema/<type>.v1.json.
//
// Personal fields (x-personal): an estimate's label and scores and an alert's label are
// sensitive facts about the person (their emotional state over time), so they are sealed with
// the person's key and erased with it. Joint positions are not marked: they arrive at the
// tracker's rate (30 Hz) and DESIGN's personal list is names, faces, audio and free text.
#pragma once

#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "storage/events/event.h"
#include "storage/events/sensing_events.h"  // Point3

namespace hri {

inline constexpr char kBodySkeleton[] = "body.skeleton";
inline constexpr char kEmotionEstimate[] = "emotion.estimate";
inline constexpr char kAlertRaised[] = "alert.raised";

struct SkeletonJoint {
  std::string name;       // the joint set's name ("HandLeft" for kinect20)
  Point3 position;        // metres, in the tracker's frame (its up axis: BodySkeleton::up)
  double confidence = 1;  // 0..1 (Kinect: 1 tracked, 0.5 inferred)
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(SkeletonJoint, name, position, confidence)

// One body at one instant (occurred_at: the frame's capture time).
struct BodySkeleton {
  std::string person_id;               // the tracker's person (perception's id when it knows)
  std::string joint_set = "kinect20";  // a built-in mapping: kinect20 | bandai
  std::string up = "y";                // the frame's up axis: x | y | z
  std::vector<SkeletonJoint> joints;
  std::string left_posture, right_posture;  // hand postures seen now ("" none), 7.2.1.2
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(BodySkeleton, person_id, joint_set, up, joints,
                                                left_posture, right_posture)

// The smoothed emotion of a person over the last window (thesis 7, online).
struct EmotionEstimate {
  std::string person_id;
  std::string label;                     // angry | happy | neutral | sad
  std::map<std::string, double> scores;  // each class's share of the window's frame votes
  std::string decided_by = "svm";        // svm | hand_rule
  int frames = 0;                        // expressive frames voting in the window
  double window_s = 0;                   // the smoothing window
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(EmotionEstimate, person_id, label, scores,
                                                decided_by, frames, window_s)

// A caregiver alert: a negative state persisted.
struct AlertRaised {
  std::string kind = "emotion.negative";
  std::string person_id;
  std::string label;       // the persisting state (angry | sad)
  std::int64_t since = 0;  // µs world time the state began
  double duration_s = 0;   // how long it had persisted when raised
  double threshold_s = 0;  // the configured persistence threshold
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(AlertRaised, kind, person_id, label, since,
                                                duration_s, threshold_s)

}  // namespace hri
