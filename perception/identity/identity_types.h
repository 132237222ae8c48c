// The plain types of face identification (thesis 3.3), without OpenCV, so that server/ and the
// pipeline's header can name them: templates, the gallery, candidates and decisions, options.
// The recogniser, the feature and the decision rule are perception/identity/face_identity.h.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "storage/events/status.h"

namespace hri {

// What enrolment stores (as a personal event field).
struct FaceTemplate {
  int version = 1;            // bump when the feature changes; decode refuses others clearly
  std::vector<float> values;  // the feature; version 1: whole numbers 0..255 (bytes)
};
// Compact text: "hri-face-v<version>:" + base64 of the values as bytes (version 1: 7552 values,
// about 10 KB of text). Values are rounded and clamped to 0..255.
std::string encode_template(const FaceTemplate& t);
// InvalidArgument with a reason (not a template, another version, bad base64, wrong length).
Result<FaceTemplate> decode_template(std::string_view text);

struct GalleryEntry {
  std::string user_id;
  double height_m = 0;  // 0: unknown
  std::vector<FaceTemplate> templates;
};
struct IdentityCandidate {
  std::string user_id;
  double score = 0;     // 0..1, higher = more alike (1 - distance)
  double distance = 0;  // 0..1 (see the top of this file)
};
enum class IdentifiedBy { kFace, kFaceAndHeight, kAmbiguous, kUnknown };
std::string_view to_string(IdentifiedBy);  // "face", "face+height", "ambiguous", "unknown"
struct IdentityDecision {
  IdentifiedBy how = IdentifiedBy::kUnknown;
  std::string user_id;                        // empty unless kFace / kFaceAndHeight
  double score = 0;                           // the chosen (or best) candidate's score
  std::vector<IdentityCandidate> candidates;  // best first, one per user, at most 5
};
struct IdentityOptions {
  // Thresholds: the k = 5 fit of `hri eval identity --data ../shared/data/orl-faces` (seed 1),
  // chosen on the fit half of the people (best rank-1 with false accepts <= 5%), reported on the
  // other half (perception/README.md "Identification"); with the mirrored views and the
  // within-person whitening the median of the 10 splits' fits is 0.3256, so 0.3262 stays.
  // accept_distance / ambiguity_margin apply to distances in the gallery's learned space (see
  // learn_min_people below), the plain_ ones to Hellinger distances (smaller galleries).
  double accept_distance = 0.3262;  // open set: a best distance above this -> unknown
  double ambiguity_margin = 0.0;    // best two users closer than this -> height cue, else ambiguous
  double plain_accept_distance = 0.526;  // the same for Hellinger distances
  double plain_ambiguity_margin = 0.02;
  // The gallery's whitened PCA (learned at set_gallery time from the enrolled templates): with at
  // least this many templates and people, two templates per person on average; else Hellinger.
  // Its distances (z-normalised over the enrolled people) depend on the gallery's size: the
  // thresholds above were fitted with 30 people enrolled and do not transfer to a handful
  // (15 ORL people: half the right answers rejected), so smaller galleries stay with Hellinger.
  int learn_min_templates = 20;
  int learn_min_people = 25;
  double learn_keep = 0.6;    // fraction of the n - 1 components kept (largest first)
  int learn_skip = 2;         // leading components dropped (lighting, pose)
  double whiten_power = 1.0;  // components scaled by variance^(-power / 2)
  // Each enrolled template is matched in its mirrored form too (computed from the template, so
  // stored templates are unchanged): a second view of the face for the match and for learning.
  bool mirror_gallery = true;
  // Within-person whitening of the learned space (face_identity.cpp whiten_within_person): the
  // shrinkage towards the identity, 0..1; 0 leaves it out.
  double within_person_whitening = 0.15;
  double height_tolerance_m = 0.06;  // the height cue decides only when one candidate's height is
                                     // within this and the other's is not
  // Warp by the detected eyes (true) or by the frontal face cascade's box in the crop (false).
  // Off by default: on ORL (hri eval identity, seed 1) the eye cascades' misplaced eyes cost more
  // than alignment gains (k = 5 report half closed-set rank-1 0.911 with, 0.956 without).
  bool align_by_eyes = false;
  std::string cascade_dir = "";  // "": opencv-data's /usr/share/opencv4/haarcascades
};
}  // namespace hri
