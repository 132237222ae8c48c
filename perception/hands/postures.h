// Static hand postures by chamfer matching (thesis 4.4; the PRS of 6.5).
//
// Pipeline, per hand and frame (PostureRecognizer::recognize):
//  1. Segment (4.4.1): in a square window of side window_m (metres, turned into pixels at the
//     hand's depth: window_m * fx / depth_m) centred on the hand pixel, the pixels whose depth lies
//     in [d_h - depth_front_m, d_h + depth_behind_m]; the 8-connected component holding the hand
//     pixel (or the in-band pixel nearest to it, within seed_radius_m); opened (erode, then
//     dilate) with a (2 morph_px + 1)^2 square; the component of the seed again.
//  2. Forearm (4.4.1): PCA of the region's pixel coordinates. When λ1/λ2 >= elongation_ratio the
//     region is taken to hold the forearm too, and a two-component GMM is fitted by EM (4.14-4.18),
//     initialised as 4.19-4.21 with the thesis's unit eigenvector scaled to one standard deviation
//     along it: μ1,2 = μ ± sqrt(λ1) v1 (a 1 px offset would start both components on top of
//     each other). EM stops when no mean moves more than em_tolerance_px or after
//     em_max_iterations. The hand is the component farther from where the arm enters: the mean of
//     the region's pixels on the window's border (the arm leaves the window; the hand does not).
//     With no border pixels the component nearer the camera (smaller mean depth) is the hand. The
//     hand's pixels are those whose posterior for it is >= 0.5, largest 8-connected part.
//  3. Rectify (4.4.2): the angle of the hand's first eigenvector from the image's x axis; within
//     ±45° of horizontal the hand is rotated to exactly horizontal, else to exactly vertical (the
//     residual rotation is at most 45°, so "fingers up" stays up, left stays left). Addition: an
//     axis within alternate_margin_deg (15°) of ±45° also gives the other rectification
//     (PostureShape::alt_edges) and a template's score is the better of the two (NTU: a tilted
//     spread hand went horizontal for one subject and vertical for another).
//  4. Shape (4.4.3): the rotated mask's bounding box is scaled, keeping its aspect ratio, to fit
//     kPostureWidth x kPostureHeight (96 x 128) and centred there; the edges are the mask's
//     contour (mask pixels with a 4-neighbour outside the mask or on the image border).
//  5. Match: the 3-4 distance transform (4.22) of the query and of every template (templates'
//     once, in set_templates); bilateral RMS chamfer score 4.24 (DT in pixel units: 3-4 values
//     divided by 3); PRS 6.5 = min(score) / score_i. Best = smallest score. Additions (each
//     measured on NTU, fitted by leave-one-subject-out inside P1-P2, reported on P3-P4 with
//     templates of P1-P2; figures in perception/README.md): (a) alignment search: for the 15
//     templates with the best plain score, the bilateral score is minimised over a similarity
//     transform of the query (±8 px, ±20%, ±20°) by moving edge points against the precomputed
//     DTs; (b) oriented chamfer: edge pixels in 4 orientation channels, a distance is to the
//     nearest edge of the same channel (or a neighbouring one + 4 px). Fit / test accuracy:
//     plain 0.740 / 0.765; + alignment 0.835 / 0.875; + the other rectification 0.850 / 0.890;
//     + oriented 0.880 / 0.895. Tried and not kept (fit accuracy): k-nearest-template voting
//     (k 3-7, PRS weights: 0.715-0.735) and mean of the best m per class (0.705-0.750), both
//     without alignment; DT truncation at 3-8 px (0.59-0.66); a wrist cut at the narrowest
//     slice across the axis (0.850-0.880); a filled-silhouette term (silhouette_weight 0.25-2:
//     0.865-0.880); a palm cut at the inscribed circle (palm_cut 1.0-2.5: 0.845-0.875); skin ∧
//     depth band with the bundled skin model (0.06-0.23: it calls NTU hands non-skin); fewer
//     aligned candidates (6-12: 0.850-0.875). The silhouette term and palm cut stay as options,
//     off.
//  6. Stability (4.4.4): the best name must repeat in stable_frames consecutive frames (default 4)
//     before the result is stable; a frame without a hand resets the count.
//
// Templates: generic ones (owner kGenericOwner, the embedded perception/models/
// postures_generic.json) and any person's own (owner = person id). With set_person(p) the
// recogniser matches p's templates plus every generic template whose name p has none of
// (thesis 4.4.4: the person's set includes the generic set minus the names they defined).
//
// Template JSON (the payload a profile.postures event carries):
//   one template: {"name": "five", "variant": "a", "owner": "generic", "width": 96, "height": 128,
//                  "edges": BASE64}
//   edges: width*height bits, row-major from the top-left, 8 pixels per byte, the first pixel in
//   the byte's most significant bit (1 = edge), the last byte zero-padded; standard base64 with
//   '=' padding. 96*128 bits = 1,536 bytes = 2,048 base64 characters.
//   a set: {"format": "hri.posture_templates.v1", "templates": [ ... ], "provenance": {...}}, or
//   a bare array of templates.
//
// Thread: a PostureRecognizer is used by one thread (one per hand). The free functions only read
// their arguments; generic_posture_templates() parses once and may be called from any thread.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "perception/frame.h"
#include "storage/events/status.h"

namespace hri {

inline constexpr int kPostureWidth = 96;    // template and query shape size, pixels
inline constexpr int kPostureHeight = 128;  //
inline constexpr const char* kGenericOwner = "generic";

// The generic names (thesis Figure 4-8 plus the common extras); "stop" has variants a and b.
inline const std::vector<std::string> kGenericPostureNames = {
    "one",        "two",  "three",     "four",    "five",      "turn_left",
    "turn_right", "stop", "thumbs_up", "victory", "open_hand", "fist"};

struct PostureTemplate {
  std::string name;                 // "five"
  std::string variant;              // "a", "b" or ""
  std::string owner;                // kGenericOwner or a person id
  std::vector<std::uint8_t> edges;  // kPostureWidth*kPostureHeight, 0/1, row-major
};

// InvalidArgument (naming the field) for a missing or mistyped field, an empty name, a size other
// than 96x128 or edges that do not decode to that many bits.
Result<PostureTemplate> posture_template_from_json(const nlohmann::json& j);
nlohmann::json to_json(const PostureTemplate& t);
// A set (object with "templates") or a bare array. A non-empty `owner` replaces every template's
// owner (a person's profile event names the person once); else each keeps its own (default
// generic). InvalidArgument names the template index.
Result<std::vector<PostureTemplate>> parse_posture_templates(std::string_view json_text,
                                                             const std::string& owner);
// The set file's text: {"format", "templates", "provenance"}.
std::string posture_templates_to_json(const std::vector<PostureTemplate>& templates,
                                      const nlohmann::json& provenance = nlohmann::json::object());
// The embedded generic set (perception/models/postures_generic.json), parsed once; empty when the
// build has none (the error is logged by generic_posture_templates_status()).
const std::vector<PostureTemplate>& generic_posture_templates();
Status generic_posture_templates_status();

struct PostureOptions {
  // Segmentation band around the hand's depth d_h, metres (Δd1, Δd2 of 4.4.1). d_h is the hand's
  // nearest surface (the depth detector's d_min) or the palm (the tracker): 5 cm in front covers
  // fingers pointing at the camera. Δd2 = 8 cm and window_m were chosen on NTU subjects P1-P2
  // (leave-one-subject-out accuracy, Δd2 in 0.05..0.16, window 0.28..0.40); deeper bands take in
  // more forearm.
  double depth_front_m = 0.05;
  double depth_behind_m = 0.08;
  double window_m = 0.34;       // side of the search window at the hand's depth, metres
  double seed_radius_m = 0.03;  // how far from the hand pixel an in-band pixel is looked for
  int morph_px = 1;             // erode + dilate with a (2k+1)^2 square
  int min_pixels = 60;          // smaller regions: no hand
  // PCA elongation: λ1/λ2 at or above this means the forearm is in the region. λ1/λ2 is the
  // square of a shape's length/width ratio: a spread hand ~1.5-2.5, a hand with 10+ cm of forearm
  // 3 and more (a hand with the fingers together can reach 3-4 too; EM then splits fingers from
  // palm). On NTU P1-P2, 2.0-4.0 gave 0.64-0.66 leave-one-subject-out, never removing 0.60.
  double elongation_ratio = 3.0;
  // Palm cut (a palm detector, tried before PCA/EM): the palm centre is the maximum of the
  // region's Euclidean distance transform (the centre of the largest inscribed circle, radius r);
  // pixels farther than palm_cut * r beyond it towards where the arm enters (the region's pixels
  // on the window border) are dropped. 0: off.
  double palm_cut = 0;
  bool palm_cut_skips_em = true;  // after a palm cut, no EM forearm removal
  int em_max_iterations = 60;
  double em_tolerance_px = 0.05;
  int em_max_points = 800;  // EM fits on a regular subsample of at most this many pixels
  bool rectify = true;      // false: keep the orientation as seen
  // Below this λ1/λ2 the hand's axis is too ill-defined to rectify by (a spread hand is nearly
  // round: its first axis flips between horizontal and vertical from frame to frame), so the
  // shape is kept as seen.
  double rectify_min_elongation = 1.0;
  // When the hand's axis is within this many degrees of ±45°, the other rectification (horizontal
  // instead of vertical or back) is made too and each template's score is the better of the two:
  // a tilted spread hand's axis falls on either side of 45° from frame to frame and person to
  // person. 0: off (the thesis's single rectification).
  double alternate_margin_deg = 15;

  // Matching (step 5). Alignment search: each template's bilateral chamfer is minimised over a
  // similarity transform of the query (shift up to align_shift_px in x and y, scale 1 ±
  // align_scale, rotation ± align_rotation_deg about the shape's centre); the query's edge points
  // move against the template's DT and the template's points by the inverse transform against
  // the query's DT, so no DT is recomputed. Coordinate descent from the identity with steps
  // halved three times. Only the align_candidates templates with the best unaligned score are
  // searched (0: alignment off).
  int align_candidates = 15;
  double align_shift_px = 8;
  double align_scale = 0.2;
  double align_rotation_deg = 20;
  int align_stride = 2;  // the search scores every align_stride-th edge point
  // Oriented chamfer: 0 = plain; else each edge pixel's orientation (the structure tensor of the
  // edge image) picks one of this many channels, and a distance is to the nearest edge of the
  // same channel, or of a neighbouring one plus orientation_penalty_px.
  int orientation_channels = 4;
  double orientation_penalty_px = 4;
  // Filled-silhouette term: each template's score becomes chamfer + silhouette_weight * S, with
  // S the symmetric mean distance (pixels of the 96x128 shape, 3-4 DT / 3) of one shape's filled
  // silhouette pixels (every silhouette_stride-th in x and y) to the other's silhouette, taken at
  // the transform the alignment search ended at (the identity for unsearched templates). The
  // silhouette is the contour filled (every pixel not reachable from the shape's border without
  // crossing an edge), so the template format keeps only edges. 0: off.
  double silhouette_weight = 0;
  int silhouette_stride = 2;
  int stable_frames = 4;  // consecutive equal results before stable
  // A person's own template's score is multiplied by this (the score reported too): shown by
  // their own hand, it wins a near tie against a drawn generic one. A fist taught as someone's
  // "stop" (hands_stage_test "AFistTaughtLiveAsSomeonesStopIsTheirStop") read as the generic
  // `fist` in 1 of 10 reports at 1.0, in none at 0.85. 1: off.
  double own_preference = 0.85;
};

struct HandObservation {
  double u_px = 0, v_px = 0;  // a pixel on the hand
  double depth_m = 0;         // the hand's depth d_h, metres
};

// The normalised shape of one hand (steps 1-4).
struct PostureShape {
  std::vector<std::uint8_t> edges;  // kPostureWidth*kPostureHeight, 0/1
  int pixels = 0;                   // pixels of the hand after forearm removal
  double elongation = 0;            // λ1/λ2 of the segmented region (before removal)
  bool forearm_removed = false;
  double angle_deg = 0;     // the hand's first eigenvector from +x (image, v down), -90..90
  double rotation_deg = 0;  // the rectifying rotation applied
  bool vertical = true;     // rectified to vertical (else horizontal)
  // The other rectification, when the axis was within alternate_margin_deg of ±45° (else empty).
  std::vector<std::uint8_t> alt_edges;
};

// Steps 1-4 on a frame. found=false (an OK result with empty edges) when the region has fewer
// than min_pixels; InvalidArgument when the frame's depth or colour has the wrong size, the hand
// pixel is outside the frame, or depth_m is not positive and finite.
struct PostureShapeResult {
  bool found = false;
  PostureShape shape;
};
Result<PostureShapeResult> extract_posture_shape(const Frame& frame, const HandObservation& hand,
                                                 const PostureOptions& options = {});
// Steps 2-4 on a ready mask (width*height, non-zero = hand; e.g. skin segmentation). The arm's
// entry is the mask's pixels on the image border. Same found / InvalidArgument rules.
Result<PostureShapeResult> posture_shape_from_mask(const std::vector<std::uint8_t>& mask, int width,
                                                   int height, const PostureOptions& options = {});

struct PostureScore {
  std::string name, variant, owner;
  double score = 0;  // bilateral RMS chamfer distance 4.24, pixels of the 96x128 shape
  double prs = 0;    // 6.5: min(score) / score, 1 for the best
};

struct PostureResult {
  bool hand_found = false;
  std::string name, variant, owner;  // best template; empty without a hand
  std::vector<PostureScore> scores;  // every template matched, best first
  int stable_frames = 0;             // consecutive frames with this name (this one included)
  bool stable = false;               // stable_frames >= options.stable_frames
  bool forearm_removed = false;
  double angle_deg = 0;  // as PostureShape
};

// One per hand; one thread calls it.
class PostureRecognizer {
 public:
  explicit PostureRecognizer(PostureOptions options = {});
  // Replaces the templates (generic and personal together). InvalidArgument, naming the index,
  // for an empty name or edges not 96*128 values; the previous set is kept then.
  Status set_templates(std::vector<PostureTemplate> templates);
  // Whose templates apply ("" or kGenericOwner: the generic set only). Resets stability.
  void set_person(const std::string& owner);
  // FailedPrecondition-like InvalidArgument when no template applies; otherwise as
  // extract_posture_shape. A frame without a hand gives hand_found=false and resets stability.
  Result<PostureResult> recognize(const Frame& frame, const HandObservation& hand);
  // Step 5-6 on a shape made elsewhere (posture_shape_from_mask).
  Result<PostureResult> recognize_shape(const PostureShape& shape);
  void reset();  // clears the stability counter
  const PostureOptions& options() const { return options_; }
  std::size_t template_count() const { return templates_.size(); }

 private:
  // A shape ready for matching.
  struct Features {
    std::vector<std::uint16_t> dt;                       // 3-4 distance transform of all edges
    std::vector<float> x, y;                             // edge pixels
    std::vector<std::uint8_t> channel;                   // orientation channel per edge pixel
    std::vector<std::vector<std::uint16_t>> channel_dt;  // per channel (orientation_channels)
    std::vector<std::uint16_t> fill_dt;                  // 3-4 DT to the filled silhouette
    std::vector<float> fx, fy;                           // silhouette pixels on a stride grid
  };
  struct Prepared {
    PostureTemplate t;
    Features f;
  };
  Features features(const std::vector<std::uint8_t>& edges) const;
  double directed(const Features& a, const Features& b, const double m[6], int stride) const;
  double directed_fill(const Features& a, const Features& b, const double m[6]) const;
  double score(const Features& q, const Features& t, bool search) const;
  PostureResult no_hand();
  PostureOptions options_;
  std::vector<Prepared> templates_;
  std::vector<std::size_t> active_;  // indices into templates_ for person_
  std::string person_;
  std::string last_name_;
  int count_ = 0;
};

// A template from one frame (steps 1-4). InvalidArgument as extract_posture_shape, and NotFound
// when no hand region is found at the pixel.
Result<PostureTemplate> make_posture_template(const Frame& frame, const HandObservation& hand,
                                              const std::string& name, const std::string& variant,
                                              const std::string& owner,
                                              const PostureOptions& options = {});
// From several shapes of one posture: the medoid (smallest summed bilateral chamfer score to the
// others). InvalidArgument when `shapes` is empty or a shape has the wrong size.
Result<PostureTemplate> medoid_posture_template(
    const std::vector<std::vector<std::uint8_t>>& shapes, const std::string& name,
    const std::string& variant, const std::string& owner);

// ---- Building blocks (exposed for tests and benchmarks) ----

// 3-4 distance transform of equation 4.22 run to convergence: 0 on edge pixels (non-zero
// values), otherwise min over the 8 neighbours of their value + 3 (edge-adjacent) or + 4
// (diagonal). Computed by Borgefors' two raster passes, which reach the same fixed point. With
// no edge pixel every value is kDtInfinity.
inline constexpr std::uint16_t kDtInfinity = 65535;
std::vector<std::uint16_t> distance_transform_34(const std::vector<std::uint8_t>& edges, int width,
                                                 int height);
// The region a closed contour bounds: 1 on the edges and on every pixel not 4-connected to the
// image border through non-edge pixels (the mask the contour was taken from, holes filled).
std::vector<std::uint8_t> fill_contour(const std::vector<std::uint8_t>& edges, int width,
                                       int height);
// 4.23: sqrt(mean over A's edge pixels of (DT_B / 3)^2); an empty A scores kDtInfinity / 3.
double chamfer_rms(const std::vector<std::uint8_t>& edges_a,
                   const std::vector<std::uint16_t>& dt_b);
// 4.24: chamfer_rms(A, DT_B) + chamfer_rms(B, DT_A) for two 0/1 images of one size.
double bilateral_chamfer(const std::vector<std::uint8_t>& a, const std::vector<std::uint8_t>& b,
                         int width, int height);

struct Gaussian2 {
  double weight = 0;          // π_k
  double mean[2] = {0, 0};    // pixels (x, y)
  double cov[3] = {0, 0, 0};  // xx, xy, yy, pixels^2
};
struct TwoGaussianFit {
  Gaussian2 g[2];
  int iterations = 0;
  bool converged = false;
};
// EM for two 2-D Gaussians (4.14-4.21) over points (x, y interleaved). InvalidArgument with fewer
// than 4 points or when the points are collinear (no second eigen-direction).
Result<TwoGaussianFit> fit_two_gaussians(const std::vector<double>& xy, int max_iterations = 60,
                                         double tolerance = 0.05);

struct PrincipalAxes {
  double mean[2] = {0, 0};
  double lambda1 = 0, lambda2 = 0;  // eigenvalues, lambda1 >= lambda2, pixels^2
  double v1[2] = {1, 0};            // unit eigenvector of lambda1
  double angle_deg = 0;             // of v1 from +x, folded into (-90, 90]
  double elongation() const { return lambda2 > 1e-12 ? lambda1 / lambda2 : 1e12; }
};
// PCA of the non-zero pixels of a mask (width*height). InvalidArgument when empty.
Result<PrincipalAxes> principal_axes(const std::vector<std::uint8_t>& mask, int width, int height);

}  // namespace hri
