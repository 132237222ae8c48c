#include "perception/sim/body.h"

#include <algorithm>

namespace hri::sim {

BodyDims body_dims(const PersonSpec& p) {
  BodyDims d;
  const double s = p.height_m / 1.75;
  const double w = p.build == Build::kSlim ? 0.88 : p.build == Build::kBroad ? 1.15 : 1.0;
  d.scale = s;
  d.width = w;
  for (double* v :
       {&d.hip_height, &d.knee_height, &d.ankle_height, &d.shoulder_height, &d.neck_height,
        &d.head_centre_height, &d.head_lateral, &d.head_depth, &d.head_vertical,
        &d.torso_centre_height, &d.torso_vertical, &d.pelvis_centre_height, &d.pelvis_vertical,
        &d.upper_arm, &d.forearm, &d.wrist_to_palm, &d.eye_forward, &d.eye_up})
    *v *= s;
  for (double* v : {&d.hip_half_width, &d.shoulder_half_width, &d.torso_lateral, &d.torso_depth,
                    &d.pelvis_lateral, &d.pelvis_depth, &d.upper_arm_radius, &d.forearm_radius,
                    &d.thigh_radius, &d.shin_radius, &d.neck_radius})
    *v *= s * w;
  return d;
}

std::array<Vec3, 2> solve_arm(Vec3 shoulder, Vec3 wrist_target, double upper, double fore,
                              Vec3 pole) {
  Vec3 to = wrist_target - shoulder;
  double dist = norm(to);
  const Vec3 u = dist > 1e-9 ? (1.0 / dist) * to : Vec3{0, 0, -1};
  dist = std::clamp(dist, std::abs(upper - fore) + 1e-3, upper + fore - 1e-4);
  const double a = (upper * upper - fore * fore + dist * dist) / (2 * dist);
  const double h = std::sqrt(std::max(0.0, upper * upper - a * a));
  Vec3 p = pole - dot(pole, u) * u;
  if (norm(p) < 1e-9) {
    p = Vec3{0, 0, -1} - dot(Vec3{0, 0, -1}, u) * u;
    if (norm(p) < 1e-9) p = Vec3{1, 0, 0} - dot(Vec3{1, 0, 0}, u) * u;
  }
  p = normalized(p);
  const Vec3 elbow = shoulder + a * u + h * p;
  const Vec3 wrist = shoulder + dist * u;
  return {elbow, wrist};
}

Vec3 perturb_direction(Vec3 v, double a1, double a2) {
  v = normalized(v);
  Vec3 ref = std::abs(v.z) < 0.9 ? Vec3{0, 0, 1} : Vec3{1, 0, 0};
  const Vec3 e1 = normalized(cross(v, ref));
  const Vec3 e2 = cross(v, e1);
  return normalized(v + std::tan(a1) * e1 + std::tan(a2) * e2);
}

}  // namespace hri::sim
