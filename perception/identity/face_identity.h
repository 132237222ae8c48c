// Face identification (thesis 3.3; issue 8 "People", the recogniser): a face crop becomes a
// template, templates are matched against every enrolled person's, and an open-set decision says
// who it is, that nobody known is there, or that two people are too alike to tell, in which case
// the measured height may decide.
//
// The feature (template version 1), per crop:
//   align      the eyes (opencv-data's haarcascade_eye, in the upper part of the crop) are moved by
//              a similarity transform to fixed points (24, 38), (48, 38) of a 72 x 88 grey image;
//              without a plausible pair, the frontal face cascade's box in the crop (or the crop
//              itself when none is found) is mapped as a face detector's box would be
//   light      Tan-Triggs normalisation: gamma 0.2, difference of Gaussians (sigma 1 and 2),
//              two-stage contrast equalisation (alpha 0.1, tau 10)
//   describe   uniform LBP(8, 1) and LBP(8, 2) histograms (59 bins) on an 8 x 8 grid of cells,
//              square-rooted (Hellinger) and quantised to bytes (values 0..255)
// Distance between two templates: Euclidean distance of the square-rooted histograms (so the
// Hellinger distance, summed over cells), scaled to 0..1 (kDistanceScale in the .cpp); a person's
// distance is the smallest over their templates and the probe's. Every enrolled template is
// matched in its mirrored form as well (mirror_template; IdentityOptions::mirror_gallery). With a
// large enough gallery (IdentityOptions::learn_min_people ...) set_gallery learns the gallery's
// whitened PCA instead, then whitens the scatter of each person's templates about their mean
// (within_person_whitening): the cosine distance there, (1 - cos) / 2, z-normalised over the
// enrolled people's distances to the probe (0.5 + z / 20, clamped), with the accept_distance /
// ambiguity_margin thresholds; the Hellinger distance uses the plain_ ones.
//
// Decision (identify): d1 / d2 = the best and second-best person's distances.
//   d1 > accept distance                         -> kUnknown
//   d2 - d1 < ambiguity margin (or one person)   -> the height cue when the probe's height and
//                                                   both candidates' heights are known and
//                                                   exactly one is within height_tolerance_m
//                                                   (kFaceAndHeight), else kAmbiguous
//   otherwise                                    -> kFace
// score = 1 - distance (clamped to 0..1).
#pragma once

#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "perception/identity/identity_types.h"
#include "storage/events/status.h"

namespace hri {

struct EncodedFace {
  FaceTemplate face;
  cv::Mat aligned;          // normalised grey crop that was encoded (CV_8U, 72 x 88)
  cv::Rect box;             // where the face was in the input
  bool eyes_found = false;  // the eye cascades found a plausible pair; they are searched only
                            // when IdentityOptions::align_by_eyes (to align) or by
                            // encode_image's tight-crop check, else false
};

// The template the mirrored face would give, computed from the template (no image needed):
// LBP bins and cell columns permuted. Its own inverse. Another version or length: unchanged.
FaceTemplate mirror_template(const FaceTemplate& t);

// Thread: call set_gallery from one thread at a time; the const methods are safe to call
// concurrently, also while set_gallery learns a new gallery (they use the gallery that was current
// when they started; learning 50 people takes seconds: tests/bench bench_identity). The cascades
// are shared behind a mutex.
class FaceIdentifier {
 public:
  // NotFound when the cascades are missing from cascade_dir.
  static Result<std::unique_ptr<FaceIdentifier>> create(const IdentityOptions& o = {});
  ~FaceIdentifier();
  FaceIdentifier(const FaceIdentifier&) = delete;
  FaceIdentifier& operator=(const FaceIdentifier&) = delete;

  // A face crop (BGR or grey: roughly a face detector's box, or a whole face photo such as ORL's):
  // aligned (by the face box, or by the eyes: align_by_eyes), light-normalised, encoded.
  // InvalidArgument for an empty or tiny (< 24 px) crop.
  Result<EncodedFace> encode_crop(const cv::Mat& crop) const;
  // Uploaded image bytes (PNG, JPEG or binary PNM; vision/image_io.h): InvalidArgument "not an
  // image (…)" when they do not decode; NotFound "no face in the image" when the frontal face
  // cascade finds no face and the image is not itself a face crop (at most 400 px on a side, aspect
  // 0.6..1.2 width/height, where both eyes are found). The template of the largest face.
  Result<EncodedFace> encode_image(std::string_view bytes) const;
  // The people to match against (every enrolled person's templates, each tagged with its owner);
  // replaces the previous gallery once the new one is learned. Templates of another version or
  // length are left out.
  void set_gallery(std::vector<GalleryEntry> gallery);
  size_t gallery_size() const;  // templates enrolled (not counting their mirrored views)
  // Whether the gallery's whitened PCA was learned (distances in its space), or not (Hellinger).
  bool gallery_learned() const;
  // Identify one person from one or more templates of the same face track, with their measured
  // height (0: unknown): open-set decision + the height cue when the best scores are close
  // (thesis 3.3). An empty probe or gallery -> kUnknown with no candidates.
  IdentityDecision identify(const std::vector<FaceTemplate>& probe, double height_m) const;

  const IdentityOptions& options() const;

 private:
  struct Impl;
  explicit FaceIdentifier(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace hri
