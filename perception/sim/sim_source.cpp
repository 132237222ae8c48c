#include "perception/sim/sim_source.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <thread>

#include "perception/sim/motion.h"
#include "perception/source_kinds.h"

namespace hri::sim {
namespace {

// A say's mumbled words (scenario.h): their stretch of the clean synthesis 30 dB down.
void mumble(const std::vector<std::string>& words, Speech* sp) {
  if (words.empty()) return;
  constexpr double kGain = 0.0316;  // -30 dB
  for (const SpokenWord& w : sp->words) {
    const auto said = lower_words(w.word);
    if (said.empty() || std::find(words.begin(), words.end(), said.front()) == words.end())
      continue;
    const auto n = static_cast<std::ptrdiff_t>(sp->samples.size());
    const auto a = std::clamp<std::ptrdiff_t>(std::llround(w.start_s * kSpeechRate), 0, n);
    const auto b = std::clamp<std::ptrdiff_t>(std::llround(w.end_s * kSpeechRate), a, n);
    for (auto i = a; i < b; ++i)
      sp->samples[i] = static_cast<std::int16_t>(std::lround(sp->samples[i] * kGain));
  }
}

using nlohmann::json;
constexpr double kPi = 3.14159265358979323846;
constexpr double kFrontalDeg = 45;  // face_box is reported while the face turns less than this

std::uint64_t mix(std::uint64_t a, std::uint64_t b) {
  std::uint64_t x = a ^ (b + 0x9e3779b97f4a7c15ull + (a << 6) + (a >> 2));
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

double r3(double v) { return std::round(v * 1000.0) / 1000.0; }
double r1(double v) { return std::round(v * 10.0) / 10.0; }
json vec3(Vec3 v) { return json::array({r3(v.x), r3(v.y), r3(v.z)}); }

json target_json(const Target& t) {
  switch (t.kind) {
    case Target::Kind::kNone:
      return nullptr;
    case Target::Kind::kFloor:
      return {{"x", r3(t.point.x)}, {"y", r3(t.point.y)}};
    case Target::Kind::kPoint:
      return vec3(t.point);
    default:
      return t.id;
  }
}

const char* kind_name(Target::Kind k) {
  switch (k) {
    case Target::Kind::kObject:
      return "object";
    case Target::Kind::kPlace:
      return "place";
    case Target::Kind::kFloor:
      return "floor";
    case Target::Kind::kPoint:
      return "point";
    case Target::Kind::kCamera:
      return "camera";
    case Target::Kind::kPerson:
      return "person";
    default:
      return "none";
  }
}

json colour_or_null(const std::string& s) { return s.empty() ? json(nullptr) : json(s); }

}  // namespace

SimSource::SimSource(Scenario scenario, const SourceOptions& options, std::string spec_name)
    : scenario_(std::move(scenario)),
      options_(options),
      name_(std::move(spec_name)),
      renderer_(scenario_, options.seed) {
  start_us_ = scenario_.start_time_us ? *scenario_.start_time_us : now_micros();
  opened_ = std::chrono::steady_clock::now();
  frames_per_loop_ = std::max<std::int64_t>(
      1, static_cast<std::int64_t>(std::ceil(scenario_.duration_s * kFrameRate - 1e-9)));
  player_ = std::make_unique<ScriptPlayer>(scenario_, mix(options_.seed, 0));
}

SimSource::~SimSource() = default;

std::int64_t SimSource::time_of(std::int64_t index) const {
  return start_us_ + static_cast<std::int64_t>(std::llround(index * 1e6 / kFrameRate));
}

void SimSource::restart() {
  ++loop_;
  loop_start_ = index_;
  player_ = std::make_unique<ScriptPlayer>(scenario_, mix(options_.seed, loop_));
}

Result<FramePtr> SimSource::next(std::chrono::milliseconds timeout) {
  if (index_ - loop_start_ >= frames_per_loop_) {
    if (!options_.loop) {
      ended_ = true;
      return Status::NotFound(name_ + ": the scenario ended after " +
                              std::to_string(scenario_.duration_s) + " s");
    }
    restart();
  }
  if (options_.realtime) {
    const auto due = opened_ + std::chrono::microseconds(std::llround(index_ * 1e6 / kFrameRate));
    const auto now = std::chrono::steady_clock::now();
    if (due > now + timeout) {
      std::this_thread::sleep_for(timeout);
      return Status::Timeout(name_ + ": next frame not due yet");
    }
    std::this_thread::sleep_until(due);
  }
  const std::int64_t index = index_++;
  const double t = (index - loop_start_) / kFrameRate;
  const std::int64_t time_us = time_of(index);
  last_time_us_ = time_us;
  player_->step(t);
  for (const UtteranceStart& u : player_->take_started_utterances()) start_utterance(u);

  auto frame = std::make_shared<Frame>();
  frame->index = index;
  frame->time_us = time_us;
  std::vector<int> pixels;
  renderer_.render(player_->people(), mix(options_.seed, 0x100000000ull + index), *frame, pixels);
  frame->truth_json = truth(index, time_us, t, pixels);
  heard_.clear();
  return FramePtr(std::move(frame));
}

void SimSource::start_utterance(const UtteranceStart& u) {
  Utterance ut;
  ut.entry = u.entry;
  ut.person = u.person;
  ut.start_us = time_of(index_ - 1);
  const PersonSpec& ps = scenario_.people[u.person];
  ut.clip.start_us = ut.start_us;
  ut.clip.sample_rate = kSpeechRate;
  ut.clip.speaker = ps.id;
  ut.clip.text = u.text;
  const double planned = u.planned_end_s - u.start_s;
  double duration = planned;
  if (options_.fast_speech) {
    ut.words = estimate_words(u.text, planned);
    ut.clip.snr_db = scenario_.speech_snr_db;
  } else {
    auto sp = synthesize_speech(u.text, ps.voice, static_cast<int>(scenario_.speech_rate_wpm));
    if (!sp.ok()) {
      ut.error = sp.status().to_string();
      ut.words = estimate_words(u.text, planned);
    } else {
      duration = sp->duration_s;
      ut.words = sp->words;
      mumble(scenario_.script[u.entry].mumble, &*sp);
      double snr = 0;
      ut.clip.samples = mix_noise(sp->samples, scenario_.speech_snr_db, scenario_.speech_noise,
                                  mix(options_.seed, mix(loop_, 0x5a7 + u.entry)), &snr);
      ut.clip.snr_db = snr;
      ut.clean = std::move(sp->samples);
    }
  }
  // fast_speech ends on the schedule's clock, so that what follows the utterance starts as the
  // truth shows it ending.
  ut.end_us = options_.fast_speech || !ut.error.empty()
                  ? time_of(loop_start_) +
                        static_cast<std::int64_t>(std::llround(*player_->end_of(u.entry) * 1e6))
                  : ut.start_us + static_cast<std::int64_t>(std::llround(duration * 1e6));
  utterances_.push_back(std::move(ut));
}

std::vector<AudioClip> SimSource::take_audio() {
  std::vector<AudioClip> out;
  for (Utterance& u : utterances_) {
    if (u.delivered || (!ended_ && u.end_us > last_time_us_)) continue;
    u.delivered = true;
    out.push_back(std::move(u.clip));
    u.clip = AudioClip{};
  }
  utterances_.erase(std::remove_if(utterances_.begin(), utterances_.end(),
                                   [&](const Utterance& u) {
                                     return u.delivered && u.end_us < last_time_us_ - 60'000'000;
                                   }),
                    utterances_.end());
  return out;
}

std::vector<std::int16_t> SimSource::clean_speech(std::int64_t start_us) const {
  for (const Utterance& u : utterances_)
    if (u.start_us == start_us) return u.clean;
  return {};
}

void SimSource::observe(const Event& event) {
  if (event.type != "robot.say") return;
  const auto it = event.payload.find("text");
  if (it == event.payload.end() || !it->is_string()) return;
  const std::string text = it->get<std::string>();
  heard_.push_back({text, player_->robot_said(text)});
}

std::string SimSource::truth(std::int64_t index, std::int64_t time_us, double t,
                             const std::vector<int>& pixels) {
  const CameraModel& cam = scenario_.camera;
  json j;
  j["format"] = "hri-sim-truth/1";
  j["scenario"] = scenario_.name;
  j["frame"] = index;
  j["loop"] = loop_;
  j["t_s"] = r3(t);
  j["time_us"] = time_us;
  if (index == loop_start_) {
    json scene;
    json objs = json::array();
    for (const SceneObject& o : scenario_.objects)
      objs.push_back({{"id", o.id},
                      {"type", o.type},
                      {"colour", colour_or_null(o.colour_name)},
                      {"bgr", json::array({o.colour.b, o.colour.g, o.colour.r})},
                      {"position", vec3(o.position)},
                      {"size", vec3(o.size)},
                      {"movable", o.movable},
                      {"place", o.place}});
    scene["objects"] = objs;
    json places = json::object();
    for (const Place& p : scenario_.places)
      places[p.name] = {{"x", p.x}, {"y", p.y}, {"yaw_deg", p.yaw_deg}};
    scene["places"] = places;
    json furn = json::array();
    for (const Furniture& f : scenario_.furniture)
      furn.push_back(
          {{"id", f.id}, {"kind", f.kind}, {"position", vec3(f.position)}, {"size", vec3(f.size)}});
    scene["furniture"] = furn;
    scene["camera"] = {{"x", cam.x},
                       {"y", cam.y},
                       {"height_m", cam.height_m},
                       {"yaw_deg", r3(cam.yaw * 180 / kPi)},
                       {"tilt_deg", r3(cam.tilt * 180 / kPi)},
                       {"fx", cam.fx},
                       {"fy", cam.fy},
                       {"cx", cam.cx},
                       {"cy", cam.cy}};
    j["scene"] = scene;
  }
  json people = json::array();
  const auto& states = player_->people();
  for (std::size_t p = 0; p < states.size(); ++p) {
    const PersonState& st = states[p];
    const PersonSpec& ps = scenario_.people[p];
    const BodyPose& b = st.pose;
    const BodyDims d = body_dims(ps);
    json pj;
    pj["id"] = ps.id;
    pj["present"] = st.present;
    pj["visible"] = st.present && pixels[p] > 0;
    pj["pixels"] = pixels[p];
    if (!st.present) {
      people.push_back(pj);
      continue;
    }
    pj["position"] = json::array({r3(b.root.x), r3(b.root.y)});
    pj["facing_deg"] = r1(std::remainder(b.facing * 180 / kPi, 360.0));
    pj["walking"] = st.walking;
    const double head_yaw = std::atan2(b.head_forward.y, b.head_forward.x) * 180 / kPi;
    const double to_cam = angle_between_deg(b.head_forward, cam.centre() - b.head_centre);
    const bool frontal = to_cam < kFrontalDeg;
    pj["head"] = {{"position", vec3(b.head_centre)},    {"yaw_deg", r1(head_yaw)},
                  {"pitch_deg", r1(st.head_pitch_deg)}, {"yaw_rel_deg", r1(st.head_yaw_rel_deg)},
                  {"to_camera_deg", r1(to_cam)},        {"frontal", frontal}};
    // Face box: the face region of the head ellipsoid, projected.
    json face_box = nullptr;
    bool occluded = false;
    const Vec3 hc = cam.to_camera(b.head_centre);
    if (frontal && hc.z > 0.3) {
      double u0 = 1e9, v0 = 1e9, u1 = -1e9, v1 = -1e9;
      for (double X : {-0.85, 0.85})
        for (double Y : {-1.0, 0.6}) {
          const Vec3 q = b.head_centre + (X * d.head_lateral) * b.head_left +
                         (Y * d.head_vertical) * b.head_up + (0.7 * d.head_depth) * b.head_forward;
          const auto px = cam.project(cam.to_camera(q));
          u0 = std::min(u0, px[0]), u1 = std::max(u1, px[0]);
          v0 = std::min(v0, px[1]), v1 = std::max(v1, px[1]);
        }
      const double cu0 = std::max(0.0, u0), cv0 = std::max(0.0, v0);
      const double cu1 = std::min(cam.width - 1.0, u1), cv1 = std::min(cam.height - 1.0, v1);
      if (cu1 > cu0 + 2 && cv1 > cv0 + 2 &&
          (cu1 - cu0) * (cv1 - cv0) > 0.5 * (u1 - u0) * (v1 - v0)) {
        face_box = json::array(
            {static_cast<int>(std::lround(u0)), static_cast<int>(std::lround(v0)),
             static_cast<int>(std::lround(u1 - u0)), static_cast<int>(std::lround(v1 - v0))});
        const Vec3 front = b.head_centre + d.head_depth * b.head_forward;
        const Vec3 fc = cam.to_camera(front);
        const auto px = cam.project(fc);
        const int u = std::clamp(static_cast<int>(px[0]), 0, cam.width - 1);
        const int v = std::clamp(static_cast<int>(px[1]), 0, cam.height - 1);
        occluded = renderer_.person_at(u, v) != static_cast<int>(p + 1) ||
                   renderer_.clean_depth_m(u, v) < fc.z - 0.06;
      }
    }
    pj["head"]["face_point"] = vec3(b.head_centre + d.head_depth * b.head_forward);
    pj["face_box"] = face_box;
    pj["face_occluded"] = occluded;
    json joints;
    joints["head"] = vec3(b.head_centre);
    joints["eyes"] = vec3(b.eye_centre);
    joints["neck"] = vec3(b.neck);
    joints["pelvis"] = vec3(b.pelvis);
    joints["spine"] = vec3(b.spine);
    const char* sides[2] = {"left", "right"};
    for (int s = 0; s < 2; ++s) {
      const std::string k = std::string("_") + (s == 0 ? "l" : "r");
      joints["shoulder" + k] = vec3(b.arm[s].shoulder);
      joints["elbow" + k] = vec3(b.arm[s].elbow);
      joints["wrist" + k] = vec3(b.arm[s].wrist);
      joints["hand" + k] = vec3(b.arm[s].hand.centre);
      joints["fingertip" + k] = vec3(b.arm[s].hand.fingertip);
      joints["hip" + k] = vec3(b.hip[s]);
      joints["knee" + k] = vec3(b.knee[s]);
      joints["foot" + k] = vec3(b.foot[s]);
    }
    pj["joints"] = joints;
    json hands;
    for (int s = 0; s < 2; ++s) {
      const int e = st.hand_entry[s];
      hands[sides[s]] = {
          {"position", vec3(b.arm[s].hand.centre)},
          {"fingertip", vec3(b.arm[s].hand.fingertip)},
          {"posture", to_string(st.posture[s])},
          {"action", e >= 0 ? json(to_string(scenario_.script[e].kind)) : json(nullptr)}};
    }
    pj["hands"] = hands;
    json acts = json::array();
    for (const ActiveAction& a : st.actions) {
      const Action& ac = scenario_.script[a.entry];
      json aj = {{"entry", ac.pointer}, {"type", to_string(a.kind)}};
      if (!ac.id.empty()) aj["id"] = ac.id;
      if (!a.phase.empty()) aj["phase"] = a.phase;
      acts.push_back(aj);
    }
    pj["actions"] = acts;
    if (st.pointing) {
      const PointingState& pt = *st.pointing;
      pj["pointing"] = {
          {"entry", scenario_.script[pt.entry].pointer},
          {"phase", pt.phase},
          {"method", pt.method == PointMethod::kEyeHand ? "eye_hand" : "forearm"},
          {"arm", pt.arm == ArmStyle::kBent ? "bent" : "outstretched"},
          {"hand", pt.hand == Side::kLeft ? "left" : "right"},
          {"target", target_json(pt.target)},
          {"target_kind", kind_name(pt.target.kind)},
          {"target_point", vec3(pt.target_point)},
          {"ray", {{"origin", vec3(pt.ray_origin)}, {"direction", vec3(pt.ray_direction)}}},
          {"eye_hand_ray",
           {{"origin", vec3(pt.eye_hand_origin)}, {"direction", vec3(pt.eye_hand_direction)}}},
          {"forearm_ray",
           {{"origin", vec3(pt.forearm_origin)}, {"direction", vec3(pt.forearm_direction)}}},
          {"aim_error_deg", r1(pt.aim_error_deg)},
          {"forearm_vs_eye_line_deg", r1(pt.forearm_vs_eye_line_deg)}};
    } else {
      pj["pointing"] = nullptr;
    }
    pj["gaze"] = {{"direction", vec3(b.head_forward)}, {"target", target_json(st.gaze_target)}};
    json speech = nullptr;
    for (const Utterance& u : utterances_) {
      if (u.person != static_cast<int>(p) || time_us < u.start_us || time_us >= u.end_us) continue;
      json words = json::array();
      std::string current;
      for (const SpokenWord& w : u.words) {
        const std::int64_t ws = u.start_us + std::llround(w.start_s * 1e6);
        const std::int64_t we = u.start_us + std::llround(w.end_s * 1e6);
        words.push_back({{"word", w.word}, {"start_us", ws}, {"end_us", we}});
        if (time_us >= ws && time_us < we) current = w.word;
      }
      speech = {{"entry", scenario_.script[u.entry].pointer},
                {"text", scenario_.script[u.entry].text},
                {"start_us", u.start_us},
                {"end_us", u.end_us},
                {"words", words},
                {"current_word", current}};
      if (!u.error.empty()) speech["error"] = u.error;
    }
    pj["speech"] = speech;
    people.push_back(pj);
  }
  j["people"] = people;
  json waits = json::array();
  for (const WaitState& w : player_->waits()) {
    const Action& a = scenario_.script[w.entry];
    json wj = {{"entry", a.pointer},
               {"pattern", a.pattern},
               {"state", to_string(w.state)},
               {"person", scenario_.people[a.person].id}};
    if (!a.id.empty()) wj["id"] = a.id;
    auto us = [&](double s) { return time_of(loop_start_) + std::llround(s * 1e6); };
    if (w.state != WaitState::State::kPending) wj["armed_us"] = us(w.armed_s);
    if (w.state == WaitState::State::kMatched || w.state == WaitState::State::kTimedOut)
      wj["resolved_us"] = us(w.resolved_s);
    if (!w.robot_text.empty()) wj["robot_text"] = w.robot_text;
    waits.push_back(wj);
  }
  j["waits"] = waits;
  json heard = json::array();
  for (const Heard& h : heard_) heard.push_back({{"text", h.text}, {"matched", h.matched}});
  j["robot_heard"] = heard;
  return j.dump();
}

Result<std::unique_ptr<SimSource>> open_sim(const std::string& scenario,
                                            const SourceOptions& options) {
  auto s = load_scenario(scenario);
  if (!s.ok()) return s.status();
  if (Status m = load_motions(*s, options.data_root); !m.ok()) return m;
  return std::make_unique<SimSource>(std::move(s).value(), options, "sim:" + scenario);
}

}  // namespace hri::sim

namespace hri {

Result<std::unique_ptr<FrameSource>> open_sim_source(const std::string& scenario,
                                                     const SourceOptions& options) {
  auto s = sim::open_sim(scenario, options);
  if (!s.ok()) return s.status();
  return std::unique_ptr<FrameSource>(std::move(s).value());
}

}  // namespace hri
