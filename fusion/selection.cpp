#include "fusion/selection.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "fusion/event_user.h"

namespace hri {
namespace {

constexpr char kUserErased[] = "user.erased";  // the People issue's type

// Table 5-4 (Kinect): the eye/face-hand share of the two methods' preference; rows are the
// distance levels (near, middle, far), columns the height levels (low, medium, high). The
// forearm's share is 1 minus it (the table's second numbers).
constexpr double kTable54EyeHand[3][3] = {
    {0.6019, 0.5657, 0.7759},  // near
    {0.6113, 0.5753, 0.7683},  // middle
    {0.8398, 0.8187, 0.9231},  // far
};

double normal_pdf(double x) { return std::exp(-0.5 * x * x) / std::sqrt(2 * std::numbers::pi); }

double norm(const Point3& p) { return std::sqrt(p.x * p.x + p.y * p.y + p.z * p.z); }

double horizontal_distance(const Point3& a, const Point3& b) {
  return std::hypot(a.x - b.x, a.y - b.y);
}

double scale_deg(PointingMethod m, const SelectionParams& p) {
  return m == PointingMethod::kEyeHand ? p.eye_hand_scale_deg : p.forearm_scale_deg;
}

void rank(SelectionResult* r, size_t top_n) {
  r->top = r->all;  // object-id order, so a stable sort breaks ties by id
  std::stable_sort(r->top.begin(), r->top.end(),
                   [](const ObjectPrs& a, const ObjectPrs& b) { return a.prs > b.prs; });
  if (r->top.size() > top_n) r->top.resize(top_n);
}

}  // namespace

std::optional<PointingMethod> parse_pointing_method(std::string_view s) {
  if (s == "eye_hand") return PointingMethod::kEyeHand;
  if (s == "forearm") return PointingMethod::kForearm;
  return std::nullopt;
}

std::string_view to_string(PointingMethod m) {
  return m == PointingMethod::kEyeHand ? "eye_hand" : "forearm";
}

std::string_view to_string(HeightLevel h) {
  switch (h) {
    case HeightLevel::kLow:
      return "low";
    case HeightLevel::kMedium:
      return "medium";
    case HeightLevel::kHigh:
      return "high";
  }
  return "medium";
}

std::string_view to_string(DistanceLevel d) {
  switch (d) {
    case DistanceLevel::kNear:
      return "near";
    case DistanceLevel::kMiddle:
      return "middle";
    case DistanceLevel::kFar:
      return "far";
  }
  return "middle";
}

std::optional<HeightLevel> parse_height_level(std::string_view s) {
  if (s == "low") return HeightLevel::kLow;
  if (s == "medium") return HeightLevel::kMedium;
  if (s == "high") return HeightLevel::kHigh;
  return std::nullopt;
}

std::optional<DistanceLevel> parse_distance_level(std::string_view s) {
  if (s == "near") return DistanceLevel::kNear;
  if (s == "middle") return DistanceLevel::kMiddle;
  if (s == "far") return DistanceLevel::kFar;
  return std::nullopt;
}

HeightLevel height_level(double z_m) {
  if (z_m < 0.7) return HeightLevel::kLow;
  if (z_m > 1.5) return HeightLevel::kHigh;
  return HeightLevel::kMedium;
}

DistanceLevel distance_level(double distance_m) {
  if (distance_m < 1.5) return DistanceLevel::kNear;
  if (distance_m > 3.0) return DistanceLevel::kFar;
  return DistanceLevel::kMiddle;
}

double PreferenceCounts::total(PointingMethod m) const {
  double t = 0;
  for (const auto& row : c[static_cast<int>(m)])
    for (double v : row) t += v;
  return t;
}

const PreferenceCounts& generic_preferences() {
  static const PreferenceCounts generic = [] {
    PreferenceCounts p;
    for (int h = 0; h < 3; ++h) {
      for (int d = 0; d < 3; ++d) {
        const double eye = kTable54EyeHand[d][h];
        p.c[0][h][d] = eye * 100;
        p.c[1][h][d] = (1 - eye) * 100;
      }
    }
    return p;
  }();
  return generic;
}

double method_preference(const PreferenceCounts& person, PointingMethod m, HeightLevel j,
                         DistanceLevel k) {
  const int mi = static_cast<int>(m), ji = static_cast<int>(j), ki = static_cast<int>(k);
  const double cell = person.c[0][ji][ki] + person.c[1][ji][ki];
  if (cell > 0) return person.c[mi][ji][ki] / cell;  // 5.4
  const double all =
      person.total(PointingMethod::kEyeHand) + person.total(PointingMethod::kForearm);
  if (all > 0) return person.total(m) / all;  // 5.3
  const PreferenceCounts& g = generic_preferences();
  return g.c[mi][ji][ki] / (g.c[0][ji][ki] + g.c[1][ji][ki]);
}

std::optional<double> method_weight(const PointingVector& v, const PreferenceCounts& person,
                                    HeightLevel j, DistanceLevel k) {
  const auto m = parse_pointing_method(v.method);
  if (!m) return std::nullopt;
  return v.quality * method_preference(person, *m, j, k);
}

double angle_to_deg(const Point3& from, const Point3& direction, const Point3& to) {
  const Point3 w{to.x - from.x, to.y - from.y, to.z - from.z};
  if (norm(direction) == 0) return 180;  // no direction points at nothing
  if (norm(w) == 0) return 0;            // the object is at the line's origin
  const Point3 cross{direction.y * w.z - direction.z * w.y, direction.z * w.x - direction.x * w.z,
                     direction.x * w.y - direction.y * w.x};
  const double dot = direction.x * w.x + direction.y * w.y + direction.z * w.z;
  return std::atan2(norm(cross), dot) * 180 / std::numbers::pi;
}

SelectionResult pointing_prs(const std::vector<PointingVector>& gesture, const WorldState& world,
                             const Point3& person, const PreferenceCounts& prefs,
                             const SelectionParams& params) {
  SelectionResult r;
  r.all.reserve(world.objects().size());
  for (const auto& [id, obj] : world.objects()) {
    ObjectPrs o;
    o.object_id = id;
    const Point3 centre = obj.centre();
    const HeightLevel j = height_level(centre.z);
    const DistanceLevel k = distance_level(horizontal_distance(centre, person));
    for (const PointingVector& v : gesture) {
      const auto m = parse_pointing_method(v.method);
      const auto pm = method_weight(v, prefs, j, k);
      if (!m || !pm) continue;  // a method this model has no preference for
      ObjectPrs::Term t;
      t.method = std::string(to_string(*m));
      t.angle_deg = angle_to_deg(v.origin, v.direction, centre);
      t.p_method = *pm;                                             // 5.7
      t.p_given = normal_pdf(t.angle_deg / scale_deg(*m, params));  // 5.8
      o.prs += t.p_method * t.p_given;                              // 5.6
      o.terms.push_back(std::move(t));
    }
    r.all.push_back(std::move(o));
  }
  rank(&r, params.top_n);
  return r;
}

SelectionResult attention_prs(const AttentionVector& attention, const WorldState& world,
                              const SelectionParams& params) {
  SelectionResult r;
  r.all.reserve(world.objects().size());
  for (const auto& [id, obj] : world.objects()) {
    ObjectPrs o;
    o.object_id = id;
    ObjectPrs::Term t;
    t.method = "attention";
    t.angle_deg = angle_to_deg(attention.origin, attention.direction, obj.centre());
    t.p_method = attention.quality;
    t.p_given = normal_pdf(t.angle_deg / params.attention_scale_deg);
    o.prs = t.p_method * t.p_given;  // 6.2
    o.terms.push_back(std::move(t));
    r.all.push_back(std::move(o));
  }
  rank(&r, params.top_n);
  return r;
}

std::vector<ProfilePointing> learn_from_confirmation(const std::vector<PointingVector>& gesture,
                                                     const WorldState& world, const Point3& person,
                                                     std::string_view confirmed_object) {
  std::vector<ProfilePointing> out;
  const WorldObject* confirmed = world.object(confirmed_object);
  if (!confirmed) return out;
  const Point3 centre = confirmed->centre();
  for (const PointingVector& v : gesture) {
    const auto m = parse_pointing_method(v.method);
    if (!m) continue;
    const double to_confirmed = angle_to_deg(v.origin, v.direction, centre);
    bool smallest = true;  // ties count: the vector did not pick another object
    for (const auto& [id, obj] : world.objects())
      if (id != confirmed->id && angle_to_deg(v.origin, v.direction, obj.centre()) < to_confirmed)
        smallest = false;
    if (!smallest) continue;
    ProfilePointing p;
    p.op = "count";
    p.method = std::string(to_string(*m));
    p.height = std::string(to_string(height_level(centre.z)));
    p.distance = std::string(to_string(distance_level(horizontal_distance(centre, person))));
    p.correct = 1;
    p.learned_from = "confirmation";
    out.push_back(std::move(p));
  }
  return out;
}

bool PointingProfiles::apply(const Event& e) {
  if (e.type == kUserErased) return users_.erase(event_user_id(e)) > 0;
  if (e.type != kProfilePointing) return false;
  const std::string uid = e.user_id.value_or("");
  if (uid.empty()) return false;
  ProfilePointing p;
  try {
    p = e.payload.get<ProfilePointing>();
  } catch (const nlohmann::json::exception&) {
    return false;  // the catalogue validated the payload; only a foreign schema version gets here
  }
  if (p.op == "clear") return users_.erase(uid) > 0;
  if (p.op != "count" || p.correct <= 0) return false;
  const auto m = parse_pointing_method(p.method);
  const auto h = parse_height_level(p.height);
  const auto d = parse_distance_level(p.distance);
  if (!m || !h || !d) return false;
  users_[uid].c[static_cast<int>(*m)][static_cast<int>(*h)][static_cast<int>(*d)] += p.correct;
  return true;
}

const PreferenceCounts& PointingProfiles::counts_for(std::string_view user_id) const {
  auto it = users_.find(user_id);
  return it == users_.end() ? generic_preferences() : it->second;
}

nlohmann::json PointingProfiles::to_json() const {
  nlohmann::json users = nlohmann::json::object();
  for (const auto& [uid, counts] : users_) {
    nlohmann::json cells = nlohmann::json::array();
    for (int m = 0; m < 2; ++m)
      for (int h = 0; h < 3; ++h)
        for (int d = 0; d < 3; ++d)
          if (counts.c[m][h][d] != 0)
            cells.push_back({{"method", to_string(static_cast<PointingMethod>(m))},
                             {"height", to_string(static_cast<HeightLevel>(h))},
                             {"distance", to_string(static_cast<DistanceLevel>(d))},
                             {"correct", counts.c[m][h][d]}});
    users[uid] = {{"counts", std::move(cells)}};
  }
  return {{"users", std::move(users)}};
}

Status PointingProfiles::from_json(const nlohmann::json& j) {
  std::map<std::string, PreferenceCounts, std::less<>> users;
  try {
    for (const auto& [uid, u] : j.at("users").items()) {
      PreferenceCounts& counts = users[uid];
      for (const auto& cell : u.at("counts")) {
        const auto m = parse_pointing_method(cell.at("method").get<std::string>());
        const auto h = parse_height_level(cell.at("height").get<std::string>());
        const auto d = parse_distance_level(cell.at("distance").get<std::string>());
        if (!m || !h || !d)
          return Status::Corruption("pointing profiles snapshot: a bad cell for " + uid);
        counts.c[static_cast<int>(*m)][static_cast<int>(*h)][static_cast<int>(*d)] =
            cell.at("correct").get<double>();
      }
    }
  } catch (const nlohmann::json::exception& e) {
    return Status::Corruption(std::string("pointing profiles snapshot: ") + e.what());
  }
  users_ = std::move(users);
  return Status::Ok();
}

}  // namespace hri
