#include "fusion/world.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <utility>

namespace hri {
namespace {

bool same(const Point3& a, const Point3& b) { return a.x == b.x && a.y == b.y && a.z == b.z; }

bool same(const WorldObject& a, const WorldObject& b) {
  return a.id == b.id && a.type == b.type && a.colour == b.colour && same(a.position, b.position) &&
         same(a.size, b.size) && a.movable == b.movable && a.place == b.place;
}

bool same(const WorldPlace& a, const WorldPlace& b) {
  return a.name == b.name && a.x == b.x && a.y == b.y && a.yaw_deg == b.yaw_deg;
}

// Degrees in (-180, 180].
double wrap_deg(double d) {
  d = std::fmod(d, 360.0);
  if (d > 180) d -= 360;
  if (d <= -180) d += 360;
  return d;
}

}  // namespace

void to_json(nlohmann::json& j, const WorldObject& o) {
  j = {{"object_id", o.id}, {"type", o.type},       {"colour", o.colour}, {"position", o.position},
       {"size", o.size},    {"movable", o.movable}, {"place", o.place}};
}

void from_json(const nlohmann::json& j, WorldObject& o) {
  o = WorldObject{};
  o.id = j.at("object_id").get<std::string>();
  o.type = j.at("type").get<std::string>();
  o.colour = j.value("colour", "");
  o.position = j.at("position").get<Point3>();
  o.size = j.value("size", Point3{0.1, 0.1, 0.1});
  o.movable = j.value("movable", true);
  o.place = j.value("place", "");
}

void to_json(nlohmann::json& j, const WorldPlace& p) {
  j = {{"name", p.name}, {"x", p.x}, {"y", p.y}, {"yaw_deg", p.yaw_deg}};
}

void from_json(const nlohmann::json& j, WorldPlace& p) {
  p = WorldPlace{};
  p.name = j.at("name").get<std::string>();
  p.x = j.at("x").get<double>();
  p.y = j.at("y").get<double>();
  p.yaw_deg = j.value("yaw_deg", 0.0);
}

bool WorldState::reads(std::string_view type) {
  return type == kObjectRegistered || type == kObjectMoved || type == kObjectRemoved ||
         type == kPlaceDefined || type == kPlaceRemoved || type == kRobotPose;
}

bool WorldState::apply(const Event& e) {
  if (!reads(e.type)) return false;
  try {
    if (e.type == kObjectRegistered) {
      const auto r = e.payload.get<ObjectRegistered>();
      if (r.object_id.empty()) return false;
      WorldObject o{r.object_id, r.type, r.colour, r.position, r.size, r.movable, r.place};
      auto [it, inserted] = objects_.try_emplace(r.object_id, o);
      if (inserted) return true;
      if (same(it->second, o)) return false;
      it->second = std::move(o);
      return true;
    }
    if (e.type == kObjectMoved) {
      const auto m = e.payload.get<ObjectMoved>();
      auto it = objects_.find(m.object_id);
      if (it == objects_.end()) return false;  // moving what was never registered: ignored
      WorldObject moved = it->second;
      moved.position = m.position;
      if (m.place) moved.place = *m.place;
      if (same(moved, it->second)) return false;
      it->second = std::move(moved);
      return true;
    }
    if (e.type == kObjectRemoved) {
      return objects_.erase(e.payload.get<ObjectRemoved>().object_id) > 0;
    }
    if (e.type == kPlaceDefined) {
      const auto d = e.payload.get<PlaceDefined>();
      if (d.name.empty()) return false;
      WorldPlace p{d.name, d.x, d.y, d.yaw_deg};
      auto [it, inserted] = places_.try_emplace(d.name, p);
      if (inserted) return true;
      if (same(it->second, p)) return false;
      it->second = p;
      return true;
    }
    if (e.type == kPlaceRemoved) {
      return places_.erase(e.payload.get<PlaceRemoved>().name) > 0;
    }
    // robot.pose: kept in occurred_at order (the navigation stack may post late); among equal
    // times the one appended later comes later, so it wins in robot_pose_at.
    const auto pose = e.payload.get<RobotPose>();
    auto at = std::upper_bound(poses_.begin(), poses_.end(), e.occurred_at,
                               [](Micros t, const auto& p) { return t < p.first; });
    if (poses_.size() >= kMaxPoses && at == poses_.begin()) return false;  // older than all kept
    poses_.insert(at, {e.occurred_at, pose});
    if (poses_.size() > kMaxPoses) poses_.erase(poses_.begin());
    return true;
  } catch (const nlohmann::json::exception&) {
    return false;  // the catalogue validated the payload; only a foreign schema version gets here
  }
}

const WorldObject* WorldState::object(std::string_view id) const {
  auto it = objects_.find(std::string(id));
  return it == objects_.end() ? nullptr : &it->second;
}

const WorldPlace* WorldState::place(std::string_view name) const {
  auto it = places_.find(std::string(name));
  return it == places_.end() ? nullptr : &it->second;
}

std::optional<RobotPose> WorldState::robot_pose_at(Micros t) const {
  if (poses_.empty()) return std::nullopt;
  auto it = std::upper_bound(poses_.begin(), poses_.end(), t,
                             [](Micros x, const auto& p) { return x < p.first; });
  if (it == poses_.begin()) return poses_.front().second;
  return std::prev(it)->second;
}

CameraPose WorldState::camera_pose_at(Micros t, const CameraMount& mount) const {
  const RobotPose r = robot_pose_at(t).value_or(RobotPose{});
  const double yaw = r.yaw_deg * std::numbers::pi / 180.0;
  const double c = std::cos(yaw), s = std::sin(yaw);
  CameraPose p;
  p.x = r.x + c * mount.x - s * mount.y;
  p.y = r.y + s * mount.x + c * mount.y;
  p.height_m = mount.height_m;
  p.yaw_deg = wrap_deg(r.yaw_deg + mount.yaw_deg);
  p.tilt_deg = mount.tilt_deg;
  return p;
}

nlohmann::json WorldState::to_json() const {
  nlohmann::json objects = nlohmann::json::array(), places = nlohmann::json::array();
  for (const auto& [id, o] : objects_) objects.push_back(o);
  for (const auto& [name, p] : places_) places.push_back(p);
  nlohmann::json poses = nlohmann::json::array();
  for (const auto& [at, p] : poses_) poses.push_back({at, p.x, p.y, p.yaw_deg});
  nlohmann::json robot = nullptr;
  if (!poses_.empty()) {
    const auto& [at, p] = poses_.back();
    robot = {{"x", p.x}, {"y", p.y}, {"yaw_deg", p.yaw_deg}, {"at", at}};
  }
  return {{"objects", std::move(objects)},
          {"places", std::move(places)},
          {"robot", std::move(robot)},
          {"poses", std::move(poses)}};
}

Status WorldState::from_json(const nlohmann::json& j) {
  WorldState s;
  try {
    for (const auto& o : j.at("objects")) {
      auto obj = o.get<WorldObject>();
      s.objects_[obj.id] = std::move(obj);
    }
    for (const auto& p : j.at("places")) {
      auto place = p.get<WorldPlace>();
      s.places_[place.name] = std::move(place);
    }
    for (const auto& p : j.value("poses", nlohmann::json::array())) {
      RobotPose pose{p.at(1).get<double>(), p.at(2).get<double>(), p.at(3).get<double>()};
      s.poses_.emplace_back(p.at(0).get<Micros>(), pose);
    }
  } catch (const nlohmann::json::exception& e) {
    return Status::Corruption(std::string("world snapshot: ") + e.what());
  }
  if (!std::is_sorted(s.poses_.begin(), s.poses_.end(),
                      [](const auto& a, const auto& b) { return a.first < b.first; }))
    return Status::Corruption("world snapshot: poses are not in time order");
  *this = std::move(s);
  return Status::Ok();
}

void WorldModel::apply(const Event& e, std::vector<Event>*) { state_.apply(e); }

}  // namespace hri
