// Person presence from face tracks (issue "RGB-D sensing", events person.appeared, face.tracked,
// person.left). Called by the perception thread once per frame with the face tracker's output;
// single-threaded, no clock of its own: every time it uses is a frame time, so the same frames
// give the same events.
//
// Ids follow REP-155 (ROS4HRI): a face id per face track and a person id for the person's stay.
// A face track that starts near a person who is still present (their face was lost for a moment,
// they turned away) keeps that person's id, so identification attaches a user to one person id.
// While no face is seen, the person is still present as long as the depth image shows a body at
// their last position; person.left comes when neither face nor body has been seen for
// `leave_after_s`, and its time is that of the last sighting.
#pragma once

#include <cstdint>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "perception/frame.h"
#include "perception/vision/face_tracker.h"
#include "storage/events/event.h"
#include "storage/events/sensing_events.h"

namespace hri {

struct PresenceOptions {
  double leave_after_s = 1.0;      // unseen (face and body) this long → person.left
  double same_person_m = 0.6;      // a new face track this close to a present person is them
  double head_apart_m = 0.35;      // a new box nearer than this across the floor to a face
                                   // tracked in the same frame is not a second person
  double hand_below_m = 0.25;      // a new box this far below a tracked face, within
                                   // same_person_m across and nearer the camera than it, is
                                   // that person's hand (a child right in front of an adult
                                   // is missed too: a known limit)
  double min_face_height_m = 0.3;  // face centres outside this band above the floor are not
  double max_face_height_m = 2.3;  //   people's (0.3 m still holds someone lying on the floor)
  int confirm_frames = 3;          // a face seen in this many frames is a person (0.1 s at
  double confirm_window_s = 0.5;   //   30 fps), within this long of the first sighting;
                                   //   person.appeared is dated at the first sighting
  double face_rate_hz = 10;        // face.tracked per face, at most
  double head_top_m = 0.12;        // top of the head above the face centre (height estimate)
  double body_depth_band_m = 0.3;  // depth at the last face position within this of the face's
                                   // depth counts as the person's body (or the back of the head)
  double body_min_fraction = 0.4;  // share of the probed window that must be in that band
  // A new face whose centre is at least this high above the floor becomes a person only with a
  // body under it (depth in body_depth_band_m of the face's over body_min_fraction of the chest
  // window): a round, skin-coloured object on a table is no person. Below it (someone lying on
  // the floor) no torso is asked for. 0: off.
  double torso_check_above_m = 0.6;
  std::uint64_t id_seed = 0;  // 0: ids from std::random_device; else reproducible ids
};

// What presence knows of one person, for tests and the evaluation.
struct PersonState {
  std::string person_id;
  std::string face_id;             // current or last face track
  bool face_visible = false;       // a face track covers them in the latest frame
  std::int64_t first_seen_us = 0;  // frame time of person.appeared
  std::int64_t last_seen_us = 0;   // frame time of the last face or body sighting
  std::int64_t last_face_us = 0;   // frame time of the last face sighting
  Vec3 position;                   // last face centre, room metres
  Vec3 camera_position;            // last face centre, camera metres
  double height_m = 0;             // median of the per-frame estimates
  FaceBox box;                     // last face box
};

class PresenceTracker {
 public:
  explicit PresenceTracker(const PresenceOptions& options = {});

  // Folds one frame's faces in and returns the events it causes (payload, type and
  // occurred_at set; the caller fills source, session and mode).
  std::vector<Event> update(const Frame& frame, const std::vector<FaceObservation>& faces);

  // person.left for everyone still present (the source ended or was lost), at time `at_us`.
  std::vector<Event> leave_all(std::int64_t at_us, const std::string& reason);

  // Confirmed people present after the last update, by person id (built on each call; a few
  // people, so cheap enough for the hands stage, which reads it once a frame).
  std::map<std::string, PersonState> people() const;
  // Faces that never became a person (seen in fewer than confirm_frames frames).
  std::int64_t unconfirmed() const { return unconfirmed_; }

 private:
  struct Track {
    std::string face_id;
    std::string person_id;
    std::int64_t last_emit_us = -1;
  };
  struct Person {
    PersonState state;
    int face_frames = 0;          // frames with their face seen
    bool confirmed = false;       // seen in confirm_frames frames: person.appeared was emitted
    PersonAppeared appeared;      // as at the first sighting, emitted on confirmation
    std::vector<double> heights;  // recent per-frame estimates, for the median
  };

  std::string new_id(const char* prefix);
  bool body_present(const Frame& frame, const Person& p) const;
  // Depth at the face's distance under its chin (the chest), for confirming a new person.
  bool torso_present(const Frame& frame, const Vec3& face_camera) const;
  // Whether body_min_fraction of the window's depth samples (a grid of face_px / 12) lie within
  // body_depth_band_m of depth_m.
  bool mostly_at_depth(const Frame& frame, int x0, int x1, int y0, int y1, double face_px,
                       double depth_m) const;
  Event left_event(const Person& p, const std::string& reason) const;

  PresenceOptions options_;
  std::mt19937_64 rng_;
  std::map<int, Track> tracks_;        // by the tracker's local track number
  std::map<std::string, Person> all_;  // present people by person id
  std::int64_t unconfirmed_ = 0;
};

}  // namespace hri
