#include "perception/sim/motion.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>

#include "perception/emotion/bvh.h"
#include "perception/sim/scenario.h"

namespace hri::sim {
namespace {

Vec3 room(const Point3& p) { return {p.x / 100.0, -p.z / 100.0, p.y / 100.0}; }

Vec3 lerp3(Vec3 a, Vec3 b, double t) { return a + t * (b - a); }

MotionPose blend(const MotionPose& a, const MotionPose& b, double t) {
  MotionPose r;
  r.hips = lerp3(a.hips, b.hips, t);
  r.chest = lerp3(a.chest, b.chest, t);
  r.neck = lerp3(a.neck, b.neck, t);
  r.head = lerp3(a.head, b.head, t);
  for (int s = 0; s < 2; ++s) {
    r.shoulder[s] = lerp3(a.shoulder[s], b.shoulder[s], t);
    r.elbow[s] = lerp3(a.elbow[s], b.elbow[s], t);
    r.hand[s] = lerp3(a.hand[s], b.hand[s], t);
    r.hip[s] = lerp3(a.hip[s], b.hip[s], t);
    r.knee[s] = lerp3(a.knee[s], b.knee[s], t);
    r.ankle[s] = lerp3(a.ankle[s], b.ankle[s], t);
    r.toes[s] = lerp3(a.toes[s], b.toes[s], t);
  }
  return r;
}

template <typename F>
void each_point(MotionPose& p, F f) {
  for (Vec3* v : {&p.hips, &p.chest, &p.neck, &p.head}) *v = f(*v);
  for (int s = 0; s < 2; ++s)
    for (Vec3* v :
         {&p.shoulder[s], &p.elbow[s], &p.hand[s], &p.hip[s], &p.knee[s], &p.ankle[s], &p.toes[s]})
      *v = f(*v);
}

}  // namespace

MotionPose MotionClip::at(double t_s) const {
  if (frames.empty()) return {};
  const double len = length_s();
  double u = len > 0 ? std::fmod(t_s, len) : 0;
  if (u < 0) u += len;
  const double x = u / frame_time_s;
  const auto i = std::min(static_cast<std::size_t>(x), frames.size() - 1);
  const std::size_t j = (i + 1) % frames.size();
  return blend(frames[i], frames[j], std::clamp(x - static_cast<double>(i), 0.0, 1.0));
}

MotionPose place_pose(MotionPose m, Vec3 origin, double yaw, double scale, bool in_place) {
  const Vec3 shift = in_place ? Vec3{m.hips.x, m.hips.y, 0} : Vec3{0, 0, 0};
  const double c = std::cos(yaw), sn = std::sin(yaw);
  each_point(m, [&](Vec3 v) {
    const Vec3 r = scale * (v - shift);
    return origin + Vec3{c * r.x - sn * r.y, sn * r.x + c * r.y, r.z};
  });
  return m;
}

double pose_facing(const MotionPose& m) {
  Vec3 left = m.hip[0] - m.hip[1];
  left.z = 0;
  const Vec3 fwd = cross(left, Vec3{0, 0, 1});
  return std::atan2(fwd.y, fwd.x);
}

Result<MotionClip> load_motion(const std::string& data_root, const std::string& clip) {
  const std::string path = (std::filesystem::path(data_root) / clip).string();
  if (!std::filesystem::is_regular_file(path))
    return Status::NotFound("motion clip '" + path + "' not found (data root '" + data_root + "')");
  auto bvh = emotion::read_bvh(path);
  if (!bvh.ok()) return Status::InvalidArgument(bvh.status().message());
  if (bvh->frames.empty() || !(bvh->frame_time_s > 0))
    return Status::InvalidArgument(path + ": no frames");
  std::map<std::string, int> index;
  for (std::size_t j = 0; j < bvh->joints.size(); ++j)
    index[bvh->joints[j].name] = static_cast<int>(j);
  std::string missing;
  auto need = [&](const std::string& name) {
    auto it = index.find(name);
    if (it != index.end()) return it->second;
    missing += (missing.empty() ? "" : ", ") + name;
    return -1;
  };
  const int hips = need("Hips"), chest = need("Chest"), neck = need("Neck"), head = need("Head");
  std::array<std::array<int, 7>, 2> limb{};
  const char* sfx[2] = {"_L", "_R"};
  const char* names[7] = {"UpperArm", "LowerArm", "Hand", "UpperLeg", "LowerLeg", "Foot", "Toes"};
  for (int s = 0; s < 2; ++s)
    for (int k = 0; k < 7; ++k) limb[s][k] = need(std::string(names[k]) + sfx[s]);
  if (!missing.empty())
    return Status::InvalidArgument(path + ": not the Bandai Namco skeleton, lacks " + missing);

  MotionClip m;
  m.clip = clip;
  m.path = path;
  m.frame_time_s = bvh->frame_time_s;
  m.frames.reserve(bvh->frames.size());
  for (int f = 0; f < static_cast<int>(bvh->frames.size()); ++f) {
    const std::vector<Point3> w = emotion::forward_kinematics(*bvh, f);
    MotionPose p;
    p.hips = room(w[hips]);
    p.chest = room(w[chest]);
    p.neck = room(w[neck]);
    p.head = room(w[head]);
    for (int s = 0; s < 2; ++s) {
      p.shoulder[s] = room(w[limb[s][0]]);
      p.elbow[s] = room(w[limb[s][1]]);
      p.hand[s] = room(w[limb[s][2]]);
      p.hip[s] = room(w[limb[s][3]]);
      p.knee[s] = room(w[limb[s][4]]);
      p.ankle[s] = room(w[limb[s][5]]);
      p.toes[s] = room(w[limb[s][6]]);
    }
    m.frames.push_back(p);
  }
  // The first frame: hips above the origin, facing +x.
  const MotionPose& f0 = m.frames.front();
  const double yaw = pose_facing(f0);
  const double c = std::cos(-yaw), sn = std::sin(-yaw);
  const Vec3 origin{f0.hips.x, f0.hips.y, 0};
  for (MotionPose& p : m.frames)
    each_point(p, [&](Vec3 v) {
      const Vec3 r = v - origin;
      return Vec3{c * r.x - sn * r.y, sn * r.x + c * r.y, r.z};
    });
  return m;
}

Status load_motions(Scenario& s, const std::string& data_root) {
  std::map<std::string, int> loaded;
  for (Action& a : s.script) {
    if (a.kind != ActionKind::kPlayMotion) continue;
    auto it = loaded.find(a.clip);
    if (it == loaded.end()) {
      auto m = load_motion(data_root, a.clip);
      if (!m.ok()) {
        const std::string field = a.pointer + "/clip";
        const std::string msg = field + ": " + m.status().message() + " (in " + s.origin + ")";
        return m.status().code() == Status::Code::kNotFound ? Status::NotFound(msg, field)
                                                            : Status::InvalidArgument(msg, field);
      }
      s.motions.push_back(std::make_shared<const MotionClip>(std::move(m).value()));
      it = loaded.emplace(a.clip, static_cast<int>(s.motions.size()) - 1).first;
    }
    a.motion = it->second;
  }
  return Status::Ok();
}

}  // namespace hri::sim
