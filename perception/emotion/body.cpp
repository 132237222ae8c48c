#include "perception/emotion/body.h"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace hri::emotion {
namespace {

using V = Eigen::Vector3d;
V v(const Point3& p) { return {p.x, p.y, p.z}; }

constexpr int kRequired[] = {kHipCenter, kShoulderCenter, kHead,       kShoulderLeft, kElbowLeft,
                             kHandLeft,  kShoulderRight,  kElbowRight, kHandRight,    kHipLeft,
                             kKneeLeft,  kAnkleLeft,      kHipRight,   kKneeRight,    kAnkleRight};

// The body frame of one pose.
struct Frame {
  V u{0, 1, 0}, l, f;
  // (lateral, frontal, vertical) of a vector; lateral negated for the right side (outwards +).
  V local(const V& d, bool right = false) const {
    return {right ? -d.dot(l) : d.dot(l), d.dot(f), d.dot(u)};
  }
};

// Lateral from the hips on the floor plane; from the shoulders when the hips coincide there.
Frame body_frame(const Body& b) {
  Frame fr;
  auto floor_line = [&](int left, int right) {
    V d = v(b.joints[left]) - v(b.joints[right]);
    d.y() = 0;
    return d;
  };
  V l = floor_line(kHipLeft, kHipRight);
  if (l.norm() < 1e-9) l = floor_line(kShoulderLeft, kShoulderRight);
  if (l.norm() < 1e-9) l = V(1, 0, 0);
  fr.l = l.normalized();
  fr.f = fr.l.cross(fr.u);
  return fr;
}

double dist(const Body& b, int i, int j) { return (v(b.joints[i]) - v(b.joints[j])).norm(); }

double body_height(const Body& b) {
  const double leg = 0.5 * (dist(b, kHipLeft, kKneeLeft) + dist(b, kKneeLeft, kAnkleLeft) +
                            dist(b, kHipRight, kKneeRight) + dist(b, kKneeRight, kAnkleRight));
  return std::max(1e-6, leg + dist(b, kHipCenter, kHead));
}

double safe_div(double a, double b) { return b > 1e-9 ? a / b : 0.0; }

}  // namespace

const std::array<std::string, kJointCount>& kinect_joint_names() {
  static const std::array<std::string, kJointCount> names = {
      "HipCenter",  "Spine",     "ShoulderCenter", "Head",          "ShoulderLeft",
      "ElbowLeft",  "WristLeft", "HandLeft",       "ShoulderRight", "ElbowRight",
      "WristRight", "HandRight", "HipLeft",        "KneeLeft",      "AnkleLeft",
      "FootLeft",   "HipRight",  "KneeRight",      "AnkleRight",    "FootRight"};
  return names;
}

Result<JointMapping> builtin_joint_mapping(const std::string& name) {
  JointMapping m;
  if (name == "kinect20") {
    for (const auto& n : kinect_joint_names()) m[n] = n;
    return m;
  }
  if (name == "bandai") {
    return JointMapping{{"HipCenter", "Hips"},           {"Spine", "Chest"},
                        {"ShoulderCenter", "Neck"},      {"Head", "Head"},
                        {"ShoulderLeft", "UpperArm_L"},  {"ElbowLeft", "LowerArm_L"},
                        {"WristLeft", "Hand_L"},         {"HandLeft", "Hand_L"},
                        {"ShoulderRight", "UpperArm_R"}, {"ElbowRight", "LowerArm_R"},
                        {"WristRight", "Hand_R"},        {"HandRight", "Hand_R"},
                        {"HipLeft", "UpperLeg_L"},       {"KneeLeft", "LowerLeg_L"},
                        {"AnkleLeft", "Foot_L"},         {"FootLeft", "Toes_L"},
                        {"HipRight", "UpperLeg_R"},      {"KneeRight", "LowerLeg_R"},
                        {"AnkleRight", "Foot_R"},        {"FootRight", "Toes_R"}};
  }
  return Status::NotFound("no built-in joint mapping '" + name + "' (kinect20, bandai)");
}

Result<Body> map_body(const std::map<std::string, Point3>& named, const JointMapping& mapping,
                      double scale, char up) {
  if (up != 'x' && up != 'y' && up != 'z')
    return Status::InvalidArgument("skeleton up axis must be x, y or z");
  Body b;
  std::array<bool, kJointCount> have{};
  const auto& names = kinect_joint_names();
  for (int j = 0; j < kJointCount; ++j) {
    const auto m = mapping.find(names[j]);
    if (m == mapping.end()) continue;
    const auto p = named.find(m->second);
    if (p == named.end()) continue;
    Point3 q{p->second.x * scale, p->second.y * scale, p->second.z * scale};
    if (up == 'z') q = {q.x, q.z, -q.y};  // (x, y, z) z-up -> (x, z, -y): right-handed, +Y up
    if (up == 'x') q = {-q.y, q.x, q.z};
    b.joints[j] = q;
    have[j] = true;
  }
  std::string missing;
  for (int j : kRequired)
    if (!have[j]) missing += (missing.empty() ? "" : ", ") + names[j];
  if (!missing.empty())
    return Status::InvalidArgument("skeleton lacks required joints: " + missing);
  auto fill = [&](int j, int from) {
    if (!have[j]) b.joints[j] = b.joints[from];
  };
  fill(kWristLeft, kHandLeft);
  fill(kWristRight, kHandRight);
  fill(kFootLeft, kAnkleLeft);
  fill(kFootRight, kAnkleRight);
  if (!have[kSpine]) {
    const V m = 0.5 * (v(b.joints[kHipCenter]) + v(b.joints[kShoulderCenter]));
    b.joints[kSpine] = {m.x(), m.y(), m.z()};
  }
  return b;
}

std::array<double, kPostureFeatureCount> posture_features(const Body& b) {
  const Frame fr = body_frame(b);
  std::array<double, kPostureFeatureCount> out{};
  int k = 0;
  const V neck_head = fr.local(v(b.joints[kHead]) - v(b.joints[kShoulderCenter]));
  out[k++] = std::atan2(neck_head.x(), neck_head.z());
  out[k++] = std::atan2(neck_head.y(), neck_head.z());
  struct Side {
    int sh, el, ha;
    bool right;
  };
  const Side sides[2] = {{kShoulderRight, kElbowRight, kHandRight, true},
                         {kShoulderLeft, kElbowLeft, kHandLeft, false}};
  auto put = [&](const V& d, double len, bool right) {
    const V q = fr.local(d, right);
    for (int a = 0; a < 3; ++a) out[k++] = safe_div(q[a], len);
  };
  double arm[2];
  for (int s = 0; s < 2; ++s)
    arm[s] = dist(b, sides[s].sh, sides[s].el) + dist(b, sides[s].el, sides[s].ha);
  for (int s = 0; s < 2; ++s)  // V3..V8
    put(v(b.joints[sides[s].ha]) - v(b.joints[sides[s].sh]), arm[s], sides[s].right);
  for (int s = 0; s < 2; ++s)  // V9..V14
    put(v(b.joints[sides[s].ha]) - v(b.joints[sides[s].el]), dist(b, sides[s].el, sides[s].ha),
        sides[s].right);
  for (int s = 0; s < 2; ++s)  // V15..V20
    put(v(b.joints[sides[s].el]) - v(b.joints[sides[s].sh]), dist(b, sides[s].sh, sides[s].el),
        sides[s].right);
  const double leg_l = dist(b, kHipLeft, kKneeLeft) + dist(b, kKneeLeft, kAnkleLeft);
  const double leg_r = dist(b, kHipRight, kKneeRight) + dist(b, kKneeRight, kAnkleRight);
  const double leg = 0.5 * (leg_l + leg_r);
  const V feet = fr.local(v(b.joints[kAnkleLeft]) - v(b.joints[kAnkleRight]));
  out[k++] = safe_div(feet.x(), leg);  // V21, V22
  out[k++] = safe_div(feet.y(), leg);
  out[k++] = safe_div((v(b.joints[kAnkleRight]) - v(b.joints[kHipCenter])).dot(fr.u), leg_r);
  out[k++] = safe_div((v(b.joints[kAnkleLeft]) - v(b.joints[kHipCenter])).dot(fr.u), leg_l);
  for (int s = 0; s < 2; ++s)  // V25..V30
    put(v(b.joints[sides[s].ha]) - v(b.joints[kHead]), arm[s], sides[s].right);
  for (int s = 0; s < 2; ++s)  // V31..V36
    put(v(b.joints[sides[s].ha]) - v(b.joints[kHipCenter]), arm[s], sides[s].right);
  const V sh = fr.local(v(b.joints[kShoulderLeft]) - v(b.joints[kShoulderRight]));
  out[k++] = std::atan2(sh.y(), sh.x());  // V37 about U: the frontal part against the lateral
  out[k++] = std::atan2(sh.z(), sh.x());  // V38 about F: the vertical part
  return out;
}

std::array<double, kTrunkFeatureCount> trunk_features(const Body& b) {
  const Frame fr = body_frame(b);
  auto lean = [&](int from, int to) {
    const V d = fr.local(v(b.joints[to]) - v(b.joints[from]));
    return std::pair{std::atan2(d.x(), d.z()), std::atan2(d.y(), d.z())};
  };
  const auto [lateral, frontal] = lean(kHipCenter, kShoulderCenter);
  const double upper = lean(kSpine, kShoulderCenter).second;
  const double lower = lean(kHipCenter, kSpine).second;
  const V shoulders = 0.5 * (v(b.joints[kShoulderLeft]) + v(b.joints[kShoulderRight]));
  const double droop = safe_div((shoulders - v(b.joints[kShoulderCenter])).dot(fr.u),
                                dist(b, kShoulderLeft, kShoulderRight));
  return {lateral, frontal, upper - lower, droop};
}

namespace {

// Mean over the window [lo, hi] of |d/dt p| for a point function p(frame).
template <typename P>
double mean_speed(const std::vector<Body>& seq, int lo, int hi, double dt_s, P p) {
  if (hi <= lo) return 0;
  double s = 0;
  for (int i = lo + 1; i <= hi; ++i) s += (p(seq[i]) - p(seq[i - 1])).norm() / dt_s;
  return s / (hi - lo);
}

}  // namespace

std::vector<double> frame_features(const std::vector<Body>& seq, int i, double dt_s,
                                   int half_window, HandShape shape) {
  const auto post = posture_features(seq[i]);
  std::vector<double> x(post.begin(), post.end());
  x.push_back(static_cast<double>(shape));
  const int n = static_cast<int>(seq.size());
  const int lo = std::max(0, i - half_window), hi = std::min(n - 1, i + half_window);
  const double h = body_height(seq[i]);
  auto joint = [](int j) { return [j](const Body& b) { return v(b.joints[j]); }; };
  const double hands = 0.5 * (mean_speed(seq, lo, hi, dt_s, joint(kHandLeft)) +
                              mean_speed(seq, lo, hi, dt_s, joint(kHandRight)));
  double acc = 0;
  if (hi - lo >= 2) {
    for (int f = lo + 1; f < hi; ++f)
      for (int j : {kHandLeft, kHandRight})
        acc +=
            (v(seq[f + 1].joints[j]) - 2 * v(seq[f].joints[j]) + v(seq[f - 1].joints[j])).norm() /
            (dt_s * dt_s);
    acc /= 2.0 * (hi - lo - 1);
  }
  const double head = mean_speed(seq, lo, hi, dt_s, joint(kHead));
  const double feet = 0.5 * (mean_speed(seq, lo, hi, dt_s, joint(kAnkleLeft)) +
                             mean_speed(seq, lo, hi, dt_s, joint(kAnkleRight)));
  const double floor = mean_speed(seq, lo, hi, dt_s, [](const Body& b) {
    return V(b.joints[kHipCenter].x, 0, b.joints[kHipCenter].z);
  });
  const double vert =
      mean_speed(seq, lo, hi, dt_s, [](const Body& b) { return V(0, b.joints[kHipCenter].y, 0); });
  for (double m : {hands, acc, head, feet, floor, vert}) x.push_back(m / h);
  for (double t : trunk_features(seq[i])) x.push_back(t);
  return x;
}

double motion_energy(const std::vector<Body>& seq, int i, double dt_s, int half_window) {
  const int n = static_cast<int>(seq.size());
  const int lo = std::max(0, i - half_window), hi = std::min(n - 1, i + half_window);
  double e = 0;
  for (int j = 0; j < kJointCount; ++j) {
    if (j == kHipCenter) continue;
    e += mean_speed(seq, lo, hi, dt_s,
                    // A plain vector, not an Eigen expression of temporaries (which dangle).
                    [j](const Body& b) -> V { return v(b.joints[j]) - v(b.joints[kHipCenter]); });
  }
  return e / (kJointCount - 1) / body_height(seq[i]);
}

std::vector<int> select_expressive(const std::vector<double>& energies, double keep_fraction) {
  std::vector<int> idx;
  if (energies.empty()) return idx;
  std::vector<double> sorted = energies;
  std::sort(sorted.begin(), sorted.end());
  const double q = std::clamp(1.0 - keep_fraction, 0.0, 1.0);
  const auto cut_at = static_cast<std::size_t>(std::ceil(q * (sorted.size() - 1) - 1e-9));
  const double cut = sorted[cut_at];
  for (std::size_t i = 0; i < energies.size(); ++i)
    if (energies[i] >= cut) idx.push_back(static_cast<int>(i));
  return idx;
}

}  // namespace hri::emotion
