// Live identification (thesis 3.3) in the perception pipeline: when a person first appears, and
// when their face reappears after the track was lost for a while, the stage encodes a few crops of
// their face (perception/identity/face_identity.h), matches them against the gallery server/
// hands it (every enrolled person's templates and height, DESIGN "Folders": perception never
// reads profiles itself) and emits user.identified: method face, face+height (the best scores
// were close and the measured height settled it), status ambiguous with the close candidates
// (the dialogue then asks), or unknown. It remembers who each person is (its own decisions and
// the log's, through set_identity), so the pipeline can attribute the person's events.
//
// Learning mode: capture() hands over the next face crops of a person, encoded, for enrolment.
//
// Thread: process() on the perception thread only; set_gallery, set_identity, user_of, capture,
// encode_image and stats from any thread.
#pragma once

#include <cstdint>
#include <future>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include "perception/frame.h"
#include "perception/identity/identity_types.h"  // no OpenCV: server/ includes this
#include "perception/presence.h"
#include "storage/events/status.h"

namespace hri {

struct IdentityStageOptions {
  bool enabled = false;         // the pipeline runs the stage only when asked (server/ asks)
  int crops = 3;                // face crops that make one decision
  double window_s = 2.0;        // ... gathered within this time of frame time; fewer: decide anyway
  double min_face_px = 24;      // smaller face boxes are not used
  double reappear_gap_s = 1.5;  // a new face track after the face was unseen this long is
                                // identified again (a track that flickers is not)
  // No decision until set_gallery has been called once (the server hands its enrolled people
  // over on a thread of its own after start: a person already in view is not called unknown
  // against the empty gallery meanwhile). The crops gathered wait with them.
  bool wait_for_gallery = false;
  IdentityOptions recogniser;
};

// A face as the log stores it (profile.face): the encoded template and the aligned crop as PNG.
struct StorableFace {
  std::string template_text;
  int template_version = 1;
  std::string png;
  double quality = 0;  // 0..1: the size of the crop against the recogniser's working size
};

// An uploaded image encoded by a recogniser of its own (enrolment without a camera): as
// IdentityStage::encode_image. Thread-safe; the recogniser is made once and kept.
Result<StorableFace> encode_upload(std::string_view bytes, const IdentityOptions& options = {});

class IdentityStage {
 public:
  static Result<std::unique_ptr<IdentityStage>> create(const IdentityStageOptions& options = {});
  ~IdentityStage();

  void set_gallery(std::vector<GalleryEntry> gallery);
  size_t gallery_templates() const;
  // Who the log says a person is (a confirmation by dialogue, an enrolment): "" forgets.
  void set_identity(const std::string& person_id, const std::string& user_id);
  // The user a person in view was identified as, "" when unknown.
  std::string user_of(const std::string& person_id) const;
  // The identified user when exactly one person is in view and identified (whose speech it is),
  // else "".
  std::string sole_user() const;

  // One frame: the events it causes (type, payload, occurred_at and user_id set).
  std::vector<Event> process(const Frame& frame, const std::map<std::string, PersonState>& people);

  // The next `count` usable face crops of `person_id` (or, when empty or not in view, of the only
  // person in view), encoded; NotFound when nobody is in view within timeout_s (frame time),
  // Unavailable when fewer crops came.
  std::future<Result<std::vector<StorableFace>>> capture(const std::string& person_id, int count,
                                                         double timeout_s);
  // An uploaded image (for POST /api/v1/users/{id}/faces): InvalidArgument when it is not an
  // image, NotFound when there is no face in it.
  Result<StorableFace> encode_image(std::string_view bytes) const;

  struct Stats {
    std::int64_t decisions = 0;
    std::int64_t crops = 0;
    std::int64_t refused_crops = 0;  // too small, or no face found in them
    double encode_ms = 0;            // mean per crop
  };
  Stats stats() const;

 private:
  struct Impl;
  explicit IdentityStage(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace hri
