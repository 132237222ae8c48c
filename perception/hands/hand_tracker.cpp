#include "perception/hands/hand_tracker.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <random>
#include <string>
#include <vector>

#include "perception/vision/skin_model.h"

namespace hri {

namespace hand_pf {

constexpr double kPi = 3.14159265358979323846;

double depth_cue(double d_new_m, double d_old_m, double d_min_m, double a1, double a2,
                 double scale_m) {
  if (d_new_m <= 0) return 0;
  const double x = (d_new_m - d_old_m) / scale_m;
  return a1 * std::exp(-x * x) + a2 * d_min_m / d_new_m;
}

double shared_area(double d, double r) {
  if (r <= 0) return 0;
  d = std::abs(d);
  if (d >= 2 * r) return 0;
  return 0.5 * kPi * r * r - d / 2 * std::sqrt(std::max(0.0, r * r - d * d / 4)) -
         r * r * std::asin(d / (2 * r));
}

double repulsion_factor(double d, double r) {
  if (r <= 0) return 1;
  return 1 - shared_area(d, r) / (kPi * r * r);
}

std::vector<double> combine_cues(const std::vector<double>& colour,
                                 const std::vector<double>& motion,
                                 const std::vector<double>& depth, double k1, double k2, double k3,
                                 double colour_zero) {
  const std::size_t n = colour.size();
  auto total = [](const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x;
    return s;
  };
  const double sc = total(colour), sm = total(motion), sd = total(depth);
  std::vector<double> w(n, 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    if (colour[i] < colour_zero || colour[i] <= 0) continue;
    double v = 0;
    if (sc > 0) v += k1 * colour[i] / sc;
    if (sm > 0) v += k2 * motion[i] / sm;
    if (sd > 0) v += k3 * depth[i] / sd;
    w[i] = v;
  }
  return w;
}

double effective_particles(const std::vector<double>& weights) {
  double s = 0, s2 = 0;
  for (double w : weights) s += w;
  if (s <= 0) return 0;
  for (double w : weights) s2 += (w / s) * (w / s);
  return 1 / s2;
}

std::vector<int> systematic_resample(const std::vector<double>& weights, int n, double u0) {
  std::vector<int> out;
  out.reserve(n);
  double s = 0;
  for (double w : weights) s += w;
  if (weights.empty() || n <= 0) return out;
  if (s <= 0) {  // nothing to prefer: keep an even selection
    for (int i = 0; i < n; ++i) out.push_back(static_cast<int>(i * weights.size() / n));
    return out;
  }
  double c = weights[0] / s;
  std::size_t j = 0;
  for (int i = 0; i < n; ++i) {
    const double u = u0 + static_cast<double>(i) / n;
    while (u > c && j + 1 < weights.size()) c += weights[++j] / s;
    out.push_back(static_cast<int>(j));
  }
  return out;
}

}  // namespace hand_pf

namespace {

struct Particle {
  Vec3 p;                         // camera coordinates, metres
  double u = 0, v = 0;            // its pixel (after prediction)
  double flow_u = 0, flow_v = 0;  // px/frame taken from 4.8
};

struct Filter {
  std::vector<Particle> ps;
  std::vector<double> w;  // normalised weights of the last frame
  bool initialised = false;
  bool holding = false;   // the hand was tracked in the last frame
  double confidence = 0;  // its confidence in the last frame
  Vec3 estimate;
  Vec3 still_anchor;
  int still_count = 0;
  int head_count = 0;      // consecutive frames within on_head_m of the head centre
  int same_arm_count = 0;  // frames on the other hand's arm (see same_arm_m in the header)
  Vec3 velocity;           // smoothed estimate displacement, metres per frame, while holding
  bool had_estimate = false;
};

// Two hands overlapping in the picture (see label_check in the header).
struct Merge {
  bool active = false;
  bool apart = false;  // both filters held hands at least separate_m apart since the last merge
  int frames = 0;
  std::array<Vec3, 2> position, velocity;  // each filter's estimate and velocity at the start
};

// The face region that the colour cue ignores, in pixels (x0, y0, x1, y1), or empty.
struct Box {
  double x0 = 0, y0 = 0, x1 = -1, y1 = -1;
  bool contains(double x, double y) const { return x >= x0 && x <= x1 && y >= y0 && y <= y1; }
};

// The face region the colour cues leave out: its box, less what lies in front of the head
// (HandTrackerOptions::face_front_m).
struct FaceMask {
  Box box;
  double head_mm = 0;   // the head's depth; 0: unknown (the whole box is masked)
  double front_mm = 0;  // 0: the whole box
  bool masks(const Frame& fr, int x, int y) const {
    if (!box.contains(x, y)) return false;
    if (head_mm <= 0 || front_mm <= 0) return true;
    const std::uint16_t d = fr.depth_at(x, y);
    return d == 0 || d > head_mm - front_mm;
  }
};

}  // namespace

// Head depth and pixel for the region, from the input or the face box's depth.
struct Head {
  bool known = false;  // a face box or a head position was given
  double u = 0, v = 0, z = 0;
  Vec3 camera;
  bool has_camera = false;
};

struct HandTracker::Impl {
  HandTrackerOptions o;
  std::uint64_t seed = 0;
  SkinModel skin;
  std::mt19937_64 rng;
  std::array<Filter, 2> f;
  cv::Mat prev_grey;
  int width = 0, height = 0;
  Stats stats;
  Merge merge;

  Impl(HandTrackerOptions options, std::uint64_t s, SkinModel model)
      : o(options), seed(s), skin(std::move(model)), rng(s) {}

  double gauss() { return std::normal_distribution<double>(0.0, 1.0)(rng); }
  double uniform() { return std::uniform_real_distribution<double>(0.0, 1.0)(rng); }

  static bool valid_depth(const Frame& fr) { return !fr.depth_mm.empty(); }

  // Depth reading (metres) at a pixel, the nearest non-zero one in a 3x3 window, or 0.
  static double depth_at(const Frame& fr, int u, int v) {
    if (fr.depth_mm.empty()) return 0;
    const int w = fr.width(), h = fr.height();
    if (u < 0 || v < 0 || u >= w || v >= h) return 0;
    const std::uint16_t c = fr.depth_at(u, v);
    if (c) return c / 1000.0;
    for (int dv = -1; dv <= 1; ++dv)
      for (int du = -1; du <= 1; ++du) {
        const int x = u + du, y = v + dv;
        if (x < 0 || y < 0 || x >= w || y >= h) continue;
        if (const std::uint16_t d = fr.depth_at(x, y)) return d / 1000.0;
      }
    return 0;
  }

  double colour_cue(const Frame& fr, const FaceMask& face, int u, int v) const {
    const int w = fr.width(), h = fr.height(), r = o.colour_window_px;
    double sum = 0;
    int n = 0;
    for (int y = std::max(0, v - r); y <= std::min(h - 1, v + r); ++y)
      for (int x = std::max(0, u - r); x <= std::min(w - 1, u + r); ++x) {
        ++n;
        if (face.masks(fr, x, y)) continue;
        const std::uint8_t* px = &fr.bgr[(static_cast<std::size_t>(y) * w + x) * 3];
        sum += skin.probability(px[0], px[1], px[2]);
      }
    if (n == 0) return 0;
    return std::min(1.0, sum / n / skin.max_probability());
  }

  // The person's size relative to the reference body, from the head's height above the floor.
  double body_scale(const CameraModel& cam, Vec3 head_camera) const {
    return std::clamp(cam.to_room(head_camera).z / o.reference_head_height_m, 0.8, 1.15);
  }

  // The shoulder of filter `side` in camera coordinates (see palm_refine in the header).
  Vec3 shoulder_of(int side, const CameraModel& cam, Vec3 head_camera) const {
    const Vec3 head = cam.to_room(head_camera);
    const Vec3 up{0, 0, 1};
    Vec3 toward{head.x - cam.x, head.y - cam.y, 0};  // camera -> person, horizontal
    if (norm(toward) < 1e-6) toward = Vec3{1, 0, 0};
    const Vec3 facing = (-1 / norm(toward)) * toward;  // the person faces the camera
    const Vec3 left = cross(up, facing);
    const double scale = body_scale(cam, head_camera);
    const double sgn = side == 0 ? 1 : -1;
    return cam.to_camera(head - (o.shoulder_down_m * scale) * up +
                         (sgn * o.shoulder_side_m * scale) * left);
  }

  // Moves an estimate to the end of the skin region it sits on (away from the shoulder).
  // Returns false (e unchanged) when too few skin points are near it.
  // `alone`: the other hand is not near (see palm_alone_m); otherwise the plain rule.
  bool refine_palm(const Frame& fr, const FaceMask& face, Vec3 shoulder, double reach, bool alone,
                   Vec3& e) const {
    if (fr.depth_mm.empty() || e.z < 0.3) return false;
    const CameraModel& cam = fr.camera;
    const int w = fr.width(), h = fr.height();
    const auto c = cam.project(e);
    const double rad_px = o.palm_window_m * cam.fx / e.z;
    const int x0 = std::max(0, static_cast<int>(c[0] - rad_px));
    const int x1 = std::min(w - 1, static_cast<int>(c[0] + rad_px));
    const int y0 = std::max(0, static_cast<int>(c[1] - rad_px));
    const int y1 = std::min(h - 1, static_cast<int>(c[1] + rad_px));
    if (x1 < x0 || y1 < y0) return false;
    const int bw = x1 - x0 + 1, bh = y1 - y0 + 1;
    const double min_p = o.palm_skin * skin.max_probability();
    // Skin pixels with a reading, in the window (0 = not skin, 1 = skin, 2 = reached).
    std::vector<std::uint8_t> mark(static_cast<std::size_t>(bw) * bh, 0);
    auto skin_at = [&](int x, int y) {
      if (face.masks(fr, x, y)) return false;
      const std::uint8_t* px = &fr.bgr[(static_cast<std::size_t>(y) * w + x) * 3];
      return skin.probability(px[0], px[1], px[2]) >= min_p;
    };
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x)
        if (skin_at(x, y)) mark[static_cast<std::size_t>(y - y0) * bw + (x - x0)] = 1;
    // Seed: the skin pixel nearest the estimate's pixel (within 6 px) at a depth near its z.
    int sx = -1, sy = -1;
    double best = 1e9;
    const int cu = static_cast<int>(std::lround(c[0])), cv = static_cast<int>(std::lround(c[1]));
    for (int y = std::max(y0, cv - 6); y <= std::min(y1, cv + 6); ++y)
      for (int x = std::max(x0, cu - 6); x <= std::min(x1, cu + 6); ++x) {
        if (!mark[static_cast<std::size_t>(y - y0) * bw + (x - x0)] || !fr.depth_at(x, y)) continue;
        const double dz = fr.depth_at(x, y) / 1000.0 + o.palm_depth_m - e.z;
        if (std::abs(dz) > o.palm_seed_depth_m) continue;
        const double d2 = (x - cu) * (x - cu) + (y - cv) * (y - cv);
        if (d2 < best) best = d2, sx = x, sy = y;
      }
    if (sx < 0) return false;
    // The skin region around the seed: 4-connected, depth-continuous (neighbours within
    // palm_step_m), within palm_window_m of the estimate and arm_reach_m of the shoulder.
    std::vector<Vec3> pts;
    std::vector<double> dist;
    // The nearness weight applies to a raised hand only (see palm_near_weight).
    const double below = cam.to_room(shoulder).z - cam.to_room(e).z;
    const double front_step = alone ? o.palm_front_step_m : o.palm_step_m;
    const double near_w =
        (alone ? o.palm_near_weight : 0.0) *
        std::clamp((o.palm_near_from_m - below) / (o.palm_near_from_m - o.palm_near_full_m), 0.0,
                   1.0);
    // Skin pixels without a reading (edges, holes) are crossed with the depth they were reached
    // from, so a hole at the wrist does not cut the hand off its arm.
    struct Px {
      int x, y;
      double z;
    };
    std::vector<Px> stack{{sx, sy, fr.depth_at(sx, sy) / 1000.0}};
    mark[static_cast<std::size_t>(sy - y0) * bw + (sx - x0)] = 2;
    while (!stack.empty()) {
      const Px p = stack.back();
      stack.pop_back();
      const Vec3 q = cam.unproject(p.x, p.y, p.z + o.palm_depth_m);
      if (norm(q - e) > o.palm_window_m) continue;
      const double r = norm(q - shoulder);
      if (r > reach) continue;
      pts.push_back(q);
      dist.push_back(r - near_w * q.z);
      for (int k = 0; k < 25; ++k) {
        const int nx = p.x + k % 5 - 2, ny = p.y + k / 5 - 2;
        if (nx < x0 || ny < y0 || nx > x1 || ny > y1) continue;
        std::uint8_t& m = mark[static_cast<std::size_t>(ny - y0) * bw + (nx - x0)];
        if (m != 1) continue;
        const std::uint16_t d = fr.depth_at(nx, ny);
        const double nz = d ? d / 1000.0 : p.z;
        if (nz - p.z > o.palm_step_m || p.z - nz > front_step) continue;
        m = 2;
        stack.push_back({nx, ny, nz});
      }
    }
    if (static_cast<int>(pts.size()) < o.palm_min_points) return false;
    std::vector<double> sorted = dist;
    const std::size_t k =
        std::min(sorted.size() - 1, static_cast<std::size_t>(o.palm_top_quantile * sorted.size()));
    std::nth_element(sorted.begin(), sorted.begin() + k, sorted.end());
    const double end = sorted[k];
    Vec3 acc;
    int n = 0;
    for (std::size_t i = 0; i < pts.size(); ++i)
      if (dist[i] >= end - o.palm_band_m) {
        acc = acc + pts[i];
        ++n;
      }
    if (n == 0) return false;
    e = (1.0 / n) * acc;
    return true;
  }

  Head head_of(const Frame& fr, const HandTrackerInput& in) const {
    Head hd;
    if (in.head_camera_m && in.head_camera_m->z > 0.2) {
      hd.known = hd.has_camera = true;
      hd.camera = *in.head_camera_m;
      const auto px = fr.camera.project(hd.camera);
      hd.u = px[0], hd.v = px[1], hd.z = hd.camera.z;
    }
    if (in.face) {
      hd.known = true;
      hd.u = in.face->x + in.face->w / 2;
      hd.v = in.face->y + in.face->h / 2;
      if (!hd.has_camera) {
        // Median of the face box's depth readings.
        std::vector<double> ds;
        const int x0 = std::max(0, static_cast<int>(in.face->x));
        const int y0 = std::max(0, static_cast<int>(in.face->y));
        const int x1 = std::min(fr.width() - 1, static_cast<int>(in.face->x + in.face->w));
        const int y1 = std::min(fr.height() - 1, static_cast<int>(in.face->y + in.face->h));
        if (!fr.depth_mm.empty())
          for (int y = y0; y <= y1; y += 2)
            for (int x = x0; x <= x1; x += 2)
              if (const std::uint16_t d = fr.depth_at(x, y)) ds.push_back(d / 1000.0);
        if (!ds.empty()) {
          std::nth_element(ds.begin(), ds.begin() + ds.size() / 2, ds.end());
          hd.z = ds[ds.size() / 2];
          hd.camera = fr.camera.unproject(hd.u, hd.v, hd.z);
          hd.has_camera = true;
        }
      }
    }
    if (hd.z <= 0) hd.z = o.default_head_depth_m;
    return hd;
  }

  // The region filter `side` scatters over: the person's on its own side of the face, pixels
  // (u0, u1, v0, v1) and depths (z0, z1).
  struct Region {
    double u0, u1, v0, v1, z0, z1;
  };
  Region region_of(int side, const Frame& fr, const Head& hd) const {
    const CameraModel& cam = fr.camera;
    const int w = fr.width(), h = fr.height();
    Region r;
    // The person's left hand (side 0) appears on the image's right (larger u).
    const double dir = side == 0 ? 1 : -1;
    if (hd.known) {
      const double ppm = cam.fx / hd.z;  // pixels per metre at the head's depth
      const double a = hd.u - dir * o.region_cross_m * ppm, b = hd.u + dir * o.region_side_m * ppm;
      r.u0 = std::min(a, b), r.u1 = std::max(a, b);
      r.v0 = hd.v - o.region_up_m * cam.fy / hd.z;
      r.v1 = hd.v + o.region_down_m * cam.fy / hd.z;
      r.z0 = std::max(0.3, hd.z - o.region_front_m);
      r.z1 = hd.z + o.region_back_m;
    } else {
      r.u0 = side == 0 ? w / 2.0 : 0, r.u1 = side == 0 ? w - 1.0 : w / 2.0;
      r.v0 = 0, r.v1 = h - 1.0;
      r.z0 = 0.5, r.z1 = 4.0;
    }
    r.u0 = std::clamp(r.u0, 0.0, w - 1.0), r.u1 = std::clamp(r.u1, 0.0, w - 1.0);
    r.v0 = std::clamp(r.v0, 0.0, h - 1.0), r.v1 = std::clamp(r.v1, 0.0, h - 1.0);
    if (r.u1 <= r.u0) r.u1 = std::min(w - 1.0, r.u0 + 1);
    if (r.v1 <= r.v0) r.v1 = std::min(h - 1.0, r.v0 + 1);
    return r;
  }

  // A particle drawn from the region: a uniform pixel at the depth it reads (else a uniform z).
  Particle draw(const Region& r, const Frame& fr) {
    Particle p;
    const double u = r.u0 + uniform() * (r.u1 - r.u0), v = r.v0 + uniform() * (r.v1 - r.v0);
    double z = depth_at(fr, static_cast<int>(u), static_cast<int>(v));
    if (z > 0) z += o.palm_depth_m;
    if (z < r.z0 || z > r.z1) z = r.z0 + uniform() * (r.z1 - r.z0);
    p.p = fr.camera.unproject(u, v, z);
    p.u = u, p.v = v;
    return p;
  }

  // Scatters filter `side` over the person's region on its own side of the face.
  void scatter(int side, const Frame& fr, const Head& hd) {
    Filter& fl = f[side];
    const Region r = region_of(side, fr, hd);
    fl.ps.resize(o.particles);
    for (Particle& p : fl.ps) p = draw(r, fr);
    fl.w.assign(o.particles, 1.0 / o.particles);
    fl.initialised = true;
    fl.holding = false;
    fl.confidence = 0;
    fl.still_count = 0;
    fl.head_count = 0;
  }

  Result<std::array<HandState, 2>> update(const Frame& fr, const HandTrackerInput& in);

  // A filter on the far side of the head from its own shoulder, on the arm of the other filter,
  // which is on its own side: both are on one arm (a bare forearm above its hand is skin too, a
  // sleeve at the elbow can be skin-like). After same_arm_frames such frames the misplaced
  // filter starts again on its own side.
  void same_arm_check(std::array<HandState, 2>& out, const Frame& fr, const Head& hd) {
    if (o.same_arm_frames <= 0 || !hd.known) return;
    const double head_x = hd.has_camera ? hd.camera.x : fr.camera.unproject(hd.u, hd.v, hd.z).x;
    // How far each estimate lies on its own side of the head (the person's left hand, side 0,
    // is on the image's right: camera +x).
    auto own_side = [&](int s) {
      return s == 0 ? out[0].camera_m.x - head_x : head_x - out[1].camera_m.x;
    };
    // On the other arm: near the other hand, or, in the picture's plane, near the line from the
    // other shoulder to it, at about its depth.
    auto on_other_arm = [&](int s) {
      const Vec3 e = out[s].camera_m, hand = out[1 - s].camera_m;
      if (norm(e - hand) < o.same_arm_m) return true;
      if (!hd.has_camera || o.same_arm_line_m <= 0) return false;
      const Vec3 sh = shoulder_of(1 - s, fr.camera, hd.camera), d = hand - sh;
      const double len2 = d.x * d.x + d.y * d.y;
      const double t =
          len2 > 0 ? std::clamp(((e.x - sh.x) * d.x + (e.y - sh.y) * d.y) / len2, 0.0, 1.0) : 0.0;
      const Vec3 q = sh + t * d;
      return std::hypot(e.x - q.x, e.y - q.y) < o.same_arm_line_m &&
             std::abs(e.z - q.z) < o.same_arm_depth_m;
    };
    for (int s = 0; s < 2; ++s) {
      Filter& fl = f[s];
      // Counted: consecutive frames on the other arm, of any confidence (a filter there mostly
      // has too little to report, and a frame it does not report must not clear the count).
      const bool far = fl.had_estimate && own_side(s) < -o.same_arm_cross_m;
      if (!(far && out[1 - s].tracked && own_side(1 - s) > 0 && on_other_arm(s))) {
        fl.same_arm_count = 0;
        continue;
      }
      if (++fl.same_arm_count < o.same_arm_frames) continue;
      ++stats.resamples_same_arm;
      fl.had_estimate = false;
      fl.velocity = Vec3{};
      scatter(s, fr, hd);
      fl.same_arm_count = 0;
      out[s].tracked = false;
      out[s].confidence = 0;
      return;  // the other one is where it belongs
    }
  }

  // After two hands overlapped in the picture, keeps the assignment (or swaps the filters) that
  // best continues each filter's depth and constant-velocity path from before the overlap.
  void label_check(std::array<HandState, 2>& out, const CameraModel& cam, const Head& hd) {
    auto lateral = [](Vec3 a, Vec3 b) { return std::hypot(a.x - b.x, a.y - b.y); };
    const bool both = f[0].holding && f[1].holding && out[0].tracked && out[1].tracked;
    const double d = both ? lateral(out[0].camera_m, out[1].camera_m) : 1e9;
    if (!merge.active) {
      // Only two filters that were on two hands can have crossed.
      if (both && d >= o.separate_m) merge.apart = true;
      if (!both) merge.apart = false;
      if (both && d < o.merge_m && merge.apart) {
        merge.apart = false;
        merge.active = true;
        merge.frames = 0;
        for (int s = 0; s < 2; ++s) {
          // Where the filter was before this frame's approach, and how it moved.
          merge.position[s] = f[s].estimate;
          merge.velocity[s] = f[s].velocity;
        }
      }
      return;
    }
    ++merge.frames;
    if (merge.frames > o.merge_max_frames) {  // held together too long to tell
      merge.active = false;
      return;
    }
    if (!both || d < o.separate_m) return;
    merge.active = false;
    auto cost = [&](int s, const Vec3& p) {
      const Vec3 pred = merge.position[s] + static_cast<double>(merge.frames) * merge.velocity[s];
      const double dz = (p.z - merge.position[s].z) / o.label_depth_sigma_m;
      const double dp = lateral(p, pred) / o.label_path_sigma_m;
      return dz * dz + dp * dp;
    };
    const double keep = cost(0, out[0].camera_m) + cost(1, out[1].camera_m);
    const double swap = cost(0, out[1].camera_m) + cost(1, out[0].camera_m);
    bool reachable = true;  // swapped, each hand must be within reach of its new shoulder
    if (hd.has_camera)
      for (int s = 0; s < 2; ++s)
        if (norm(out[1 - s].camera_m - shoulder_of(s, cam, hd.camera)) >
            o.arm_reach_m * body_scale(cam, hd.camera))
          reachable = false;
    if (reachable && swap + o.label_margin < keep) {
      ++stats.label_swaps;
      std::swap(f[0], f[1]);
      std::swap(out[0], out[1]);
      out[0].side = HandSide::kLeft;
      out[1].side = HandSide::kRight;
    }
  }
};

HandTracker::HandTracker(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
HandTracker::~HandTracker() = default;

Result<std::unique_ptr<HandTracker>> HandTracker::create(HandTrackerOptions o, std::uint64_t seed) {
  auto bad = [](const std::string& what) {
    return Status::InvalidArgument("hand tracker option " + what);
  };
  if (o.particles < 10 || o.particles > 100000) return bad("particles must be in 10..100000");
  if (!(o.sigma_m > 0)) return bad("sigma_m must be > 0");
  if (o.colour_window_px < 0 || o.colour_window_px > 20)
    return bad("colour_window_px must be in 0..20");
  for (auto [name, v] : {std::pair{"colour_zero", o.colour_zero},
                         {"colour_lost", o.colour_lost},
                         {"min_neff_fraction", o.min_neff_fraction},
                         {"neff_full_fraction", o.neff_full_fraction},
                         {"min_confidence", o.min_confidence},
                         {"depth_pull", o.depth_pull}})
    if (!(v >= 0 && v <= 1)) return bad(std::string(name) + " must be in [0, 1]");
  if (o.k1 < 0 || o.k2 < 0 || o.k3 < 0 || o.k1 + o.k2 + o.k3 <= 0)
    return bad("k1, k2, k3 must be >= 0 and not all 0");
  if (o.a1 < 0 || o.a2 < 0) return bad("a1, a2 must be >= 0");
  if (!(o.depth_scale_m > 0)) return bad("depth_scale_m must be > 0");
  if (o.repulsion_radius_m < 0) return bad("repulsion_radius_m must be >= 0");
  if (!(o.face_front_m >= 0)) return bad("face_front_m must be >= 0");
  if (o.max_features < 1 || !(o.feature_quality > 0 && o.feature_quality < 1))
    return bad("max_features must be >= 1 and feature_quality in (0, 1)");
  if (o.lk_window_px < 3 || o.lk_levels < 0) return bad("lk_window_px >= 3, lk_levels >= 0");
  if (!(o.colour_full > 0) || !(o.neff_full_fraction > 0))
    return bad("colour_full and neff_full_fraction must be > 0");
  if (o.still_frames < 1) return bad("still_frames must be >= 1");
  if (o.same_arm_frames < 0) return bad("same_arm_frames must be >= 0");
  if (o.same_arm_m < 0 || o.same_arm_cross_m < 0)
    return bad("same_arm_m and same_arm_cross_m must be >= 0");
  if (o.palm_front_step_m < 0 || o.palm_near_weight < 0 || o.palm_max_shift_m < 0)
    return bad("palm_front_step_m, palm_near_weight and palm_max_shift_m must be >= 0");
  if (!(o.palm_near_from_m > o.palm_near_full_m))
    return bad("palm_near_from_m must be > palm_near_full_m");
  if (o.keep_mode_mass < 0 || o.keep_mode_mass > 1) return bad("keep_mode_mass must be in [0, 1]");
  if (!(o.reseed_fraction >= 0 && o.reseed_fraction <= 0.5) || o.reseed_clear_m < 0)
    return bad("reseed_fraction must be in [0, 0.5] and reseed_clear_m >= 0");
  auto model = SkinModel::builtin();
  if (!model.ok()) return model.status();
  return std::unique_ptr<HandTracker>(
      new HandTracker(std::make_unique<Impl>(o, seed, std::move(model).value())));
}

void HandTracker::reset() {
  const HandTrackerOptions o = impl_->o;
  const std::uint64_t seed = impl_->seed;
  SkinModel skin = impl_->skin;
  impl_ = std::make_unique<Impl>(o, seed, std::move(skin));
}

HandTracker::Stats HandTracker::stats() const { return impl_->stats; }

Result<std::array<HandState, 2>> HandTracker::update(const Frame& frame,
                                                     const HandTrackerInput& input) {
  return impl_->update(frame, input);
}

Result<std::array<HandState, 2>> HandTracker::Impl::update(const Frame& fr,
                                                           const HandTrackerInput& in) {
  const int W = fr.width(), H = fr.height();
  if (W <= 0 || H <= 0)
    return Status::InvalidArgument("hand tracker: frame size " + std::to_string(W) + "x" +
                                   std::to_string(H) + " is not positive");
  const std::size_t n_px = static_cast<std::size_t>(W) * H;
  if (fr.bgr.size() != n_px * 3)
    return Status::InvalidArgument("hand tracker: frame " + std::to_string(fr.index) + " has " +
                                   std::to_string(fr.bgr.size()) + " colour bytes, expected " +
                                   std::to_string(n_px * 3) + " for " + std::to_string(W) + "x" +
                                   std::to_string(H));
  if (!fr.depth_mm.empty() && fr.depth_mm.size() != n_px)
    return Status::InvalidArgument("hand tracker: frame " + std::to_string(fr.index) + " has " +
                                   std::to_string(fr.depth_mm.size()) +
                                   " depth values, expected 0 or " + std::to_string(n_px));
  if (W != width || H != height) {  // new stream geometry: start over
    width = W, height = H;
    prev_grey.release();
    for (Filter& fl : f) fl = Filter{};
  }
  ++stats.frames;
  const CameraModel& cam = fr.camera;
  const Head hd = head_of(fr, in);

  std::array<HandState, 2> out;
  out[0].side = HandSide::kLeft;
  out[1].side = HandSide::kRight;

  // Face region excluded from the colour cue.
  FaceMask face;
  if (in.face && in.face->w > 0 && in.face->h > 0) {
    face.box.x0 = in.face->x - o.face_margin * in.face->w;
    face.box.x1 = in.face->x + in.face->w * (1 + o.face_margin);
    face.box.y0 = in.face->y - o.face_margin * in.face->h;
    face.box.y1 = in.face->y + in.face->h * (1 + o.neck_extension);
    if (hd.z > 0) face.head_mm = hd.z * 1000.0, face.front_mm = o.face_front_m * 1000.0;
  }

  for (int s = 0; s < 2; ++s)
    if (!f[s].initialised) scatter(s, fr, hd);

  // Grey frame for the motion cue.
  const cv::Mat bgr(H, W, CV_8UC3, const_cast<std::uint8_t*>(fr.bgr.data()));
  cv::Mat grey;
  cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);

  // 4.8: features in the previous frame inside the particles' bounding box, followed by LK.
  std::vector<cv::Point2f> feat_prev, feat_next;
  if (!prev_grey.empty()) {
    double u0 = W, v0 = H, u1 = 0, v1 = 0;
    for (const Filter& fl : f)
      for (const Particle& p : fl.ps) {
        u0 = std::min(u0, p.u), u1 = std::max(u1, p.u);
        v0 = std::min(v0, p.v), v1 = std::max(v1, p.v);
      }
    const int m = o.roi_margin_px;
    const int x0 = std::clamp(static_cast<int>(u0) - m, 0, W - 1);
    const int y0 = std::clamp(static_cast<int>(v0) - m, 0, H - 1);
    const int x1 = std::clamp(static_cast<int>(u1) + m, 0, W - 1);
    const int y1 = std::clamp(static_cast<int>(v1) + m, 0, H - 1);
    if (x1 - x0 >= 16 && y1 - y0 >= 16) {
      const cv::Rect roi(x0, y0, x1 - x0 + 1, y1 - y0 + 1);
      cv::Mat a = prev_grey(roi), b = grey(roi);
      cv::goodFeaturesToTrack(a, feat_prev, o.max_features, o.feature_quality,
                              o.feature_min_distance_px, cv::noArray(), 3, false);
      if (!feat_prev.empty()) {
        std::vector<unsigned char> ok;
        std::vector<float> err;
        cv::calcOpticalFlowPyrLK(a, b, feat_prev, feat_next, ok, err,
                                 cv::Size(o.lk_window_px, o.lk_window_px), o.lk_levels);
        std::size_t k = 0;
        for (std::size_t i = 0; i < feat_prev.size(); ++i)
          if (ok[i]) {
            feat_prev[k] =
                feat_prev[i] + cv::Point2f(static_cast<float>(x0), static_cast<float>(y0));
            feat_next[k] =
                feat_next[i] + cv::Point2f(static_cast<float>(x0), static_cast<float>(y0));
            ++k;
          }
        feat_prev.resize(k);
        feat_next.resize(k);
      }
    }
  }
  prev_grey = grey;

  // 4.8: each particle takes the flow of its nearest feature within T.
  double max_speed = 0;
  const double t2 = o.motion_radius_px * o.motion_radius_px;
  for (Filter& fl : f)
    for (Particle& p : fl.ps) {
      p.flow_u = p.flow_v = 0;
      double best = t2;
      for (std::size_t j = 0; j < feat_prev.size(); ++j) {
        const double du = feat_prev[j].x - p.u, dv = feat_prev[j].y - p.v;
        const double d2 = du * du + dv * dv;
        if (d2 < best) {
          best = d2;
          p.flow_u = feat_next[j].x - feat_prev[j].x;
          p.flow_v = feat_next[j].y - feat_prev[j].y;
        }
      }
      max_speed = std::max(max_speed, std::hypot(p.flow_u, p.flow_v));
    }
  const bool motion = max_speed >= o.min_motion_px;
  if (!motion) ++stats.no_motion_frames;

  const bool have_depth = valid_depth(fr);
  int depth_hits_total = 0;
  std::array<std::vector<double>, 2> raw_colour, weights;
  std::array<std::vector<double>, 2> d_new_of;
  std::array<bool, 2> moved{};

  for (int s = 0; s < 2; ++s) {
    Filter& fl = f[s];
    const int n = static_cast<int>(fl.ps.size());
    // Predict: drift by the flow and diffuse, unless there is no motion and the hand is held.
    const bool move = motion || !fl.holding;
    moved[s] = move;
    std::vector<double> z_old(n);
    for (int i = 0; i < n; ++i) {
      Particle& p = fl.ps[i];
      if (move) {
        if (motion && (p.flow_u != 0 || p.flow_v != 0)) {
          const double u = p.u + p.flow_u, v = p.v + p.flow_v;
          p.p = cam.unproject(u, v, p.p.z);
        }
        z_old[i] = p.p.z;
        p.p = p.p + o.sigma_m * Vec3{gauss(), gauss(), gauss()};
        p.p.z = std::max(0.3, p.p.z);
      } else {
        z_old[i] = p.p.z;
      }
      const auto px = cam.project(p.p);
      p.u = px[0], p.v = px[1];
    }
    // Weight.
    std::vector<double> colour(n, 0.0), mot(n, 0.0), depth(n, 0.0), d_new(n, 0.0);
    double d_min = std::numeric_limits<double>::infinity();
    for (int i = 0; i < n; ++i) {
      const Particle& p = fl.ps[i];
      const int u = static_cast<int>(std::lround(p.u)), v = static_cast<int>(std::lround(p.v));
      if (u < 0 || v < 0 || u >= W || v >= H) continue;  // outside the picture: weight 0
      colour[i] = colour_cue(fr, face, u, v);
      mot[i] = std::hypot(p.flow_u, p.flow_v);
      const double d = depth_at(fr, u, v);
      // Something nearer than the hypothesis covers its pixel: the colour there is the
      // occluder's, not this hand's (keeps a hand passing behind the other from swapping).
      if (d > 0 && d + o.palm_depth_m < p.p.z - o.occlusion_m) colour[i] = 0;
      if (d > 0) {
        d_new[i] = d + o.palm_depth_m;
        d_min = std::min(d_min, d_new[i]);
        ++depth_hits_total;
      }
    }
    for (int i = 0; i < n; ++i)
      if (d_new[i] > 0)
        depth[i] = hand_pf::depth_cue(d_new[i], z_old[i], d_min, o.a1, o.a2, o.depth_scale_m);
    std::vector<double> w =
        hand_pf::combine_cues(colour, mot, depth, o.k1, o.k2, o.k3, o.colour_zero);
    if (hd.has_camera) {
      const Vec3 sh = shoulder_of(s, cam, hd.camera);
      const double arm = o.arm_reach_m * body_scale(cam, hd.camera);
      for (int i = 0; i < n; ++i) {
        const Vec3 q = fl.ps[i].p;
        if (norm(q - hd.camera) > o.reach_m || q.z > hd.camera.z + o.behind_head_m ||
            norm(q - sh) > arm)
          w[i] = 0;
      }
    }
    raw_colour[s] = std::move(colour);
    weights[s] = std::move(w);
    d_new_of[s] = std::move(d_new);
  }

  // 4.11: repulsion. Each pair of particles of different filters multiplies the weight by
  // 1 - R/(pi r^2); a filter is repelled only by a filter that held its hand at least as surely
  // in the last frame (so a filter that lost its hand cannot push the other off it).
  if (o.repulsion_radius_m > 0) {
    std::array<std::vector<double>, 2> repelled = weights;
    const double r = o.repulsion_radius_m;
    for (int s = 0; s < 2; ++s) {
      const Filter& other = f[1 - s];
      if (other.confidence < f[s].confidence || !other.holding) continue;
      for (std::size_t i = 0; i < f[s].ps.size(); ++i) {
        if (weights[s][i] <= 0) continue;
        double factor = 1;
        for (std::size_t j = 0; j < other.ps.size() && factor > 1e-6; ++j) {
          const double d = norm(f[s].ps[i].p - other.ps[j].p);
          if (d < 2 * r) factor *= hand_pf::repulsion_factor(d, r);
        }
        repelled[s][i] = weights[s][i] * factor;
      }
    }
    weights = repelled;
  }

  for (int s = 0; s < 2; ++s) {
    Filter& fl = f[s];
    const int n = static_cast<int>(fl.ps.size());
    std::vector<double>& w = weights[s];
    const std::vector<double>& colour = raw_colour[s];
    double wsum = 0, max_colour = 0, support = 0;
    for (int i = 0; i < n; ++i) {
      wsum += w[i];
      max_colour = std::max(max_colour, colour[i]);
    }
    const double neff = hand_pf::effective_particles(w);
    stats.last_neff[s] = neff;
    HandState& hs = out[s];
    bool lost = false;
    Vec3 palm_shift;  // applied to the particles after the depth pull
    if (wsum <= 0 || max_colour < o.colour_lost) {
      ++stats.resamples_low_colour;
      lost = true;
    } else if (fl.holding && neff < o.min_neff_fraction * n) {
      ++stats.resamples_low_neff;
      lost = true;
    }
    if (!lost) {
      for (int i = 0; i < n; ++i) {
        w[i] /= wsum;
        support += w[i] * colour[i];
      }
      // Estimate: mean shift from the heaviest particle.
      int best = static_cast<int>(std::max_element(w.begin(), w.end()) - w.begin());
      Vec3 e = fl.ps[best].p;
      // While the hand is held, the mode near its predicted position, when it carries enough of
      // the weight (see keep_mode_mass in the header).
      if (fl.holding && fl.had_estimate && o.keep_mode_mass > 0) {
        const Vec3 pred = fl.estimate + fl.velocity;
        double mass = 0;
        for (int i = 0; i < n; ++i)
          if (norm(fl.ps[i].p - pred) <= o.estimate_radius_m) mass += w[i];
        if (mass >= o.keep_mode_mass) e = pred;
      }
      for (int it = 0; it < 3; ++it) {
        Vec3 acc;
        double ws = 0;
        for (int i = 0; i < n; ++i)
          if (w[i] > 0 && norm(fl.ps[i].p - e) <= o.estimate_radius_m) {
            acc = acc + w[i] * fl.ps[i].p;
            ws += w[i];
          }
        if (ws > 0) e = (1 / ws) * acc;
      }
      if (o.palm_refine && hd.has_camera) {
        const Vec3 before = e;
        const Vec3 sh = shoulder_of(s, cam, hd.camera);
        const double arm = o.arm_reach_m * body_scale(cam, hd.camera);
        bool moved_e = false;
        const Filter& of = f[1 - s];
        const bool alone = !(of.had_estimate && norm(of.estimate - e) < o.palm_alone_m);
        for (int it = 0; it < o.palm_rounds; ++it)
          if (refine_palm(fr, face, sh, arm, alone, e)) moved_e = true;
        if (moved_e && o.palm_max_shift_m > 0 && norm(e - before) > o.palm_max_shift_m)
          e = before + (o.palm_max_shift_m / norm(e - before)) * (e - before);
        if (moved_e) palm_shift = o.palm_pull * (e - before);
      }
      const double cs = std::min(1.0, support / o.colour_full);
      const double ns = std::min(1.0, neff / (o.neff_full_fraction * n));
      hs.confidence = std::sqrt(cs * ns);
      hs.camera_m = e;
      hs.room_m = cam.to_room(e);
      const auto px = cam.project(e);
      hs.u_px = px[0], hs.v_px = px[1];
      hs.depth_m =
          depth_at(fr, static_cast<int>(std::lround(px[0])), static_cast<int>(std::lround(px[1])));
      hs.tracked = have_depth && hs.depth_m > 0 && hs.confidence >= o.min_confidence &&
                   std::abs(hs.depth_m + o.palm_depth_m - e.z) < 0.15;
      // Stuck on something static?
      if (norm(e - fl.still_anchor) <= o.still_radius_m) {
        if (++fl.still_count >= o.still_frames) {
          ++stats.resamples_still;
          lost = true;
        }
      } else {
        fl.still_anchor = e;
        fl.still_count = 0;
      }
      // Sitting on the head?
      if (o.on_head_frames > 0 && hd.has_camera && norm(e - hd.camera) <= o.on_head_m) {
        if (++fl.head_count >= o.on_head_frames) {
          ++stats.resamples_head;
          fl.head_count = 0;
          lost = true;
        }
      } else {
        fl.head_count = 0;
      }
      if (fl.had_estimate && fl.holding)
        fl.velocity =
            (1 - o.velocity_smoothing) * fl.velocity + o.velocity_smoothing * (e - fl.estimate);
      fl.estimate = e;
      fl.had_estimate = true;
    }
    if (lost) {
      fl.had_estimate = false;
      fl.velocity = Vec3{};
      scatter(s, fr, hd);
      hs.tracked = false;
      hs.confidence = 0;
      fl.confidence = 0;
      continue;
    }
    fl.holding = hs.tracked;
    fl.confidence = hs.confidence;
    // Follow the surface: pull z towards the reading.
    for (int i = 0; i < n; ++i)
      if (d_new_of[s][i] > 0) {
        Particle& p = fl.ps[i];
        const double z = p.p.z + o.depth_pull * (d_new_of[s][i] - p.p.z);
        p.p = cam.unproject(p.u, p.v, z);
      }
    if (norm(palm_shift) > 0)
      for (Particle& p : fl.ps) {
        p.p = p.p + palm_shift;
        const auto q = cam.project(p.p);
        p.u = q[0], p.v = q[1];
      }
    fl.w = w;
    if (moved[s]) {  // resample; particles kept in a no-motion frame are only re-weighted
      const double u0 = uniform() / n;
      const std::vector<int> idx = hand_pf::systematic_resample(w, n, u0);
      std::vector<Particle> next(n);
      for (int i = 0; i < n; ++i) next[i] = fl.ps[idx[i]];
      fl.ps = std::move(next);
      fl.w.assign(n, 1.0 / n);
    }
    // A few fresh particles over the filter's region every frame (ours), so a filter resting on
    // the wrong thing sees the hand when it shows up elsewhere (see reseed_fraction).
    if (o.reseed_fraction > 0 && fl.holding) {
      Region r = region_of(s, fr, hd);
      // Only the filter's own side of the head, and not near the other hand.
      if (hd.known) (s == 0 ? r.u0 : r.u1) = std::clamp(hd.u, 0.0, W - 1.0);
      const Filter& other = f[1 - s];
      const int k = static_cast<int>(std::lround(o.reseed_fraction * n));
      for (int j = 0; j < k; ++j) {
        const Particle q = draw(r, fr);
        if (other.had_estimate && norm(q.p - other.estimate) < o.reseed_clear_m) continue;
        fl.ps[std::min(n - 1, static_cast<int>(uniform() * n))] = q;
      }
    }
  }
  (void)depth_hits_total;
  same_arm_check(out, fr, hd);
  if (o.label_check) label_check(out, cam, hd);
  return out;
}

}  // namespace hri
