#include "server/hands_wiring.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "perception/hands/hands_stage.h"
#include "storage/crypto.h"

namespace hri {
namespace {

// Exactly one of `forms` is present in the request.
Result<std::string> which_form(const nlohmann::json& r, std::initializer_list<const char*> forms) {
  std::string found, all;
  for (const char* f : forms) {
    all += all.empty() ? std::string("'") + f + "'" : std::string(", '") + f + "'";
    if (!r.contains(f)) continue;
    if (!found.empty())
      return Status::InvalidArgument("give one of " + all + ", not both '" + found + "' and '" + f +
                                     "'");
    found = f;
  }
  if (found.empty()) return Status::InvalidArgument("the request needs one of " + all);
  return found;
}

Result<double> number(const nlohmann::json& j, const char* key, const std::string& where) {
  if (!j.contains(key) || !j[key].is_number())
    return Status::InvalidArgument(std::string(key) + " must be a number", where + "/" + key);
  const double v = j[key].get<double>();
  if (!std::isfinite(v))
    return Status::InvalidArgument(std::string(key) + " must be finite", where + "/" + key);
  return v;
}

}  // namespace

PerceptionTeacher::PerceptionTeacher(HandsStage* live, TeachingOptions options)
    : live_(live), options_(std::move(options)) {}

Result<HandCapture> PerceptionTeacher::capture(const nlohmann::json& live, double default_s,
                                               const std::function<void()>& ask,
                                               double wait_raised_s, double settle_s) {
  if (!live_)
    return Status::Unavailable("a live demonstration needs the camera, and this server has none");
  double duration = default_s;
  if (!live.is_boolean()) {
    if (!live.is_object())
      return Status::InvalidArgument("live must be true or {\"duration_s\": seconds}", "/live");
    if (live.contains("duration_s")) {
      auto d = number(live, "duration_s", "/live");
      if (!d.ok()) return d.status();
      if (*d < 0.5 || *d > 20)
        return Status::InvalidArgument("duration_s must be within 0.5..20 s", "/live/duration_s");
      duration = *d;
    }
  }
  // The reply must come within the API's 30 s: a long capture waits less for the raise.
  wait_raised_s = std::min(wait_raised_s, std::max(0.0, 25.0 - duration));
  if (ask) ask();
  auto f = live_->capture(duration, options_.max_frames, wait_raised_s, settle_s);
  // Frames arrive in the camera's time; allow for a slow pipeline, not for a dead one.
  if (f.wait_for(std::chrono::duration<double>(wait_raised_s + duration + 5.0)) !=
      std::future_status::ready)
    return Status::Unavailable("no frames arrived from the camera during the live capture");
  return f.get();
}

Result<Taught> PerceptionTeacher::posture(const std::string& user_id, const nlohmann::json& r,
                                          const std::function<void()>& ask) {
  auto form = which_form(r, {"frames", "recording", "live"});
  if (!form.ok()) return form.status();
  const std::string name = r.value("name", "");
  const std::string variant = r.value("variant", "");
  std::vector<FramePtr> frames;
  std::vector<std::optional<HandObservation>> hands;
  Taught t;
  t.taught_from = *form;
  if (*form == "frames") {
    const auto& list = r["frames"];
    if (!list.is_array() || list.empty() || list.size() > 20)
      return Status::InvalidArgument("frames must be a list of 1..20 frames", "/frames");
    for (size_t i = 0; i < list.size(); ++i) {
      const std::string where = "/frames/" + std::to_string(i);
      const auto& f = list[i];
      if (!f.is_object() || !f.contains("colour") || !f["colour"].is_string() ||
          !f.contains("depth") || !f["depth"].is_string())
        return Status::InvalidArgument("a frame needs base64 'colour' and 'depth' images", where);
      auto colour = crypto::from_base64(f["colour"].get<std::string>());
      if (!colour.ok()) return colour.status().with_context("colour", where + "/colour");
      auto depth = crypto::from_base64(f["depth"].get<std::string>());
      if (!depth.ok()) return depth.status().with_context("depth", where + "/depth");
      auto frame = decode_frame(*colour, *depth);
      if (!frame.ok()) return frame.status().with_context("frame " + std::to_string(i), where);
      frames.push_back(std::move(*frame));
      std::optional<HandObservation> h;
      if (f.contains("hand")) {
        auto u = number(f["hand"], "u", where + "/hand");
        auto v = number(f["hand"], "v", where + "/hand");
        auto d = number(f["hand"], "depth_m", where + "/hand");
        if (!u.ok()) return u.status();
        if (!v.ok()) return v.status();
        if (!d.ok()) return d.status();
        h = HandObservation{*u, *v, *d};
      }
      hands.push_back(h);
    }
  } else if (*form == "recording") {
    if (!r["recording"].is_string())
      return Status::InvalidArgument("recording must be the path of a recorded folder",
                                     "/recording");
    auto read = read_recorded_frames(r["recording"].get<std::string>(), options_.max_frames);
    if (!read.ok()) return read.status();
    frames = std::move(*read);
  } else {
    auto c = capture(r["live"], 2.0, ask, options_.live_raise_wait_s, options_.live_settle_s);
    if (!c.ok()) return c.status();
    for (const auto& s : c->shots) {
      frames.push_back(s.frame);
      hands.emplace_back(HandObservation{s.hand.u_px, s.hand.v_px, s.hand.depth_m});
    }
    if (frames.empty())
      return Status::InvalidArgument(
          "no raised hand was seen during the live capture: hold the "
          "posture in front of the chest");
  }
  auto tpl = posture_template_from_frames(frames, hands, name, variant, user_id, options_);
  if (!tpl.ok()) return tpl.status();
  t.body = to_json(*tpl);
  t.demonstrations = static_cast<int>(frames.size());
  return t;
}

Result<Taught> PerceptionTeacher::gesture(const std::string& user_id, const nlohmann::json& r,
                                          const std::function<void()>& ask) {
  auto form = which_form(r, {"trajectories", "recording", "live"});
  if (!form.ok()) return form.status();
  const std::string name = r.value("name", "");
  std::vector<std::vector<TimedPosition>> demos;
  if (*form == "trajectories") {
    const auto& list = r["trajectories"];
    if (!list.is_array() || list.empty() || list.size() > 20)
      return Status::InvalidArgument("trajectories must be a list of 1..20 demonstrations",
                                     "/trajectories");
    for (size_t i = 0; i < list.size(); ++i) {
      const std::string where = "/trajectories/" + std::to_string(i);
      if (!list[i].is_array() || list[i].size() < 2)
        return Status::InvalidArgument("a demonstration is a list of at least 2 points", where);
      std::vector<TimedPosition> d;
      for (size_t k = 0; k < list[i].size(); ++k) {
        const auto& p = list[i][k];
        const std::string pw = where + "/" + std::to_string(k);
        if (!p.is_object()) return Status::InvalidArgument("a point is {t_us, x, y, z}", pw);
        auto x = number(p, "x", pw), y = number(p, "y", pw), z = number(p, "z", pw);
        if (!x.ok()) return x.status();
        if (!y.ok()) return y.status();
        if (!z.ok()) return z.status();
        TimedPosition tp;
        tp.time_us = p.contains("t_us") && p["t_us"].is_number_integer()
                         ? p["t_us"].get<std::int64_t>()
                         : static_cast<std::int64_t>(k) * 33'333;
        tp.position_m = {*x, *y, *z};
        d.push_back(tp);
      }
      demos.push_back(std::move(d));
    }
  } else if (*form == "recording") {
    if (!r["recording"].is_string())
      return Status::InvalidArgument("recording must be the path of a recorded folder",
                                     "/recording");
    auto t = hand_trajectory_from_recording(r["recording"].get<std::string>(), options_);
    if (!t.ok()) return t.status();
    demos.push_back(std::move(*t));
  } else {
    auto c = capture(r["live"], 4.0, ask);
    if (!c.ok()) return c.status();
    auto t = moving_trajectory(c->trajectories);
    if (t.size() < 2) return Status::InvalidArgument("no hand moved during the live capture");
    demos.push_back(std::move(t));
  }
  auto def = learn_gesture_definition(demos, name, user_id, options_.learn);
  if (!def.ok()) return def.status();
  Taught t;
  t.taught_from = *form;
  t.demonstrations = static_cast<int>(demos.size());
  auto doc = nlohmann::json::parse(gesture_definitions_to_json({*def}));
  t.body = doc["gestures"].at(0);
  return t;
}

Status apply_hand_profiles(const HandProfiles& profiles, HandsStage& stage, int* skipped) {
  std::vector<PostureTemplate> postures = generic_posture_templates();
  std::vector<GestureDefinition> gestures = builtin_gesture_definitions();
  int bad = 0;
  for (const auto& [uid, p] : profiles.users()) {
    for (const auto& [key, item] : p.postures) {
      auto t = posture_template_from_json(item.body);
      if (!t.ok()) {
        ++bad;
        continue;
      }
      t->name = key.first;
      t->variant = key.second;
      t->owner = uid;
      postures.push_back(std::move(*t));
    }
    for (const auto& [name, item] : p.gestures) {
      nlohmann::json doc = {{"format", "hri-gestures/1"}, {"gestures", {item.body}}};
      auto defs = parse_gesture_definitions(doc.dump(), uid);
      if (!defs.ok() || defs->size() != 1) {
        ++bad;
        continue;
      }
      (*defs)[0].name = name;
      gestures.push_back(std::move((*defs)[0]));
    }
  }
  if (skipped) *skipped = bad;
  if (Status s = stage.set_postures(std::move(postures)); !s.ok()) return s;
  return stage.set_gestures(std::move(gestures));
}

}  // namespace hri
