// Pointing directions and their occurrence (thesis 5.2-5.3, 5.5; issue "Pointing"): the pieces
// the pointing stage is built of, each testable on its own.
//   - the forearm's points around the tracked hand (5.1-5.2), jump-edge filtered (2.6);
//   - the principal axis of a point cloud by PCA (the covariance's SVD), inside RANSAC
//     (Figure 5-4), with the first-to-second eigenvalue ratio that rejects clouds with no
//     elongation, and the sign fixed by the face-to-hand vector;
//   - the meaningful and stable rules (5.3): per-frame vectors are median-filtered, grouped
//     while within group_deg of the group's mean, and a group held at least min_hold_s that
//     ends (the direction leaves it, the hand drops, the track is lost) is one gesture;
//   - its quality (5.5) and where its ray meets the floor.
// All coordinates are the room frame (metres, z up, floor z = 0) unless a name says camera.
//
// Thread: pure functions may be called from any thread; a StableGrouper belongs to one thread.
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include "perception/frame.h"
#include "storage/events/pointing_events.h"
#include "storage/events/status.h"

namespace hri {

// --- Principal axis (5.2.2) ---------------------------------------------------------------------

struct LineFit {
  Vec3 centroid;                // mean of the points used, same frame as the input
  Vec3 direction;               // unit principal axis e_1 (sign arbitrary until fixed)
  double eigen[3] = {0, 0, 0};  // covariance eigenvalues, largest first, m²
  int inliers = 0;              // points within the inlier distance (RANSAC; PCA: all)
  double eigen_ratio() const {  // λ1 / λ2 (infinite for a perfect line)
    return eigen[1] > 0 ? eigen[0] / eigen[1] : 1e12;
  }
};

// PCA of all `points`: the covariance's eigenvectors by SVD. InvalidArgument with fewer than 3.
Result<LineFit> fit_line_pca(const std::vector<Vec3>& points);

struct RansacOptions {
  int iterations = 40;      // models tried
  int sample = 5;           // points per model (PCA of a random subset, as 5.2.2 does)
  double inlier_m = 0.035;  // a point within this of the model's line fits (about a forearm's
                            // radius: the cloud is the arm's visible surface)
  std::uint64_t seed = 1;   // the subsets are drawn from std::mt19937_64(seed)
};

// RANSAC over PCA models (5.2.2): the model with the most inliers wins and the result is the
// PCA of its inliers (inliers counted against that final line). InvalidArgument with fewer than
// max(3, sample) points.
Result<LineFit> fit_line_ransac(const std::vector<Vec3>& points, const RansacOptions& options);

// The sign fix of 5.2.2: `direction` negated when it points from the hand towards the face
// (V_face-hand · e_1 < 0).
Vec3 fix_sign(Vec3 direction, Vec3 face, Vec3 hand);

// --- Forearm points (5.1, 5.2) ------------------------------------------------------------------

struct ForearmOptions {
  double tz_factor = 0.6;  // 5.2: T_z = 0.6 |P_face.z − P_hand.z| (camera depth)
  double tz_min_m = 0.2;   // 5.1: |P.z − P_hand.z| < max(T_z, 0.2)
  double tx_m = 0.30;      // 5.1's T_x, T_y: a forearm (0.26 m) and the hand around the palm
  double ty_m = 0.30;
  int stride_px = 2;          // every stride-th pixel in u and v (cost; ~1 cm at 2.5 m)
  double jump_edge_deg = 85;  // 2.6 in the window (imaging.h's threshold); 0 = off
  int min_points = 30;        // fewer points: no forearm this frame
};

// The 3D points (camera coordinates) of the frame's depth that 5.1 keeps around the hand, with
// jump-edge points removed. `hand_cam`, `face_cam`: camera coordinates.
std::vector<Vec3> forearm_points(const Frame& frame, Vec3 hand_cam, Vec3 face_cam,
                                 const ForearmOptions& options);

// --- Occurrence (5.3) and quality (5.5) ---------------------------------------------------------

struct StabilityOptions {
  double meaningful_deg = 30;  // angle to the body's vertical axis (down) above this: aimed
  double group_deg = 3;        // a vector within this of the group's mean joins it
  double min_hold_s = 1.0;     // a finished group held this long is a gesture
  int median_window = 5;       // per-frame vectors → component-wise median of the last n
  double max_gap_s = 0.15;     // frames without a vector (a rejected cloud, a hand lost for a
                               // frame) up to this long do not end a group; longer ones do
  // Excursions (ours, not the thesis's): filtered vectors more than group_deg from the group's
  // mean for at most this long, followed by one within it again, are dropped and the group goes
  // on (hand-tracker jitter broke 1 s holds into pieces shorter than 1 s); an excursion that
  // lasts longer ends the group at its last member, and the excursion's trailing vectors within
  // group_deg of its last one start the next group. 0 = off (every excursion ends the group).
  double excursion_s = 0;
  // 5.5: q = w1 min(d / MAX_D, 1) + w2 min(MIN_v / v, 1). The thesis gives the weights, not
  // MAX_D or MIN_v. MAX_D = 2 s: the thesis's holds and the protocol's run 0.7-3 s, so a
  // deliberate 2 s hold is full weight. MIN_v = (0.5°)² rad² = 7.6e-5: the spread of a group
  // can be at most 3° by construction and a steady hand in the simulator's Kinect noise gives
  // ~0.5-1.5° (measured: the eval prints the variances), so only the steadiest reach 1.
  double w_duration = 0.8, w_variance = 0.2;
  double max_duration_s = 2.0;        // MAX_D
  double min_variance_rad2 = 7.6e-5;  // MIN_v
};

// 5.5 with the options' weights, MAX_D and MIN_v (v = 0 gives the full variance term).
double pointing_quality(double duration_s, double variance_rad2, const StabilityOptions& o);

// Where the ray from `origin` along `direction` meets the floor z = 0; none when it does not
// go down (direction.z >= 0) or the origin is below the floor.
std::optional<FloorSpot> floor_spot(Vec3 origin, Vec3 direction);

// The angle (degrees) between two directions (either need not be unit; 0 for a zero vector).
double angle_deg(Vec3 a, Vec3 b);

// One finished, stable, meaningful group.
struct StableGroup {
  Vec3 direction;         // unit mean of the group's vectors
  Vec3 origin;            // mean hand position over the group
  Vec3 eye;               // mean eye / face position over the group
  double duration_s = 0;  // last − first frame time of the group
  double variance = 0;    // mean squared angle to the mean direction, rad²
  int vectors = 0;        // frames in the group
  std::int64_t first_us = 0, last_us = 0;
};

// The meaningful and stable rules over one stream of per-frame vectors (one person, hand and
// method): push() each frame's vector (or none when the method gave none: the hand is lost or
// the cloud was rejected); a group that ends and was held long enough comes back.
class StableGrouper {
 public:
  explicit StableGrouper(const StabilityOptions& options = {}) : options_(options) {}
  // `t_us` frame time; `direction` the method's vector (any length), none = no vector.
  std::optional<StableGroup> push(std::int64_t t_us, std::optional<Vec3> direction, Vec3 origin,
                                  Vec3 eye);
  // The stream ended (track lost, source ended): the open group, when long enough.
  std::optional<StableGroup> finish();

 private:
  std::optional<StableGroup> close();
  void add(std::int64_t t_us, Vec3 f, Vec3 origin, Vec3 eye);
  StabilityOptions options_;
  std::vector<Vec3> window_;  // the last median_window unit vectors
  // The open group: running sums of unit vectors, origins and eyes.
  Vec3 sum_dir_, sum_origin_, sum_eye_;
  std::vector<Vec3> members_;  // the group's filtered vectors (for the variance)
  std::int64_t first_us_ = 0, last_us_ = 0;
  std::int64_t last_vector_us_ = 0;  // last frame with a vector
  struct Pending {
    std::int64_t t_us;
    Vec3 f, origin, eye;
  };
  std::vector<Pending> excursion_;  // filtered vectors outside the open group, oldest first
};

}  // namespace hri
