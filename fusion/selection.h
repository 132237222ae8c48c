// Object selection by pointing and attention (thesis 5.4 and 6.2.2; the Pointing issue): the
// pointing-method preferences per person (5.3, 5.4; the generic table is Table 5-4), the PRS that
// each object is pointed at (5.6-5.8) and looked at (6.2), and learning the preferences from
// confirmed selections (the profile.pointing facet). Pure functions and a fold; no clock.
//
// Angles: p(obj | m) = N(x) = exp(−x²/2)/√(2π) (5.8) with x the angle between the hand-object
// line and the vector divided by the method's angular scale (SelectionParams), so that one scale
// unit of error costs what one σ costs; 6.2 likewise with the eye-object line. An object is
// aimed at by its centre (WorldObject::centre(): its base position raised by half its height),
// which also gives its height level; its distance level is the horizontal distance between that
// centre and the person.
//
// Thread: PointingProfiles belongs to its owner's thread (the fusion thread for reducers).
#pragma once

#include <array>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "fusion/world.h"
#include "storage/events/pointing_events.h"
#include "storage/events/reducer.h"

namespace hri {

enum class PointingMethod { kEyeHand = 0, kForearm = 1 };
enum class HeightLevel { kLow = 0, kMedium = 1, kHigh = 2 };    // < 0.7 m, 0.7-1.5, > 1.5 m
enum class DistanceLevel { kNear = 0, kMiddle = 1, kFar = 2 };  // < 1.5 m, 1.5-3, > 3 m

std::optional<PointingMethod> parse_pointing_method(std::string_view s);  // eye_hand | forearm
std::string_view to_string(PointingMethod m);
std::string_view to_string(HeightLevel h);
std::string_view to_string(DistanceLevel d);
std::optional<HeightLevel> parse_height_level(std::string_view s);
std::optional<DistanceLevel> parse_distance_level(std::string_view s);
HeightLevel height_level(double z_m);             // of the object's centre above the floor
DistanceLevel distance_level(double distance_m);  // from the person (horizontal)

// C_{m,j,k}: correct selections per method, height level j, distance level k.
struct PreferenceCounts {
  std::array<std::array<std::array<double, 3>, 3>, 2> c{};  // [method][height][distance]
  double total(PointingMethod m) const;
};

// The generic preferences for people without their own (Table 5-4, Kinect), as counts that give
// the table's ratios.
const PreferenceCounts& generic_preferences();

// 5.4: p_u(m; j, k) = C_{m,j,k} / Σ_m C_{m,j,k}; when the person has no count at (j, k) it
// falls back to their overall 5.3, and without any count to the generic table.
double method_preference(const PreferenceCounts& person, PointingMethod m, HeightLevel j,
                         DistanceLevel k);
// 5.7: p(m) = q · p_u(m; j, k) of one vector of a gesture, for a target at levels (j, k);
// nullopt for a method this model has no preference for.
std::optional<double> method_weight(const PointingVector& v, const PreferenceCounts& person,
                                    HeightLevel j, DistanceLevel k);

struct SelectionParams {
  double eye_hand_scale_deg = 12;  // angular scale of x in 5.8 (Table 5-2's mean eye-hand error)
  double forearm_scale_deg = 20;   // (Table 5-2's mean forearm error)
  double attention_scale_deg = 15;
  size_t top_n = 5;  // candidates kept in a SelectionResult
};

struct ObjectPrs {
  std::string object_id;
  double prs = 0;  // not normalised (5.6 / 6.2)
  // Per method (pointing) or for the one vector (attention): the angle (degrees) between the
  // vector and the hand-object / eye-object line, p(m) = q · p(m; j, k), p(obj | m).
  struct Term {
    std::string method;  // eye_hand | forearm | attention
    double angle_deg = 0, p_method = 0, p_given = 0;
  };
  std::vector<Term> terms;
};

struct SelectionResult {
  std::vector<ObjectPrs> all;  // every object, in object-id order
  std::vector<ObjectPrs> top;  // the best top_n, best first (ties by object id)
};

// 5.6-5.8 over every object of `world`, from the vectors of one pointing gesture (one per
// method it was recognised by; usually eye_hand and forearm). `person` is the pointing person's
// position (for the distance level); `prefs` their counts (generic_preferences() if unknown).
SelectionResult pointing_prs(const std::vector<PointingVector>& gesture, const WorldState& world,
                             const Point3& person, const PreferenceCounts& prefs,
                             const SelectionParams& params = {});
// 6.2: p(obj) = q · N(θ / scale) with θ the angle between the eye-object line and the attention
// direction.
SelectionResult attention_prs(const AttentionVector& attention, const WorldState& world,
                              const SelectionParams& params = {});

// The angle (degrees, 0..180) between `direction` and the line from `from` to `to`; 180 for a
// zero direction, 0 when `to` is `from`. `direction` need not be unit length.
double angle_to_deg(const Point3& from, const Point3& direction, const Point3& to);

// What a confirmed selection teaches (5.3-5.4): for each vector of the gesture whose smallest
// angle was to the confirmed object, one profile.pointing "count" at that object's levels
// (learned_from "confirmation"). A vector whose smallest angle ties between the confirmed object
// and another counts. Empty when no vector picked it, or when the object is not in `world`.
// Vectors of an unknown method are skipped (as in pointing_prs).
std::vector<ProfilePointing> learn_from_confirmation(const std::vector<PointingVector>& gesture,
                                                     const WorldState& world, const Point3& person,
                                                     std::string_view confirmed_object);

// Per-person counts folded from profile.pointing (count / clear), dropped on user.erased. A
// profile.pointing without a user_id, with an unknown method / level or a count <= 0 changes
// nothing (apply returns false).
class PointingProfiles {
 public:
  bool apply(const Event& e);  // true when it changed
  // The person's counts; generic_preferences() for "" or a person without counts.
  const PreferenceCounts& counts_for(std::string_view user_id) const;
  const std::map<std::string, PreferenceCounts, std::less<>>& users() const { return users_; }
  // {"users": {uid: {"counts": [{"method","height","distance","correct"}, ...]}}} (non-zero
  // cells only); from_json(to_json()) gives equal counts. Corruption for a bad snapshot (the
  // state is then unchanged).
  nlohmann::json to_json() const;
  Status from_json(const nlohmann::json& j);

 private:
  std::map<std::string, PreferenceCounts, std::less<>> users_;
};

// The projection "pointing_profiles" (GET /api/v1/projections/pointing_profiles): PointingProfiles
// as a reducer; derives nothing.
class PointingProfilesModel final : public Reducer {
 public:
  std::string_view name() const override { return "pointing_profiles"; }
  void apply(const Event& e, std::vector<Event>*) override { profiles_.apply(e); }
  nlohmann::json snapshot() const override { return profiles_.to_json(); }
  Status restore(const nlohmann::json& j) override { return profiles_.from_json(j); }
  const PointingProfiles& profiles() const { return profiles_; }

 private:
  PointingProfiles profiles_;
};

}  // namespace hri
