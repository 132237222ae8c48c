#include "perception/hands/hands_stage.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "perception/hands/hand_depth.h"
#include "storage/events/hands_events.h"

namespace hri {
namespace {

constexpr std::int64_t kNever = std::numeric_limits<std::int64_t>::min() / 2;

Point3 point(const Vec3& v) { return {v.x, v.y, v.z}; }

Event gesture_event(const std::string& person_id, const std::string& user, const MotionGesture& g) {
  GestureMotion m;
  m.person_id = person_id;
  m.hand = to_string(g.hand);
  m.name = g.name;
  m.owner = g.owner;
  m.prs = g.prs;
  m.error = g.error;
  m.start_at = g.start_us;
  m.end_at = g.end_us;
  for (const auto& c : g.candidates) m.candidates.push_back({c.name, c.owner, c.prs, c.error});
  Event e;
  e.type = kGestureMotion;
  e.occurred_at = g.start_us;  // DESIGN "Time": when it happened, not when it was known
  e.payload = m;
  if (!user.empty()) e.user_id = user;
  return e;
}

// Where the posture recogniser looks: the tracker's estimate, refined by the detector by depth
// (4.1-4.2) in a window around it. A hand presented for a posture is in front of the body, so
// the nearest thick-enough surface near the tracked hand is the palm and fingers even when the
// tracker's estimate sits on the forearm; without such a surface the tracker's estimate stands.
HandObservation posture_hand(const Frame& frame, const HandState& h, const HandsOptions& o) {
  HandObservation obs{h.u_px, h.v_px, h.depth_m};
  const double z = h.depth_m > 0 ? h.depth_m : h.camera_m.z;
  if (z <= 0) return obs;
  const double half = 0.5 * o.posture_window_m * frame.camera.fx / z;
  HandDepthOptions d;
  d.roi = PixelBox{h.u_px - half, h.v_px - half, 2 * half, 2 * half};
  auto found = detect_hand_by_depth(frame, d);
  if (found.ok() && found->found && std::abs(found->depth_m - z) <= o.posture_window_m)
    obs = {found->u, found->v, found->depth_m};
  return obs;
}

double ms_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count();
}

}  // namespace

struct HandsStage::Person {
  std::unique_ptr<HandTracker> tracker;
  std::array<std::unique_ptr<MotionGestureRecognizer>, 2> motion;
  std::array<std::unique_ptr<PostureRecognizer>, 2> posture;
  std::int64_t sets_version = -1;
  std::string user;  // whose own sets apply ("" generic only)
  std::array<std::int64_t, 2> hand_emit_us{kNever, kNever};
  std::array<bool, 2> was_tracked{false, false};
  std::array<std::string, 2> posture_key;  // the stable posture last reported, "" none
  std::array<std::int64_t, 2> posture_emit_us{kNever, kNever};
  std::array<std::string, 2> run_key;  // the result of the current run of frames
  std::array<std::int64_t, 2> run_start_us{0, 0};
  std::array<HandState, 2> latest{};  // the last process()'s estimates
  // A hand still raised from a capture that just ended (a live teaching): its posture is the
  // demonstration, not a sign to the robot, until the hand comes down. Without this, a person
  // who taught their own "stop" and was still holding it was read as stopping the robot.
  std::array<bool, 2> demonstrating{false, false};
};

struct HandsStage::Capture {
  explicit Capture(int max_frames) : shots(max_frames) {}
  double duration_s = 0;
  double wait_raised_s = 0, settle_s = 0;
  std::int64_t created_us = -1;         // first frame time seen
  std::int64_t start_us = -1;           // the capture's start (first frame, or first raised hand)
  EvenSample<HandCapture::Shot> shots;  // spread over the whole capture
  HandCapture result;
  std::promise<Result<HandCapture>> promise;
};

Result<std::unique_ptr<HandsStage>> HandsStage::create(const HandsOptions& options) {
  if (options.hand_rate_hz <= 0)
    return Status::InvalidArgument("hands: hand_rate_hz must be positive");
  if (options.posture_repeat_s <= 0)
    return Status::InvalidArgument("hands: posture_repeat_s must be positive");
  if (!(options.motion_threshold_scale > 0))
    return Status::InvalidArgument("hands: motion_threshold_scale must be positive");
  // Check the tracker options once, so a bad configuration fails at start-up, not per person.
  auto probe = HandTracker::create(options.tracker, options.seed);
  if (!probe.ok()) return probe.status().with_context("hand tracker");
  auto stage = std::unique_ptr<HandsStage>(new HandsStage(options));
  if (Status s = stage->set_postures(generic_posture_templates()); !s.ok())
    return s.with_context("the generic posture templates");
  if (Status s = stage->set_gestures(builtin_gesture_definitions()); !s.ok())
    return s.with_context("the built-in gesture definitions");
  return stage;
}

HandsStage::HandsStage(const HandsOptions& options) : options_(options), next_seed_(options.seed) {}

HandsStage::~HandsStage() {
  std::lock_guard lock(mu_);
  for (auto& c : captures_)
    c->promise.set_value(Status::Unavailable("perception stopped before the capture ended"));
}

Status HandsStage::set_postures(std::vector<PostureTemplate> templates) {
  PostureRecognizer check(options_.posture);
  if (Status s = check.set_templates(templates); !s.ok()) return s;
  std::lock_guard lock(mu_);
  postures_ = std::move(templates);
  stats_.posture_templates = static_cast<std::int64_t>(postures_.size());
  ++sets_version_;
  return Status::Ok();
}

Status HandsStage::set_gestures(std::vector<GestureDefinition> definitions) {
  MotionGestureRecognizer check(HandSide::kRight, options_.motion);
  if (Status s = check.set_definitions(definitions); !s.ok()) return s;
  std::lock_guard lock(mu_);
  gestures_ = std::move(definitions);
  stats_.gesture_definitions = static_cast<std::int64_t>(gestures_.size());
  ++sets_version_;
  return Status::Ok();
}

void HandsStage::set_identity(const std::string& person_id, const std::string& user_id) {
  std::lock_guard lock(mu_);
  if (user_id.empty())
    identity_.erase(person_id);
  else
    identity_[person_id] = user_id;
}

HandsStage::Stats HandsStage::stats() const {
  std::lock_guard lock(mu_);
  return stats_;
}

void HandsStage::refresh_sets(Person& p) {
  std::vector<PostureTemplate> postures;
  std::vector<GestureDefinition> gestures;
  {
    std::lock_guard lock(mu_);
    if (p.sets_version == sets_version_) return;
    p.sets_version = sets_version_;
    postures = postures_;
    gestures = gestures_;
  }
  // Tracked positions are noisier than the ones the generic definitions were shaped on.
  if (options_.motion_threshold_scale != 1.0) {
    for (GestureDefinition& d : gestures)
      for (GestureStateDef& st : d.states)
        st.threshold_m = options_.motion_threshold_scale * st.threshold_m;
  }
  // Both sets were checked when they were handed in.
  for (int side = 0; side < 2; ++side) {
    (void)p.posture[side]->set_templates(postures);
    (void)p.motion[side]->set_definitions(gestures);
  }
}

std::future<Result<HandCapture>> HandsStage::capture(double duration_s, int max_frames,
                                                     double wait_raised_s, double settle_s) {
  auto c = std::make_unique<Capture>(max_frames);
  c->duration_s = std::max(0.1, duration_s);
  c->wait_raised_s = std::max(0.0, wait_raised_s);
  c->settle_s = std::clamp(settle_s, 0.0, c->duration_s);
  auto f = c->promise.get_future();
  std::lock_guard lock(mu_);
  captures_.push_back(std::move(c));
  return f;
}

void HandsStage::feed_captures(const FramePtr& frame, const std::string& person_id,
                               const std::array<HandState, 2>& hands,
                               const std::array<bool, 2>& raised) {
  std::lock_guard lock(mu_);
  for (auto it = captures_.begin(); it != captures_.end();) {
    Capture& c = **it;
    const std::int64_t t = frame->time_us;
    if (c.created_us < 0) c.created_us = t;
    // The more raised hand (the right one first), if the nearest person has one.
    const int side = person_id.empty() ? -1 : (raised[1] ? 1 : (raised[0] ? 0 : -1));
    if (c.start_us < 0) {
      if (c.wait_raised_s <= 0 || side >= 0) {
        c.start_us = t;
      } else if (t - c.created_us >= static_cast<std::int64_t>(c.wait_raised_s * 1e6)) {
        c.promise.set_value(Status::InvalidArgument(
            "no raised hand was seen within " + std::to_string(int(c.wait_raised_s)) +
            " s: hold the posture in front of the chest, facing the robot"));
        it = captures_.erase(it);
        continue;
      } else {
        ++it;
        continue;
      }
    }
    ++c.result.frames;
    if (!person_id.empty()) {
      if (c.result.person_id.empty()) c.result.person_id = person_id;
      if (c.result.person_id == person_id) {
        for (int s = 0; s < 2; ++s)
          if (hands[s].tracked)
            c.result.trajectories[s].push_back({t, camera_to_gesture_frame(hands[s].camera_m)});
        // The more raised hand's frame, at the point the recogniser looks (posture_hand): a
        // template taught from the tracker's own estimate, which may sit on the wrist, would be
        // cut from another region than the one matched against it.
        if (side >= 0 && t - c.start_us >= static_cast<std::int64_t>(c.settle_s * 1e6)) {
          HandState at = hands[side];
          const HandObservation obs = posture_hand(*frame, at, options_);
          at.u_px = obs.u_px;
          at.v_px = obs.v_px;
          at.depth_m = obs.depth_m;
          c.shots.offer({frame, at});
        }
      }
    }
    if (frame->time_us - c.start_us >= static_cast<std::int64_t>(c.duration_s * 1e6)) {
      if (c.result.person_id.empty()) {
        c.promise.set_value(Status::Unavailable("nobody was in view of the camera during the " +
                                                std::to_string(c.duration_s) + " s capture"));
      } else {
        if (c.result.person_id == person_id) {
          auto pit = people_.find(person_id);
          if (pit != people_.end())
            for (int s = 0; s < 2; ++s) pit->second->demonstrating[s] = raised[s];
        }
        c.result.shots = c.shots.take();
        c.promise.set_value(std::move(c.result));
      }
      it = captures_.erase(it);
    } else {
      ++it;
    }
  }
}

std::vector<Event> HandsStage::process(const FramePtr& frame_ptr,
                                       const std::map<std::string, PersonState>& people) {
  std::vector<Event> out;
  if (!options_.enabled || !frame_ptr) return out;
  const Frame& frame = *frame_ptr;
  const std::int64_t t = frame.time_us;
  const auto period_us = static_cast<std::int64_t>(1e6 / options_.hand_rate_hz);
  const auto repeat_us = static_cast<std::int64_t>(options_.posture_repeat_s * 1e6);
  double tracker_ms = 0, posture_ms = 0;
  std::int64_t tracked = 0, postures = 0, gestures = 0;
  std::string nearest;
  double nearest_z = std::numeric_limits<double>::infinity();
  std::array<HandState, 2> nearest_hands{};
  std::array<bool, 2> nearest_raised{false, false};

  auto event = [&](const char* type, nlohmann::json payload, std::int64_t at,
                   const std::string& user) {
    Event e;
    e.type = type;
    e.occurred_at = at;
    e.payload = std::move(payload);
    if (!user.empty()) e.user_id = user;
    out.push_back(std::move(e));
  };
  auto motion_event = [&](const std::string& person_id, const std::string& user,
                          const MotionGesture& g) {
    out.push_back(gesture_event(person_id, user, g));
    ++gestures;
  };

  for (const auto& [person_id, state] : people) {
    auto& slot = people_[person_id];
    if (!slot) {
      auto p = std::make_unique<Person>();
      auto tr = HandTracker::create(options_.tracker, next_seed_++);
      if (!tr.ok()) {  // cannot happen: the options were checked in create()
        people_.erase(person_id);
        continue;
      }
      p->tracker = std::move(*tr);
      for (int side = 0; side < 2; ++side) {
        p->motion[side] =
            std::make_unique<MotionGestureRecognizer>(static_cast<HandSide>(side), options_.motion);
        p->posture[side] = std::make_unique<PostureRecognizer>(options_.posture);
      }
      slot = std::move(p);
    }
    Person& p = *slot;
    refresh_sets(p);
    std::string user;
    {
      std::lock_guard lock(mu_);
      auto it = identity_.find(person_id);
      if (it != identity_.end()) user = it->second;
    }
    if (user != p.user) {
      p.user = user;
      for (int side = 0; side < 2; ++side) {
        p.motion[side]->set_person(user);
        p.posture[side]->set_person(user);
      }
    }

    HandTrackerInput in;
    if (state.face_visible) in.face = PixelBox{state.box.x, state.box.y, state.box.w, state.box.h};
    in.head_camera_m = state.camera_position;
    const auto t0 = std::chrono::steady_clock::now();
    auto hands = p.tracker->update(frame, in);
    tracker_ms += ms_since(t0);
    if (!hands.ok()) continue;  // a frame of the wrong shape: presence has already said so
    p.latest = *hands;

    std::array<bool, 2> raised{false, false};
    for (int side = 0; side < 2; ++side) {
      const HandState& h = (*hands)[side];
      if (h.tracked) {
        ++tracked;
        if (t - p.hand_emit_us[side] >= period_us - 5000) {
          HandTracked ht;
          ht.person_id = person_id;
          ht.hand = to_string(h.side);
          ht.tracked = true;
          ht.position = point(h.room_m);
          ht.camera_position = point(h.camera_m);
          ht.u = h.u_px;
          ht.v = h.v_px;
          ht.confidence = std::clamp(h.confidence, 0.0, 1.0);
          ht.frame = frame.index;
          event(kHandTracked, ht, t, user);
          p.hand_emit_us[side] = t;
        }
      } else if (p.was_tracked[side]) {
        HandTracked ht;
        ht.person_id = person_id;
        ht.hand = to_string(static_cast<HandSide>(side));
        ht.tracked = false;
        ht.frame = frame.index;
        event(kHandTracked, ht, t, user);
        p.hand_emit_us[side] = kNever;
      }
      p.was_tracked[side] = h.tracked;

      if (auto g = p.motion[side]->push(t, camera_to_gesture_frame(h.camera_m), h.tracked))
        motion_event(person_id, user, *g);

      raised[side] = h.tracked && state.position.z - h.room_m.z <= options_.raised_below_face_m &&
                     std::hypot(h.room_m.x - state.position.x, h.room_m.y - state.position.y) <=
                         options_.posture_reach_m &&
                     std::hypot(h.room_m.x - state.position.x, h.room_m.y - state.position.y,
                                h.room_m.z - state.position.z) >= options_.posture_face_clear_m &&
                     (options_.posture_front_m <= 0 || state.camera_position.z <= 0 ||
                      state.camera_position.z - h.camera_m.z >= options_.posture_front_m);
      if (!raised[side]) p.demonstrating[side] = false;
      if (!raised[side] || p.demonstrating[side]) {
        p.posture[side]->reset();
        p.posture_key[side].clear();
        p.run_key[side].clear();
        continue;
      }
      const auto t1 = std::chrono::steady_clock::now();
      auto r = p.posture[side]->recognize(frame, posture_hand(frame, h, options_));
      posture_ms += ms_since(t1);
      if (!r.ok() || !r->hand_found) {
        p.posture_key[side].clear();
        p.run_key[side].clear();
        continue;
      }
      const std::string key = r->name + "\n" + r->variant + "\n" + r->owner;
      if (key != p.run_key[side]) {
        p.run_key[side] = key;
        p.run_start_us[side] = t;
      }
      if (!r->stable) {
        p.posture_key[side].clear();
        continue;
      }
      if (key == p.posture_key[side] && t - p.posture_emit_us[side] < repeat_us) continue;
      GesturePosture gp;
      gp.person_id = person_id;
      gp.hand = to_string(h.side);
      gp.name = r->name;
      gp.variant = r->variant;
      gp.owner = r->owner == kGenericOwner ? "" : r->owner;  // events: "" is generic
      gp.stable_frames = std::max(1, r->stable_frames);
      gp.position = point(h.room_m);
      std::vector<PostureTemplateScore> scores;
      for (const auto& s : r->scores)
        scores.push_back(
            {s.name, s.variant, s.owner == kGenericOwner ? "" : s.owner, s.score, s.prs});
      std::sort(scores.begin(), scores.end(),
                [](const PostureTemplateScore& a, const PostureTemplateScore& b) {
                  return a.score < b.score;
                });
      if (scores.size() > 5) scores.resize(5);
      gp.scores = std::move(scores);
      event(kGesturePosture, gp, p.run_start_us[side], user);
      p.posture_key[side] = key;
      p.posture_emit_us[side] = t;
      ++postures;
    }
    if (state.camera_position.z < nearest_z) {
      nearest_z = state.camera_position.z;
      nearest = person_id;
      nearest_hands = *hands;
      nearest_raised = raised;
    }
  }

  // People who left: their open gestures end now.
  for (auto it = people_.begin(); it != people_.end();) {
    if (people.count(it->first)) {
      ++it;
      continue;
    }
    for (int side = 0; side < 2; ++side)
      while (auto g = it->second->motion[side]->flush(t))
        motion_event(it->first, it->second->user, *g);
    it = people_.erase(it);
  }

  feed_captures(frame_ptr, nearest, nearest_hands, nearest_raised);
  std::lock_guard lock(mu_);
  const double n = static_cast<double>(++stats_.frames);
  stats_.hands_tracked += tracked;
  stats_.postures += postures;
  stats_.gestures += gestures;
  stats_.tracker_ms += (tracker_ms - stats_.tracker_ms) / n;
  stats_.posture_ms += (posture_ms - stats_.posture_ms) / n;
  return out;
}

std::map<std::string, std::array<HandState, 2>> HandsStage::latest_hands() const {
  std::map<std::string, std::array<HandState, 2>> out;
  for (const auto& [person_id, p] : people_) out[person_id] = p->latest;
  return out;
}

std::vector<Event> HandsStage::flush(std::int64_t at_us) {
  std::vector<Event> out;
  for (auto& [person_id, p] : people_) {
    for (int side = 0; side < 2; ++side) {
      while (auto g = p->motion[side]->flush(at_us))
        out.push_back(gesture_event(person_id, p->user, *g));
    }
  }
  people_.clear();
  return out;
}

}  // namespace hri
