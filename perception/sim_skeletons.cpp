#include "perception/sim_skeletons.h"

#include <cmath>
#include <nlohmann/json.hpp>

namespace hri {

namespace {

using json = nlohmann::json;

bool point(const json& j, const char* name, Vec3* out) {
  auto it = j.find(name);
  if (it == j.end() || !it->is_array() || it->size() != 3) return false;
  *out = {(*it)[0].get<double>(), (*it)[1].get<double>(), (*it)[2].get<double>()};
  return true;
}

json position(const Vec3& v) { return {{"x", v.x}, {"y", v.y}, {"z", v.z}}; }

}  // namespace

std::vector<Event> SimSkeletons::process(const Frame& frame,
                                         const std::map<std::string, PersonState>& people) {
  std::vector<Event> out;
  if (frame.truth_json.empty() || people.empty()) return out;
  json truth;
  try {
    truth = json::parse(frame.truth_json);
  } catch (const json::exception&) {
    return out;
  }
  if (!truth.contains("people") || !truth["people"].is_array()) return out;
  for (const auto& tp : truth["people"]) {
    const json& j = tp.value("joints", json::object());
    Vec3 head, neck, pelvis;
    if (!point(j, "head", &head) || !point(j, "neck", &neck) || !point(j, "pelvis", &pelvis))
      continue;
    // The presence person this body is: the nearest face to the truth head.
    std::string who;
    double best = 0.5;
    for (const auto& [pid, p] : people) {
      const double d =
          std::hypot(p.position.x - head.x, p.position.y - head.y, p.position.z - head.z);
      if (d < best) best = d, who = pid;
    }
    if (who.empty()) continue;
    auto last = last_.find(who);
    if (last != last_.end() && frame.time_us - last->second < period_us_) continue;
    json joints = json::array();
    auto add = [&](const char* name, const Vec3& v) {
      joints.push_back({{"name", name}, {"position", position(v)}});
    };
    add("HipCenter", pelvis);
    Vec3 spine{(pelvis.x + neck.x) / 2, (pelvis.y + neck.y) / 2, (pelvis.z + neck.z) / 2};
    (void)point(j, "spine", &spine);  // the truth's own mid-trunk joint when it has one
    add("Spine", spine);
    add("ShoulderCenter", neck);
    add("Head", head);
    bool complete = true;
    for (const auto& [side, k] : {std::pair{"Left", "_l"}, std::pair{"Right", "_r"}}) {
      const std::pair<const char*, const char*> limbs[] = {
          {"Shoulder", "shoulder"}, {"Elbow", "elbow"}, {"Wrist", "wrist"}, {"Hand", "hand"},
          {"Hip", "hip"},           {"Knee", "knee"},   {"Ankle", "foot"},  {"Foot", "foot"}};
      for (const auto& [kinect, sim] : limbs) {
        Vec3 v;
        if (!point(j, (std::string(sim) + k).c_str(), &v)) {
          complete = false;
          continue;
        }
        add((std::string(kinect) + side).c_str(), v);
      }
    }
    if (!complete) continue;
    last_[who] = frame.time_us;
    Event e;
    e.type = "body.skeleton";
    e.occurred_at = frame.time_us;
    e.payload = {{"person_id", who}, {"joint_set", "kinect20"}, {"up", "z"}, {"joints", joints}};
    out.push_back(std::move(e));
  }
  for (auto it = last_.begin(); it != last_.end();)
    it = people.count(it->first) ? std::next(it) : last_.erase(it);
  return out;
}

}  // namespace hri
