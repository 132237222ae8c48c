#include "perception/pointing/pointing_stage.h"

#include <chrono>
#include <cmath>

namespace hri {
namespace {

Point3 point(const Vec3& v) { return {v.x, v.y, v.z}; }
Vec3 vec(const Point3& p) { return {p.x, p.y, p.z}; }
bool zero(const Point3& p) { return p.x == 0 && p.y == 0 && p.z == 0; }
bool unit_interval(double c) { return c >= 0 && c <= 1; }

// A finished group as its event: occurred_at = output time − duration (DESIGN "Time").
Event vector_event(const std::string& person_id, HandSide side, const char* method,
                   const StableGroup& g, std::int64_t output_us, const StabilityOptions& o) {
  PointingVector pv;
  pv.person_id = person_id;
  pv.method = method;
  pv.hand = to_string(side);
  pv.origin = point(g.origin);
  pv.direction = point(g.direction);
  pv.duration_s = g.duration_s;
  pv.variance = g.variance;
  pv.quality = pointing_quality(g.duration_s, g.variance, o);
  pv.eye = point(g.eye);
  pv.floor = floor_spot(g.origin, g.direction);
  pv.output_at = output_us;
  Event e;
  e.type = kPointingVector;
  e.occurred_at = output_us - static_cast<std::int64_t>(std::llround(g.duration_s * 1e6));
  e.payload = pv;
  return e;
}

}  // namespace

struct PointingStage::Hand {
  explicit Hand(const StabilityOptions& o) : eye_hand(o), forearm(o) {}
  StableGrouper eye_hand, forearm;
};

struct PointingStage::Person {
  explicit Person(const StabilityOptions& o) : hands{Hand(o), Hand(o)} {}
  std::array<Hand, 2> hands;
};

Status check_gaze_sample(const GazeSample& g) {
  if (g.person_id.empty()) return Status::InvalidArgument("gaze sample: person_id is empty");
  if (zero(g.head_direction) && zero(g.gaze_direction))
    return Status::InvalidArgument(
        "gaze sample: head_direction and gaze_direction are both zero vectors");
  if (!unit_interval(g.head_confidence))
    return Status::InvalidArgument("gaze sample: head_confidence " +
                                   std::to_string(g.head_confidence) + " is outside [0, 1]");
  if (!unit_interval(g.gaze_confidence))
    return Status::InvalidArgument("gaze sample: gaze_confidence " +
                                   std::to_string(g.gaze_confidence) + " is outside [0, 1]");
  if (g.delay_ms < 0) return Status::InvalidArgument("gaze sample: delay_ms is negative");
  return Status::Ok();
}

Result<std::unique_ptr<PointingStage>> PointingStage::create(const PointingOptions& o) {
  const StabilityOptions& s = o.stability;
  if (!(s.group_deg > 0) || !(s.min_hold_s >= 0) || s.median_window < 1)
    return Status::InvalidArgument(
        "pointing: group_deg must be positive, min_hold_s non-negative, median_window >= 1");
  if (!(s.max_duration_s > 0) || !(s.min_variance_rad2 > 0))
    return Status::InvalidArgument("pointing: MAX_D and MIN_v (5.5) must be positive");
  if (!(o.min_eigen_ratio >= 1))
    return Status::InvalidArgument("pointing: min_eigen_ratio must be at least 1");
  if (o.ransac.iterations < 1 || o.ransac.sample < 3 || !(o.ransac.inlier_m > 0))
    return Status::InvalidArgument(
        "pointing: RANSAC needs iterations >= 1, sample >= 3 and a positive inlier distance");
  return std::unique_ptr<PointingStage>(new PointingStage(o));
}

PointingStage::PointingStage(const PointingOptions& options) : options_(options) {}
PointingStage::~PointingStage() = default;

Status PointingStage::observe_gaze(const GazeSample& g, std::int64_t occurred_at_us) {
  if (Status s = check_gaze_sample(g); !s.ok()) return s;
  if (zero(g.eye_position)) return Status::Ok();  // nothing for the eye-hand line
  std::lock_guard lock(mu_);
  gaze_[g.person_id] = {vec(g.eye_position), occurred_at_us};
  return Status::Ok();
}

PointingStage::Stats PointingStage::stats() const {
  std::lock_guard lock(mu_);
  return stats_;
}

std::vector<Event> PointingStage::process(
    const Frame& frame, const std::map<std::string, PersonState>& people,
    const std::map<std::string, std::array<HandState, 2>>& hands) {
  std::vector<Event> out;
  samples_.clear();
  if (!options_.enabled) return out;
  const auto t0 = std::chrono::steady_clock::now();
  const std::int64_t t = frame.time_us;
  const CameraModel& cam = frame.camera;
  const Vec3 cam_centre = cam.centre();
  std::int64_t fits = 0, rejected = 0;

  auto emit = [&](const std::string& person_id, HandSide side, const char* method,
                  const StableGroup& g, std::int64_t output_us) {
    out.push_back(vector_event(person_id, side, method, g, output_us, options_.stability));
  };

  std::map<std::string, Gaze> gaze;
  {
    std::lock_guard lock(mu_);
    gaze = gaze_;
  }

  for (const auto& [person_id, state] : people) {
    auto& slot = people_[person_id];
    if (!slot) slot = std::make_unique<Person>(options_.stability);
    Person& p = *slot;
    auto hit = hands.find(person_id);
    // The eye end: a fresh tracker eye position, else the face centre moved up to the eyes.
    Vec3 eye = state.position + Vec3{0, 0, options_.eye_up_m};
    if (auto g = gaze.find(person_id);
        g != gaze.end() &&
        std::abs(static_cast<double>(t - g->second.at_us)) <= options_.gaze_fresh_s * 1e6)
      eye = g->second.eye;
    for (int side = 0; side < 2; ++side) {
      Hand& hd = p.hands[side];
      const HandSide hs = static_cast<HandSide>(side);
      HandState h;
      if (hit != hands.end()) h = hit->second[side];
      PointingSample smp;
      smp.person_id = person_id;
      smp.hand = hs;
      smp.t_us = t;
      smp.hand_m = h.room_m;
      smp.eye_m = eye;
      if (h.tracked && norm(h.room_m - eye) >= options_.min_hand_face_m) {
        const Vec3 eh = h.room_m - eye;
        if (options_.eye_hand_enabled) smp.eye_hand = (1.0 / norm(eh)) * eh;
        // The forearm only while the hand is raised away from the body's axis.
        if (options_.forearm_enabled &&
            angle_deg(eh, Vec3{0, 0, -1}) > options_.stability.meaningful_deg) {
          const auto pts =
              forearm_points(frame, h.camera_m, state.camera_position, options_.forearm);
          smp.forearm_points = static_cast<int>(pts.size());
          if (!pts.empty()) {
            RansacOptions ro = options_.ransac;
            ro.seed = options_.ransac.seed + fits_++;
            auto fit = fit_line_ransac(pts, ro);
            if (fit.ok()) {
              ++fits;
              smp.eigen_ratio = fit->eigen_ratio();
              if (fit->eigen_ratio() >= options_.min_eigen_ratio) {
                const Vec3 dir_cam = fix_sign(fit->direction, state.camera_position, h.camera_m);
                smp.forearm = cam.to_room(dir_cam) - cam_centre;
              } else {
                ++rejected;
              }
            }
          }
        }
      }
      if (auto g = hd.eye_hand.push(t, smp.eye_hand, h.room_m, eye))
        emit(person_id, hs, "eye_hand", *g, t);
      if (auto g = hd.forearm.push(t, smp.forearm, h.room_m, eye))
        emit(person_id, hs, "forearm", *g, t);
      samples_.push_back(smp);
    }
  }
  // People who left: their open groups end now.
  for (auto it = people_.begin(); it != people_.end();) {
    if (people.count(it->first)) {
      ++it;
      continue;
    }
    for (Event& e : finish_person(it->first, *it->second, t)) out.push_back(std::move(e));
    it = people_.erase(it);
  }
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::lock_guard lock(mu_);
  const double n = static_cast<double>(++stats_.frames);
  stats_.vectors += static_cast<std::int64_t>(out.size());
  stats_.forearm_fits += fits;
  stats_.forearm_rejected += rejected;
  stats_.ms += (ms - stats_.ms) / n;
  return out;
}

std::vector<Event> PointingStage::finish_person(const std::string& person_id, Person& p,
                                                std::int64_t at_us) {
  std::vector<Event> out;
  for (int side = 0; side < 2; ++side) {
    const HandSide hs = static_cast<HandSide>(side);
    const std::pair<StableGrouper*, const char*> groupers[] = {
        {&p.hands[side].eye_hand, "eye_hand"}, {&p.hands[side].forearm, "forearm"}};
    for (const auto& [grouper, method] : groupers) {
      if (auto g = grouper->finish())
        out.push_back(vector_event(person_id, hs, method, *g, at_us, options_.stability));
    }
  }
  return out;
}

std::vector<Event> PointingStage::flush(std::int64_t at_us) {
  std::vector<Event> out;
  for (auto& [person_id, p] : people_)
    for (Event& e : finish_person(person_id, *p, at_us)) out.push_back(std::move(e));
  people_.clear();
  return out;
}

}  // namespace hri
