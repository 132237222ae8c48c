// The pointing part of the perception pipeline (issue "Pointing", thesis 5.2-5.3, 5.5): for each
// person present and each of their tracked hands, two per-frame directions
//   eye_hand  from the eyes to the hand (5.2.1): the eye position a gaze tracker reported for
//             the person (observe_gaze(), when recent), else the face centre of face tracking
//             moved up by eye_up_m (the face box's centre sits below the eyes);
//   forearm   the principal axis of the arm's points around the hand (5.2.2: 5.1-5.2 selection,
//             jump-edge filter, PCA inside RANSAC, rejected when λ1/λ2 < min_eigen_ratio, sign
//             by the face-to-hand vector); computed only while the eye-hand line is meaningful,
//             since a hanging arm cannot point
// each fed to its own StableGrouper (pointing_vectors.h). A finished group becomes one event
//   pointing.vector  occurred_at = output time − duration (DESIGN "Time"); output_at = the frame
//                    time at which the group ended (or the flush time)
// Payload: storage/events/pointing_events.h (origin = the mean hand, eye = the mean eye end,
// quality by 5.5, floor = where the ray meets z = 0).
//
// Thread: process() and flush() on the perception thread only; observe_gaze() and stats() from
// any thread.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "perception/frame.h"
#include "perception/hands/hand_types.h"
#include "perception/pointing/pointing_vectors.h"
#include "perception/presence.h"
#include "storage/events/event.h"
#include "storage/events/pointing_events.h"

namespace hri {

struct PointingOptions {
  bool enabled = true;
  StabilityOptions stability;
  ForearmOptions forearm;
  RansacOptions ransac;
  // λ1/λ2 below this: the cloud has no distinct trend (5.2.2; the thesis gives no value). The
  // ratio is taken on the RANSAC inliers, and the inlier cylinder (inlier_m) cut out of a round
  // blob is itself elongated: a 4 cm Gaussian blob gives ~5.6 (the test), so 5 let blobs
  // through; a 0.26 m forearm with the hand seen across gives ~12 and more. A forearm aimed at
  // the camera is foreshortened into a blob and is rightly rejected.
  double min_eigen_ratio = 8;
  // Eye position from the face centre (the thesis's face-hand fallback, 5.2.1): the tracked face
  // centre is where the face box's centre meets the depth surface, between the eyes and the
  // mouth; the eyes are eye_up_m above it. Fitted in `hri eval pointing --seed 1` (the mean
  // vertical offset truth eyes − tracked face centre: 0.049 m over 11 580 frames); README.
  double eye_up_m = 0.05;
  double min_hand_face_m = 0.2;  // a hand nearer the eyes than this gives no eye-hand line
  double gaze_fresh_s = 0.5;     // a gaze sample's eyes are used this long after it occurred
  bool forearm_enabled = true;
  bool eye_hand_enabled = true;
};

// One frame's per-frame vectors of one hand, for the evaluation and tests (room frame).
struct PointingSample {
  std::string person_id;
  HandSide hand = HandSide::kRight;
  std::int64_t t_us = 0;
  Vec3 hand_m, eye_m;
  std::optional<Vec3> eye_hand, forearm;  // unit, none when the method gave none
  int forearm_points = 0;                 // cloud size (0 when not computed)
  double eigen_ratio = 0;                 // of the forearm fit (0 when none)
};

class PointingStage {
 public:
  static Result<std::unique_ptr<PointingStage>> create(const PointingOptions& options = {});
  ~PointingStage();

  // One frame: the people presence knows and their hands (HandsStage::latest_hands()). Returns
  // the events it causes (type, payload, occurred_at set).
  std::vector<Event> process(const Frame& frame, const std::map<std::string, PersonState>& people,
                             const std::map<std::string, std::array<HandState, 2>>& hands);
  // The stream ended: groups still open and long enough are reported at `at_us`.
  std::vector<Event> flush(std::int64_t at_us);

  // A gaze tracker's sample (the server hands gaze.sample in from the log): its eye position
  // becomes the eye end of that person's eye-hand line while fresh. InvalidArgument for a sample
  // without a person, with zero head and gaze directions, or confidences outside [0, 1].
  Status observe_gaze(const GazeSample& sample, std::int64_t occurred_at_us);

  // The last process()'s per-frame vectors (perception thread only).
  const std::vector<PointingSample>& last_samples() const { return samples_; }

  struct Stats {
    std::int64_t frames = 0, vectors = 0, forearm_fits = 0, forearm_rejected = 0;
    double ms = 0;  // mean cost per processed frame
  };
  Stats stats() const;

 private:
  explicit PointingStage(const PointingOptions& options);
  struct Hand;
  struct Person;
  std::vector<Event> finish_person(const std::string& person_id, Person& p, std::int64_t at_us);

  PointingOptions options_;
  std::map<std::string, std::unique_ptr<Person>> people_;  // perception thread only
  std::vector<PointingSample> samples_;                    // perception thread only
  std::uint64_t fits_ = 0;                                 // RANSAC seeds, perception thread

  struct Gaze {
    Vec3 eye;
    std::int64_t at_us = 0;
  };
  mutable std::mutex mu_;
  std::map<std::string, Gaze> gaze_;  // GUARDED_BY(mu_)
  Stats stats_;                       // GUARDED_BY(mu_)
};

// Validates a gaze sample as observe_gaze() does (Ok or InvalidArgument naming the field).
Status check_gaze_sample(const GazeSample& sample);

}  // namespace hri
