#include "perception/presence.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "storage/events/sensing_events.h"

namespace hri {
namespace {

Point3 point(Vec3 v) { return {v.x, v.y, v.z}; }
PixelBox pixel_box(const FaceBox& b) { return {b.x, b.y, b.w, b.h}; }

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

constexpr std::size_t kHeightWindow = 30;  // per-frame height estimates kept for the median
constexpr double kFaceWidthM = 0.16;       // a face's width, for the probe window's size

}  // namespace

PresenceTracker::PresenceTracker(const PresenceOptions& options)
    : options_(options), rng_(options.id_seed != 0 ? options.id_seed : std::random_device{}()) {}

std::string PresenceTracker::new_id(const char* prefix) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%s-%08llx", prefix,
                static_cast<unsigned long long>(rng_() & 0xffffffffULL));
  return buf;
}

bool PresenceTracker::body_present(const Frame& frame, const Person& p) const {
  // Where the person's face was, seen from where the camera is now (the robot may have moved).
  const Vec3 c = frame.camera.to_camera(p.state.position);
  if (c.z <= 0.2) return false;
  const auto [u, v] = frame.camera.project(c);
  const double size = kFaceWidthM * frame.camera.fx / c.z;
  // The face's box and the neck and shoulders below it: the back of the head or the body when
  // the face is turned away or hidden.
  const int x0 = std::max(0, static_cast<int>(u - size / 2));
  const int x1 = std::min(frame.width() - 1, static_cast<int>(u + size / 2));
  const int y0 = std::max(0, static_cast<int>(v - size / 2));
  const int y1 = std::min(frame.height() - 1, static_cast<int>(v + 1.5 * size));
  if (x0 > x1 || y0 > y1) return false;
  return mostly_at_depth(frame, x0, x1, y0, y1, size, c.z);
}

bool PresenceTracker::mostly_at_depth(const Frame& frame, int x0, int x1, int y0, int y1,
                                      double face_px, double depth_m) const {
  const double band_mm = options_.body_depth_band_m * 1000.0;
  const double expect_mm = depth_m * 1000.0;
  int inside = 0, total = 0;
  const int step = std::max(1, static_cast<int>(face_px / 12));
  for (int y = y0; y <= y1; y += step)
    for (int x = x0; x <= x1; x += step) {
      ++total;
      const std::uint16_t d = frame.depth_at(x, y);
      if (d != 0 && std::abs(d - expect_mm) <= band_mm) ++inside;
    }
  return total > 0 && inside >= options_.body_min_fraction * total;
}

bool PresenceTracker::torso_present(const Frame& frame, const Vec3& face_camera) const {
  const Vec3& c = face_camera;
  if (c.z <= 0.2) return false;
  const auto [u, v] = frame.camera.project(c);
  const double size = kFaceWidthM * frame.camera.fx / c.z;
  // The chest: from below the chin (1.5 face widths under the face centre) to 4 widths, two
  // widths across. Off the image (a face at the bottom edge), nothing can be said: pass.
  const int x0 = std::max(0, static_cast<int>(u - size));
  const int x1 = std::min(frame.width() - 1, static_cast<int>(u + size));
  const int y0 = static_cast<int>(v + 1.5 * size);
  const int y1 = std::min(frame.height() - 1, static_cast<int>(v + 4 * size));
  if (x0 > x1 || y0 > y1 || y0 >= frame.height()) return true;
  return mostly_at_depth(frame, x0, x1, y0, y1, size, c.z);
}

Event PresenceTracker::left_event(const Person& p, const std::string& reason) const {
  Event e;
  e.type = kPersonLeft;
  e.occurred_at = p.state.last_seen_us;
  e.payload = PersonLeft{p.state.person_id,
                         p.state.face_id,
                         reason,
                         point(p.state.position),
                         p.state.last_seen_us,
                         static_cast<double>(p.state.last_seen_us - p.state.first_seen_us) / 1e6};
  return e;
}

std::vector<Event> PresenceTracker::update(const Frame& frame,
                                           const std::vector<FaceObservation>& faces) {
  std::vector<Event> out;
  const std::int64_t now = frame.time_us;
  const double min_gap_us = 0.85e6 / options_.face_rate_hz;  // 10 Hz from 30 fps: every 3rd
  std::map<std::string, bool> face_seen;                     // person id → a track covers them
  std::map<int, Track> live;

  for (const FaceObservation& f : faces) {
    const Vec3 room = frame.camera.to_room(f.camera_position);
    // No face is at the floor or above a tall person's head: a face-like patch on furniture.
    if (f.depth_m > 0 &&
        (room.z < options_.min_face_height_m || room.z > options_.max_face_height_m))
      continue;
    auto known = tracks_.find(f.track);
    Track t;
    if (known != tracks_.end() && all_.count(known->second.person_id)) {
      t = known->second;
    } else {
      // A new face track: someone present whose face was lost, a duplicate of a face tracked in
      // this frame, or a newcomer.
      const Person* nearest = nullptr;
      double best = options_.same_person_m;
      bool duplicate = false;
      for (const auto& [id, p] : all_) {
        const double d = norm(p.state.position - room);
        if (face_seen.count(id)) {
          // Two heads cannot share a spot on the floor: a box this close (across the floor) to
          // a face tracked in this frame is that person again, or their hand or arm.
          const double across =
              std::hypot(p.state.position.x - room.x, p.state.position.y - room.y);
          // A box below a tracked face, beside it and nearer the camera is in front of that
          // person's body: their raised hand (a beckon, a wave), not a second person.
          const bool hand_like = across < options_.same_person_m &&
                                 p.state.position.z - room.z > options_.hand_below_m &&
                                 f.camera_position.z < p.state.camera_position.z - 0.1;
          if (d < options_.same_person_m / 2 || across < options_.head_apart_m || hand_like)
            duplicate = true;
          continue;
        }
        if (d < best) best = d, nearest = &p;
      }
      if (duplicate) continue;
      t.face_id = new_id("face");
      if (nearest) {
        t.person_id = nearest->state.person_id;
      } else {
        t.person_id = new_id("person");
        Person p;
        p.state.person_id = t.person_id;
        p.state.first_seen_us = now;
        all_[t.person_id] = p;
      }
    }
    Person& p = all_[t.person_id];
    const bool first = p.face_frames == 0;
    ++p.face_frames;
    p.state.face_id = t.face_id;
    p.state.face_visible = true;
    p.state.last_seen_us = now;
    p.state.last_face_us = now;
    p.state.position = room;
    p.state.camera_position = f.camera_position;
    p.state.box = f.box;
    p.heights.push_back(room.z + options_.head_top_m);
    if (p.heights.size() > kHeightWindow) p.heights.erase(p.heights.begin());
    p.state.height_m = median(p.heights);
    face_seen[t.person_id] = true;

    if (first)
      p.appeared =
          PersonAppeared{t.person_id,      t.face_id,        point(room), point(f.camera_position),
                         p.state.height_m, pixel_box(f.box), frame.index};
    if (!p.confirmed) {
      live[f.track] = t;
      if (p.face_frames < options_.confirm_frames) continue;
      // A face above a lying person's height needs a body under it: a red ball on a table was
      // taken for a face (skin-coloured, round), and its neighbours on the table for its hands
      // (the multimodal eval's phantom turn_left postures). Unconfirmed, it is checked again in
      // the next frames.
      if (options_.torso_check_above_m > 0 && room.z >= options_.torso_check_above_m &&
          f.depth_m > 0 && !torso_present(frame, f.camera_position))
        continue;
      // Confirmed: the person appeared when their face was first seen.
      p.confirmed = true;
      Event e;
      e.type = kPersonAppeared;
      e.occurred_at = p.state.first_seen_us;
      e.payload = p.appeared;
      out.push_back(std::move(e));
    }
    if (t.last_emit_us < 0 || now - t.last_emit_us >= min_gap_us) {
      t.last_emit_us = now;
      Event e;
      e.type = kFaceTracked;
      e.occurred_at = now;
      e.payload = FaceTracked{t.person_id,
                              t.face_id,
                              f.detected ? "detected" : "tracking",
                              point(room),
                              point(f.camera_position),
                              p.state.height_m,
                              pixel_box(f.box),
                              std::clamp(f.skin_fraction, 0.0, 1.0),
                              std::clamp(f.confidence, 0.0, 1.0),
                              frame.index};
      out.push_back(std::move(e));
    }
    live[f.track] = t;
  }
  tracks_ = std::move(live);

  // People without a face this frame: still there if their body is; gone after a while unseen.
  for (auto it = all_.begin(); it != all_.end();) {
    Person& p = it->second;
    if (!p.confirmed) {
      // A face seen too briefly to be somebody (a one-frame false detection) goes quietly, unless
      // it keeps being seen within the confirmation window.
      if (now - p.state.first_seen_us > options_.confirm_window_s * 1e6) {
        ++unconfirmed_;
        it = all_.erase(it);
      } else {
        ++it;
      }
      continue;
    }
    if (!face_seen.count(it->first)) {
      p.state.face_visible = false;
      if (body_present(frame, p)) p.state.last_seen_us = now;
      if (now - p.state.last_seen_us >= options_.leave_after_s * 1e6) {
        out.push_back(left_event(p, "not_seen"));
        it = all_.erase(it);
        continue;
      }
    }
    ++it;
  }
  return out;
}

std::map<std::string, PersonState> PresenceTracker::people() const {
  std::map<std::string, PersonState> out;
  for (const auto& [id, p] : all_)
    if (p.confirmed) out[id] = p.state;
  return out;
}

std::vector<Event> PresenceTracker::leave_all(std::int64_t at_us, const std::string& reason) {
  std::vector<Event> out;
  for (auto& [id, p] : all_) {
    if (!p.confirmed) continue;
    Event e = left_event(p, reason);
    e.occurred_at = std::max(at_us, p.state.last_seen_us);
    out.push_back(std::move(e));
  }
  all_.clear();
  tracks_.clear();
  return out;
}

}  // namespace hri
