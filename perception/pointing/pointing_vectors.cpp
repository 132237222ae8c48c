#include "perception/pointing/pointing_vectors.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "perception/imaging.h"

namespace hri {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kRad = kPi / 180.0;

Vec3 unit(Vec3 v) {
  const double n = norm(v);
  return n > 0 ? (1.0 / n) * v : Vec3{};
}

// PCA of points[idx] (all when idx is empty): covariance → SVD (5.2.2).
LineFit pca(const std::vector<Vec3>& points, const std::vector<int>& idx) {
  const int n = idx.empty() ? static_cast<int>(points.size()) : static_cast<int>(idx.size());
  auto at = [&](int i) -> const Vec3& { return idx.empty() ? points[i] : points[idx[i]]; };
  Vec3 c{};
  for (int i = 0; i < n; ++i) c = c + at(i);
  c = (1.0 / n) * c;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (int i = 0; i < n; ++i) {
    const Vec3 d = at(i) - c;
    const Eigen::Vector3d e(d.x, d.y, d.z);
    cov += e * e.transpose();
  }
  cov /= n;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(cov, Eigen::ComputeFullU);
  const Eigen::Vector3d s = svd.singularValues();  // descending; = eigenvalues (cov is PSD)
  const Eigen::Vector3d e1 = svd.matrixU().col(0);
  LineFit f;
  f.centroid = c;
  f.direction = unit(Vec3{e1.x(), e1.y(), e1.z()});
  for (int k = 0; k < 3; ++k) f.eigen[k] = s[k];
  f.inliers = n;
  return f;
}

double line_distance(const Vec3& p, const LineFit& f) {
  const Vec3 d = p - f.centroid;
  const double along = dot(d, f.direction);
  return std::sqrt(std::max(0.0, dot(d, d) - along * along));
}

}  // namespace

double angle_deg(Vec3 a, Vec3 b) {
  const double na = norm(a), nb = norm(b);
  if (na <= 0 || nb <= 0) return 0;
  return std::acos(std::clamp(dot(a, b) / (na * nb), -1.0, 1.0)) / kRad;
}

Result<LineFit> fit_line_pca(const std::vector<Vec3>& points) {
  if (points.size() < 3)
    return Status::InvalidArgument("PCA needs at least 3 points, got " +
                                   std::to_string(points.size()));
  return pca(points, {});
}

Result<LineFit> fit_line_ransac(const std::vector<Vec3>& points, const RansacOptions& o) {
  const int n = static_cast<int>(points.size());
  const int k = std::max(3, o.sample);
  if (n < k)
    return Status::InvalidArgument("RANSAC needs at least " + std::to_string(k) + " points, got " +
                                   std::to_string(n));
  std::mt19937_64 rng(o.seed);
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::vector<int> sample(k), best_inliers, inliers;
  for (int it = 0; it < std::max(1, o.iterations); ++it) {
    // k distinct points (partial Fisher-Yates).
    for (int i = 0; i < k; ++i) {
      std::uniform_int_distribution<int> pick(i, n - 1);
      std::swap(order[i], order[pick(rng)]);
      sample[i] = order[i];
    }
    const LineFit model = pca(points, sample);
    if (model.eigen[0] <= 0) continue;  // coincident sample
    inliers.clear();
    for (int i = 0; i < n; ++i)
      if (line_distance(points[i], model) < o.inlier_m) inliers.push_back(i);
    if (inliers.size() > best_inliers.size()) best_inliers.swap(inliers);
  }
  if (best_inliers.size() < 3) return pca(points, {});  // no model fits: the plain PCA
  LineFit f = pca(points, best_inliers);
  f.inliers = 0;
  for (const Vec3& p : points) f.inliers += line_distance(p, f) < o.inlier_m;
  return f;
}

Vec3 fix_sign(Vec3 direction, Vec3 face, Vec3 hand) {
  return dot(hand - face, direction) < 0 ? -1.0 * direction : direction;
}

std::vector<Vec3> forearm_points(const Frame& frame, Vec3 hand_cam, Vec3 face_cam,
                                 const ForearmOptions& o) {
  std::vector<Vec3> out;
  const CameraModel& cam = frame.camera;
  if (hand_cam.z <= 0.1 ||
      frame.depth_mm.size() != static_cast<std::size_t>(cam.width) * cam.height)
    return out;
  const double dz = std::max(o.tz_factor * std::abs(face_cam.z - hand_cam.z), o.tz_min_m);
  // The box of 5.1 projected: its widest extent in pixels is at its nearest depth.
  const double z_near = std::max(0.3, hand_cam.z - dz);
  const auto lo = cam.project({hand_cam.x - o.tx_m, hand_cam.y - o.ty_m, z_near});
  const auto hi = cam.project({hand_cam.x + o.tx_m, hand_cam.y + o.ty_m, z_near});
  const int u0 = std::clamp(static_cast<int>(std::floor(std::min(lo[0], hi[0]))), 0, cam.width);
  const int u1 = std::clamp(static_cast<int>(std::ceil(std::max(lo[0], hi[0]))), 0, cam.width);
  const int v0 = std::clamp(static_cast<int>(std::floor(std::min(lo[1], hi[1]))), 0, cam.height);
  const int v1 = std::clamp(static_cast<int>(std::ceil(std::max(lo[1], hi[1]))), 0, cam.height);
  const int w = u1 - u0, h = v1 - v0;
  if (w < 3 || h < 3) return out;

  // The window's depth, with readings outside the depth band of 5.1 cleared first (they are not
  // forearm candidates), then the jump-edge filter (2.6) on the crop: a crop's camera is the
  // frame's with the optical centre shifted, so the viewing rays are the frame's own.
  const int zlo = static_cast<int>((hand_cam.z - dz) * 1000),
            zhi = static_cast<int>((hand_cam.z + dz) * 1000);
  std::vector<std::uint16_t> crop(static_cast<std::size_t>(w) * h), clean;
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      const std::uint16_t d = frame.depth_at(u0 + u, v0 + v);
      crop[static_cast<std::size_t>(v) * w + u] = (d > zlo && d < zhi) ? d : 0;
    }
  const std::vector<std::uint16_t>* depth = &crop;
  CameraModel cc = cam;
  cc.width = w;
  cc.height = h;
  cc.cx = cam.cx - u0;
  cc.cy = cam.cy - v0;
  if (o.jump_edge_deg > 0) {
    clean.resize(crop.size());
    jump_edge_filter(crop.data(), clean.data(), cc, o.jump_edge_deg);
    depth = &clean;
  }
  const int stride = std::max(1, o.stride_px);
  for (int v = 0; v < h; v += stride)
    for (int u = 0; u < w; u += stride) {
      const std::uint16_t d = (*depth)[static_cast<std::size_t>(v) * w + u];
      if (!d) continue;
      const Vec3 p = cc.unproject(u, v, d * 0.001);
      if (std::abs(p.x - hand_cam.x) < o.tx_m && std::abs(p.y - hand_cam.y) < o.ty_m)
        out.push_back(p);
    }
  if (static_cast<int>(out.size()) < o.min_points) out.clear();
  return out;
}

double pointing_quality(double d, double v, const StabilityOptions& o) {
  const double dur = o.max_duration_s > 0 ? std::min(d / o.max_duration_s, 1.0) : 1.0;
  const double var = v > 0 ? std::min(o.min_variance_rad2 / v, 1.0) : 1.0;
  return o.w_duration * std::max(0.0, dur) + o.w_variance * var;
}

std::optional<FloorSpot> floor_spot(Vec3 origin, Vec3 direction) {
  if (direction.z >= 0 || origin.z < 0) return std::nullopt;
  const double s = -origin.z / direction.z;
  return FloorSpot{origin.x + s * direction.x, origin.y + s * direction.y};
}

std::optional<StableGroup> StableGrouper::close() {
  std::optional<StableGroup> g;
  const int n = static_cast<int>(members_.size());
  if (n > 0 && (last_us_ - first_us_) * 1e-6 >= options_.min_hold_s - 1e-9) {
    StableGroup s;
    s.direction = unit(sum_dir_);
    s.origin = (1.0 / n) * sum_origin_;
    s.eye = (1.0 / n) * sum_eye_;
    s.duration_s = (last_us_ - first_us_) * 1e-6;
    double v = 0;
    for (const Vec3& m : members_) {
      const double a = angle_deg(m, s.direction) * kRad;
      v += a * a;
    }
    s.variance = v / n;
    s.vectors = n;
    s.first_us = first_us_;
    s.last_us = last_us_;
    g = s;
  }
  members_.clear();
  excursion_.clear();
  sum_dir_ = sum_origin_ = sum_eye_ = Vec3{};
  return g;
}

void StableGrouper::add(std::int64_t t_us, Vec3 f, Vec3 origin, Vec3 eye) {
  if (members_.empty()) first_us_ = t_us;
  members_.push_back(f);
  sum_dir_ = sum_dir_ + f;
  sum_origin_ = sum_origin_ + origin;
  sum_eye_ = sum_eye_ + eye;
  last_us_ = t_us;
}

std::optional<StableGroup> StableGrouper::finish() {
  window_.clear();
  return close();
}

std::optional<StableGroup> StableGrouper::push(std::int64_t t_us, std::optional<Vec3> direction,
                                               Vec3 origin, Vec3 eye) {
  if (!direction || norm(*direction) <= 0) {
    // A short gap keeps the group (and the filter); a longer one ends both.
    if (!members_.empty() && (t_us - last_vector_us_) * 1e-6 <= options_.max_gap_s)
      return std::nullopt;
    window_.clear();
    return close();
  }
  last_vector_us_ = t_us;
  window_.push_back(unit(*direction));
  if (static_cast<int>(window_.size()) > std::max(1, options_.median_window))
    window_.erase(window_.begin());
  // Component-wise median of the window (the median filter of 5.3), renormalised.
  auto median = [&](double Vec3::*c) {
    std::vector<double> xs;
    for (const Vec3& w : window_) xs.push_back(w.*c);
    std::nth_element(xs.begin(), xs.begin() + xs.size() / 2, xs.end());
    return xs[xs.size() / 2];
  };
  const Vec3 f = unit(Vec3{median(&Vec3::x), median(&Vec3::y), median(&Vec3::z)});
  // Meaningful: aimed away from the body's vertical axis (a hanging arm points down along it).
  if (angle_deg(f, Vec3{0, 0, -1}) <= options_.meaningful_deg) {
    return close();  // the hand dropped
  }
  std::optional<StableGroup> done;
  if (!members_.empty() && angle_deg(f, sum_dir_) > options_.group_deg) {
    excursion_.push_back({t_us, f, origin, eye});
    if ((t_us - excursion_.front().t_us) * 1e-6 <= options_.excursion_s - 1e-9)
      return std::nullopt;  // perhaps jitter: wait for the direction to come back
    // The direction left the group: it ends; the excursion's steady tail starts the next one.
    std::vector<Pending> tail;
    for (const Pending& p : excursion_)
      if (angle_deg(p.f, f) <= options_.group_deg) tail.push_back(p);
    done = close();
    for (const Pending& p : tail) add(p.t_us, p.f, p.origin, p.eye);
    return done;
  }
  excursion_.clear();  // back within the group (or a new one): a short excursion is dropped
  add(t_us, f, origin, eye);
  return done;
}

}  // namespace hri
