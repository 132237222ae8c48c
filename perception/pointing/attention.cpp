#include "perception/pointing/attention.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "perception/pointing/pointing_stage.h"  // check_gaze_sample
#include "perception/vision/skin_model.h"

namespace hri {
namespace {

constexpr double kDeg = 180.0 / std::numbers::pi;

Point3 point(const Vec3& v) { return {v.x, v.y, v.z}; }
Vec3 vec(const Point3& p) { return {p.x, p.y, p.z}; }
Vec3 unit(Vec3 v) {
  const double n = norm(v);
  return n > 0 ? (1.0 / n) * v : v;
}
double wrap_deg(double a) {
  a = std::fmod(a, 360.0);
  if (a <= -180) a += 360;
  if (a > 180) a -= 360;
  return a;
}
double heading_deg(Vec3 v) { return std::atan2(v.y, v.x) * kDeg; }
double pitch_down_deg(Vec3 v) { return std::atan2(-v.z, std::hypot(v.x, v.y)) * kDeg; }

// A finished group as its event: occurred_at = output time − duration (DESIGN "Time").
Event attention_event(const std::string& person_id, const char* source, const StableGroup& g,
                      std::int64_t output_us, const StabilityOptions& o) {
  AttentionVector av;
  av.person_id = person_id;
  av.source = source;
  av.origin = point(g.eye);
  av.direction = point(g.direction);
  av.duration_s = g.duration_s;
  av.variance = g.variance;
  av.quality = pointing_quality(g.duration_s, g.variance, o);
  av.output_at = output_us;
  Event e;
  e.type = kAttentionVector;
  e.occurred_at = output_us - static_cast<std::int64_t>(std::llround(g.duration_s * 1e6));
  e.payload = av;
  return e;
}

}  // namespace

Vec3 direction_from_yaw_pitch(double yaw_deg, double pitch_deg) {
  const double y = yaw_deg / kDeg, p = pitch_deg / kDeg;
  return {std::cos(p) * std::cos(y), std::cos(p) * std::sin(y), -std::sin(p)};
}

std::optional<AttentionSample> combine_head_gaze(const GazeSample& s, Vec3 tracker,
                                                 const AttentionOptions& o) {
  const Vec3 v1 = vec(s.head_direction), v2 = vec(s.gaze_direction);
  const bool head = norm(v1) > 0, gaze = norm(v2) > 0;
  const double c1 = head ? s.head_confidence : 0, c2 = gaze ? s.gaze_confidence : 0;
  if (c1 < o.min_confidence && c2 < o.min_confidence) return std::nullopt;
  AttentionSample a;
  a.origin = norm(vec(s.eye_position)) > 0 ? vec(s.eye_position) : vec(s.head_position);
  if (!head) {  // the gaze alone (c2 is above the minimum here)
    a.direction = unit(v2);
    a.confidence = c2;
    a.gaze_used = true;
    return a;
  }
  const bool frontal = angle_deg(v1, tracker - vec(s.head_position)) <= o.frontal_deg;
  if (!gaze || !frontal) {
    if (c1 < o.min_confidence) return std::nullopt;
    a.direction = unit(v1);
    a.confidence = c1;
    return a;
  }
  // 6.1. Both under the minimum was refused above, so c1 + c2 > 0 unless the minimum is 0.
  const double w1 = c1 + c2 > 0 ? c1 / (c1 + c2) : 0.5, w2 = 1 - w1;
  a.direction = unit(w1 * unit(v1) + w2 * unit(v2));
  a.confidence = w1 * c1 + w2 * c2;
  a.gaze_used = true;
  return a;
}

std::optional<HeadPoseEstimate> estimate_head_pose(const Frame& frame, const PersonState& person,
                                                   const SkinModel& skin,
                                                   const HeadPoseOptions& o) {
  const CameraModel& cam = frame.camera;
  const Vec3 fc = person.camera_position;
  if (!(fc.z > 0) || frame.depth_mm.empty() || frame.bgr.empty()) return std::nullopt;
  const Vec3 c0 = fc + o.head_radius_m * unit(fc);
  const auto [ax_r, ax_d, ax_f] = cam.axes();
  const Vec3 up_cam{ax_r.z, ax_d.z, ax_f.z};  // room +z in camera coordinates
  const double reach = o.head_radius_m + 0.06;
  const auto pc = cam.project(c0);
  const int half = static_cast<int>(std::ceil(cam.fx * reach / c0.z));
  const int u0 = std::max(0, static_cast<int>(pc[0]) - half);
  const int u1 = std::min(cam.width - 1, static_cast<int>(pc[0]) + half);
  const int v0 = std::max(0, static_cast<int>(pc[1]) - half);
  const int v1 = std::min(cam.height - 1, static_cast<int>(pc[1]) + half);
  const int stride = std::max(1, o.stride_px);
  Vec3 sum_h, sum_s;
  int nh = 0, ns = 0;
  for (int v = v0; v <= v1; v += stride) {
    for (int u = u0; u <= u1; u += stride) {
      const std::uint16_t mm = frame.depth_at(u, v);
      if (mm == 0) continue;
      const Vec3 p = cam.unproject(u, v, mm * 1e-3);
      const Vec3 q = p - c0;
      if (dot(q, q) > reach * reach || dot(q, up_cam) < -o.below_centre_m) continue;
      sum_h = sum_h + p;
      ++nh;
      const std::size_t i = (static_cast<std::size_t>(v) * cam.width + u) * 3;
      if (skin.is_skin(frame.bgr[i], frame.bgr[i + 1], frame.bgr[i + 2])) {
        sum_s = sum_s + p;
        ++ns;
      }
    }
  }
  if (ns < std::max(1, o.min_skin_points)) return std::nullopt;
  const Vec3 mean_h = (1.0 / nh) * sum_h, mean_s = (1.0 / ns) * sum_s;
  const Vec3 centre_cam = mean_h + (o.head_radius_m / 2) * unit(mean_h);
  const Vec3 centre = cam.to_room(centre_cam);
  const Vec3 raw = cam.to_room(mean_s) - cam.to_room(centre_cam);
  const Vec3 sight = cam.centre() - centre;
  HeadPoseEstimate h;
  h.centre = centre;
  h.head_points = nh;
  h.skin_points = ns;
  h.sight_yaw_deg = heading_deg(sight);
  h.sight_pitch_deg = pitch_down_deg(sight);
  h.raw_yaw_deg = wrap_deg(heading_deg(raw) - h.sight_yaw_deg);
  h.raw_pitch_deg = pitch_down_deg(raw) - h.sight_pitch_deg;
  h.yaw_deg = wrap_deg(h.sight_yaw_deg + o.yaw_gain * h.raw_yaw_deg);
  h.pitch_deg = std::clamp(h.sight_pitch_deg + o.pitch_gain * h.raw_pitch_deg + o.pitch_offset_deg,
                           -89.0, 89.0);
  h.direction = direction_from_yaw_pitch(h.yaw_deg, h.pitch_deg);
  const Vec3 forward_flat = direction_from_yaw_pitch(h.yaw_deg, 0);
  h.eye = centre + 0.07 * forward_flat + Vec3{0, 0, 0.02};
  const double share = static_cast<double>(ns) / nh;
  h.confidence = o.max_confidence * std::min(1.0, share / std::max(1e-6, o.full_skin_share));
  return h;
}

// One person's stream of directions from one source.
struct AttentionStage::Stream {
  explicit Stream(const StabilityOptions& o) : grouper(o) {}
  StableGrouper grouper;
  std::int64_t last_us = 0;  // time of the last sample pushed (0: none yet)
  bool open = false;         // a direction was pushed since the last finish
};

Result<std::unique_ptr<AttentionStage>> AttentionStage::create(const AttentionOptions& o) {
  const StabilityOptions& s = o.stability;
  if (!(s.group_deg > 0) || !(s.min_hold_s >= 0) || s.median_window < 1)
    return Status::InvalidArgument(
        "attention: group_deg must be positive, min_hold_s non-negative, median_window >= 1");
  if (!(s.max_duration_s > 0) || !(s.min_variance_rad2 > 0))
    return Status::InvalidArgument("attention: MAX_D and MIN_v (5.5) must be positive");
  if (o.head_pose_median_window < 1)
    return Status::InvalidArgument("attention: head_pose_median_window must be >= 1");
  if (!(o.min_confidence >= 0 && o.min_confidence <= 1))
    return Status::InvalidArgument("attention: min_confidence must be in [0, 1]");
  if (!(o.frontal_deg >= 0 && o.frontal_deg <= 180))
    return Status::InvalidArgument("attention: frontal_deg must be in [0, 180]");
  if (!(o.head_pose.head_radius_m > 0) || !(o.head_pose.max_confidence >= 0) ||
      !(o.head_pose.max_confidence <= 1))
    return Status::InvalidArgument(
        "attention: head_radius_m must be positive and max_confidence in [0, 1]");
  auto skin = SkinModel::builtin();
  if (!skin.ok()) return skin.status().with_context("attention: skin model");
  return std::unique_ptr<AttentionStage>(
      new AttentionStage(o, std::make_unique<SkinModel>(std::move(*skin))));
}

AttentionStage::AttentionStage(const AttentionOptions& options, std::unique_ptr<SkinModel> skin)
    : options_(options), skin_(std::move(skin)) {}
AttentionStage::~AttentionStage() = default;

Status AttentionStage::observe_gaze(const GazeSample& g, std::int64_t occurred_at_us) {
  const Status s = check_gaze_sample(g);
  std::lock_guard lock(mu_);
  if (!s.ok()) {
    ++stats_.gaze_refused;
    return s;
  }
  if (queue_.size() >= options_.max_queued_samples) {
    ++stats_.gaze_late;
    return Status::Busy("attention: too many gaze samples waiting");
  }
  ++stats_.gaze_samples;
  queue_.push_back({g, occurred_at_us});
  last_arrival_[g.person_id] = Clock::now();
  return Status::Ok();
}

AttentionStage::Stats AttentionStage::stats() const {
  std::lock_guard lock(mu_);
  return stats_;
}

std::vector<Event> AttentionStage::finish_stale_tracker_streams(Clock::time_point now) {
  std::vector<Event> out;
  std::map<std::string, Clock::time_point> arrivals;
  {
    std::lock_guard lock(mu_);
    arrivals = last_arrival_;
  }
  for (auto& [person_id, st] : tracker_) {
    if (!st->open) continue;
    auto a = arrivals.find(person_id);
    if (a != arrivals.end() &&
        std::chrono::duration<double>(now - a->second).count() < options_.tracker_timeout_s)
      continue;
    st->open = false;
    if (auto g = st->grouper.finish())
      out.push_back(
          attention_event(person_id, "gaze_tracker", *g, st->last_us, options_.stability));
  }
  return out;
}

std::vector<Event> AttentionStage::process(const Frame& frame,
                                           const std::map<std::string, PersonState>& people) {
  std::vector<Event> out;
  last_.clear();
  if (!options_.enabled) return out;
  const auto t0 = Clock::now();
  const StabilityOptions& so = options_.stability;
  std::int64_t discarded = 0, late = 0, estimates = 0;

  // The tracker's samples, in occurrence order.
  std::deque<Queued> queued;
  std::map<std::string, Clock::time_point> arrivals;
  {
    std::lock_guard lock(mu_);
    queued.swap(queue_);
    arrivals = last_arrival_;
  }
  std::stable_sort(queued.begin(), queued.end(),
                   [](const Queued& a, const Queued& b) { return a.at_us < b.at_us; });
  const Vec3 tracker = options_.tracker_position.value_or(frame.camera.centre());
  for (const Queued& q : queued) {
    auto& slot = tracker_[q.sample.person_id];
    if (!slot) slot = std::make_unique<Stream>(so);
    Stream& st = *slot;
    const std::int64_t t = q.at_us;
    if (st.last_us != 0 && t < st.last_us) {
      ++late;
      continue;
    }
    // A long silence ends the group at its last sample, even if the next sample agrees with it.
    if (st.open && (t - st.last_us) * 1e-6 > so.max_gap_s) {
      if (auto g = st.grouper.finish())
        out.push_back(attention_event(q.sample.person_id, "gaze_tracker", *g, st.last_us, so));
      st.open = false;
    }
    const auto a = combine_head_gaze(q.sample, tracker, options_);
    std::optional<StableGroup> g;
    if (!a) {
      ++discarded;
      g = st.grouper.push(t, std::nullopt, {}, {});
    } else {
      g = st.grouper.push(t, a->direction, a->origin, a->origin);
      st.open = true;
    }
    if (g) out.push_back(attention_event(q.sample.person_id, "gaze_tracker", *g, t, so));
    st.last_us = t;
  }
  for (Event& e : finish_stale_tracker_streams(Clock::now())) out.push_back(std::move(e));

  // The built-in estimate for whoever no tracker is following.
  const std::int64_t t = frame.time_us;
  if (options_.head_pose.enabled) {
    for (const auto& [person_id, state] : people) {
      auto& slot = head_[person_id];
      if (!slot) {
        StabilityOptions ho = so;
        ho.median_window = options_.head_pose_median_window;
        slot = std::make_unique<Stream>(ho);
      }
      Stream& st = *slot;
      std::optional<HeadPoseEstimate> h;
      auto a = arrivals.find(person_id);
      const bool tracked =
          a != arrivals.end() &&
          std::chrono::duration<double>(t0 - a->second).count() < options_.tracker_priority_s;
      if (!tracked && state.face_visible)
        h = estimate_head_pose(frame, state, *skin_, options_.head_pose);
      std::optional<StableGroup> g;
      if (h && h->confidence >= options_.min_confidence) {
        ++estimates;
        last_[person_id] = *h;
        g = st.grouper.push(t, h->direction, h->eye, h->eye);
      } else {
        g = st.grouper.push(t, std::nullopt, {}, {});
      }
      st.last_us = t;
      if (g) out.push_back(attention_event(person_id, "head_pose", *g, t, so));
    }
  }
  // People who left: their open head-pose groups end now.
  for (auto it = head_.begin(); it != head_.end();) {
    if (people.count(it->first)) {
      ++it;
      continue;
    }
    if (auto g = it->second->grouper.finish())
      out.push_back(attention_event(it->first, "head_pose", *g, t, so));
    it = head_.erase(it);
  }

  const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  std::lock_guard lock(mu_);
  const double n = static_cast<double>(++stats_.frames);
  stats_.gaze_discarded += discarded;
  stats_.gaze_late += late;
  stats_.head_estimates += estimates;
  stats_.vectors += static_cast<std::int64_t>(out.size());
  stats_.ms += (ms - stats_.ms) / n;
  return out;
}

std::vector<Event> AttentionStage::flush(std::int64_t at_us) {
  std::vector<Event> out;
  const StabilityOptions& so = options_.stability;
  for (auto& [person_id, st] : tracker_)
    if (auto g = st->grouper.finish())
      out.push_back(attention_event(person_id, "gaze_tracker", *g, st->last_us, so));
  tracker_.clear();
  for (auto& [person_id, st] : head_)
    if (auto g = st->grouper.finish())
      out.push_back(attention_event(person_id, "head_pose", *g, at_us, so));
  head_.clear();
  std::lock_guard lock(mu_);
  stats_.vectors += static_cast<std::int64_t>(out.size());
  return out;
}

}  // namespace hri
