#include "perception/sim/script.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <regex>
#include <sstream>
#include <stdexcept>

#include "perception/sim/motion.h"

namespace hri::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
constexpr double kInf = std::numeric_limits<double>::infinity();
const Vec3 kUp{0, 0, 1};

// Phase lengths, seconds (README "Actions").
constexpr double kGestureLift = 0.6, kGesturePause = 0.3;
constexpr double kPointLift = 0.7, kPostureLift = 0.5, kHeadTurn = 0.4, kFinalTurn = 0.5;
// cross_hands: one crossing there and back per cycle; hand_behind_body: the move behind the
// torso (and back) and the default time behind it.
constexpr double kCrossCycle = 2.4, kBehindMove = 0.8, kBehindHold = 2.0;

std::uint64_t splitmix(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

double smooth(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3 - 2 * x);
}

double wrap(double a) {
  while (a > kPi) a -= 2 * kPi;
  while (a < -kPi) a += 2 * kPi;
  return a;
}

double approach(double cur, double want, double max_step) {
  const double d = wrap(want - cur);
  return cur + std::clamp(d, -max_step, max_step);
}

bool is_arm_action(ActionKind k) {
  switch (k) {
    case ActionKind::kPointAt:
    case ActionKind::kWave:
    case ActionKind::kDrawTriangle:
    case ActionKind::kBeckon:
    case ActionKind::kPickUp:
    case ActionKind::kPutDown:
    case ActionKind::kHoldPosture:
    case ActionKind::kCrossHands:
    case ActionKind::kHandBehindBody:
      return true;
    default:
      return false;
  }
}
bool is_gesture(ActionKind k) {
  return is_arm_action(k) && k != ActionKind::kPointAt && k != ActionKind::kHoldPosture &&
         k != ActionKind::kCrossHands && k != ActionKind::kHandBehindBody;
}
bool is_locomotion(ActionKind k) {
  return k == ActionKind::kWalkTo || k == ActionKind::kStand || k == ActionKind::kLeave;
}

// The nominal motion time of a gesture at speed factor 1 (README "Actions").
double gesture_motion_s(const Action& a) {
  switch (a.kind) {
    case ActionKind::kWave:
      return (a.repeats ? a.repeats : 3) * 0.8;
    case ActionKind::kDrawTriangle:
      return (a.repeats ? a.repeats : 1) * 2.1;
    case ActionKind::kBeckon:
      return (a.repeats ? a.repeats : 2) * 1.0;
    case ActionKind::kPickUp:
    case ActionKind::kPutDown:
      return 1.0;
    default:
      return 0;
  }
}

double finger_length(Posture p, const BodyDims& d, const Imperfection& im) {
  switch (p) {
    case Posture::kPointing:
    case Posture::kV:
      return im.hand_behind_fingertip_m;
    case Posture::kFist:
      return 0.045 * d.scale;
    case Posture::kThumbsUp:  // the thumb's tip above the fist
      return 0.075 * d.scale;
    case Posture::kOne:
    case Posture::kTwo:
    case Posture::kThree:
    case Posture::kVictory:
      return 0.04 * d.scale + 0.075 * d.scale;  // index/middle from the knuckles
    default:
      return 0.085 * d.scale;
  }
}

struct ArmTarget {
  Vec3 elbow, wrist, axis, normal;
  Posture posture = Posture::kRelaxed;
};

ArmTarget blend(const ArmTarget& a, const ArmTarget& b, double t, Vec3 shoulder,
                const BodyDims& d) {
  ArmTarget r;
  Vec3 e = lerp(a.elbow, b.elbow, t), w = lerp(a.wrist, b.wrist, t);
  e = shoulder + d.upper_arm * normalized(e - shoulder);
  w = e + d.forearm * normalized(w - e);
  r.elbow = e;
  r.wrist = w;
  r.axis = normalized(lerp(a.axis, b.axis, t));
  Vec3 n = lerp(a.normal, b.normal, t);
  n = n - dot(n, r.axis) * r.axis;
  r.normal = norm(n) > 1e-6 ? normalized(n) : b.normal;
  r.posture = t > 0.35 ? b.posture : a.posture;
  return r;
}

Vec3 perp_to(Vec3 v, Vec3 axis, Vec3 fallback) {
  Vec3 p = v - dot(v, axis) * axis;
  if (norm(p) < 1e-6) p = fallback - dot(fallback, axis) * axis;
  return normalized(p);
}

}  // namespace

std::string to_string(WaitState::State s) {
  switch (s) {
    case WaitState::State::kPending:
      return "pending";
    case WaitState::State::kArmed:
      return "waiting";
    case WaitState::State::kMatched:
      return "matched";
    case WaitState::State::kTimedOut:
      return "timed_out";
  }
  return "?";
}

double estimated_speech_s(const std::string& text, double rate_wpm) {
  std::istringstream in(text);
  std::string w;
  int words = 0;
  while (in >> w) ++words;
  return 0.25 + std::max(1, words) * 60.0 / rate_wpm;
}

ScriptPlayer::ScriptPlayer(const Scenario& scenario, std::uint64_t seed) : s_(scenario) {
  const std::size_t n = s_.script.size();
  sched_.resize(n);
  draws_.resize(n);
  prev_.assign(n, -1);
  plans_.resize(n);
  anchors_.resize(n);
  wait_of_.assign(n, -1);
  segments_.resize(s_.people.size());
  people_.resize(s_.people.size());
  facing_.resize(s_.people.size());
  head_yaw_.assign(s_.people.size(), 0);
  head_pitch_.assign(s_.people.size(), 0);
  sway_phase_.resize(s_.people.size() * 2);
  for (std::size_t p = 0; p < s_.people.size(); ++p) {
    facing_[p] = s_.people[p].facing_deg * kDeg;
    std::mt19937_64 rng(splitmix(seed ^ splitmix(0x5157a7 + p)));
    std::uniform_real_distribution<double> u(0, 2 * kPi);
    sway_phase_[2 * p] = u(rng);
    sway_phase_[2 * p + 1] = u(rng);
  }
  for (std::size_t i = 0; i < n; ++i) {
    const Action& a = s_.script[i];
    for (int j = static_cast<int>(i) - 1; j >= 0; --j) {
      const Action& b = s_.script[j];
      if (b.person == a.person && b.parent == a.parent) {
        prev_[i] = j;
        break;
      }
    }
    if (a.kind == ActionKind::kPlayMotion &&
        (a.motion < 0 || a.motion >= static_cast<int>(s_.motions.size()) || !s_.motions[a.motion]))
      throw std::invalid_argument(a.pointer + ": the clip '" + a.clip +
                                  "' was not loaded (open the scenario with open_sim, or call "
                                  "load_motions first)");
    if (a.kind == ActionKind::kWait) {
      wait_of_[i] = static_cast<int>(waits_.size());
      WaitState w;
      w.entry = static_cast<int>(i);
      waits_.push_back(w);
    }
    // Per-entry draws: a function of the seed and the entry alone, so they do not depend on
    // how many frames were rendered or in which order the robot spoke.
    const Imperfection& im = s_.people[a.person].imperfection;
    std::mt19937_64 rng(splitmix(seed ^ splitmix(0xac7 + i)));
    std::uniform_real_distribution<double> u(-1, 1);
    std::normal_distribution<double> g(0, 1);
    Draw& d = draws_[i];
    d.size = 1 + im.gesture_size_var * u(rng);
    d.speed = 1 + im.gesture_speed_var * u(rng);
    d.aim1 = g(rng) * im.aim_sigma_deg * kDeg;
    d.aim2 = g(rng) * im.aim_sigma_deg * kDeg;
    const double lo = im.forearm_deviation_min_deg, hi = im.forearm_deviation_max_deg;
    const double mid = (lo + hi) / 2, f = (u(rng) + 1) / 2;
    d.deviation_deg = a.arm == ArmStyle::kBent ? mid + f * (hi - mid) : lo + f * (mid - lo);
  }
}

double ScriptPlayer::duration_of(int i) const {
  const Action& a = s_.script[i];
  const Draw& d = draws_[i];
  switch (a.kind) {
    case ActionKind::kStand:
      return a.duration_s > 0 ? a.duration_s : 1.0;
    case ActionKind::kTurnHead:
    case ActionKind::kLookAt:
      return kHeadTurn + a.duration_s;
    case ActionKind::kPointAt:
      return 2 * kPointLift + (a.duration_s > 0 ? a.duration_s : 2.0);
    case ActionKind::kHoldPosture:
      return 2 * kPostureLift + (a.duration_s > 0 ? a.duration_s : 2.0);
    case ActionKind::kCrossHands:
      return 2 * (kGestureLift + kGesturePause) +
             (a.duration_s > 0 ? a.duration_s
                               : (a.repeats ? a.repeats : 2) * kCrossCycle / d.speed);
    case ActionKind::kHandBehindBody:
      return 2 * kBehindMove + (a.duration_s > 0 ? a.duration_s : kBehindHold);
    case ActionKind::kSay:
      return estimated_speech_s(a.text, s_.speech_rate_wpm);
    case ActionKind::kPlayMotion:  // default: the clip once
      return a.duration_s > 0 ? a.duration_s : s_.motions[a.motion]->length_s();
    default:
      if (is_gesture(a.kind))
        return 2 * (kGestureLift + kGesturePause) + gesture_motion_s(a) / d.speed;
      return 0;
  }
}

int ScriptPlayer::latest_segment(int person, double t) const {
  int best = -1;
  double best_start = -kInf;
  const auto& segs = segments_[person];
  for (std::size_t k = 0; k < segs.size(); ++k)
    if (segs[k].start <= t && segs[k].start >= best_start) {
      best = static_cast<int>(k);
      best_start = segs[k].start;
    }
  return best;
}

Vec3 ScriptPlayer::position_at(int person, double t) const {
  const int k = latest_segment(person, t);
  if (k < 0) return {s_.people[person].x, s_.people[person].y, 0};
  const Segment& sg = segments_[person][k];
  if (t >= sg.arrive || sg.arrive <= sg.start) return sg.to;
  return lerp(sg.from, sg.to, (t - sg.start) / (sg.arrive - sg.start));
}

void ScriptPlayer::resolve() {
  const int n = static_cast<int>(s_.script.size());
  auto eff_start = [&](int j) -> std::optional<double> {
    if (sched_[j].skipped) return sched_[s_.script[j].parent].end;
    return sched_[j].start;
  };
  auto eff_end = [&](int j) -> std::optional<double> {
    if (sched_[j].skipped) return sched_[s_.script[j].parent].end;
    return sched_[j].end;
  };
  bool changed = true;
  while (changed) {
    changed = false;
    for (int i = 0; i < n; ++i) {
      Sched& sc = sched_[i];
      const Action& a = s_.script[i];
      if (a.kind == ActionKind::kWait && sc.start && !sc.end) {
        const WaitState& w = waits_[wait_of_[i]];
        if (w.state == WaitState::State::kTimedOut) {
          sc.end = w.resolved_s;
          changed = true;
        } else if (w.state == WaitState::State::kMatched) {
          double end = w.resolved_s;
          bool all = true;
          for (int j = i + 1; j < n && s_.script[j].parent == i; ++j) {
            if (!sched_[j].end)
              all = false;
            else
              end = std::max(end, *sched_[j].end);
          }
          if (all) {
            sc.end = end;
            changed = true;
          }
        }
      }
      if (sc.start || sc.skipped) continue;
      if (a.parent >= 0) {
        const WaitState& w = waits_[wait_of_[a.parent]];
        if (w.state == WaitState::State::kTimedOut) {
          sc.skipped = true;
          changed = true;
          continue;
        }
        if (w.state != WaitState::State::kMatched) continue;
      }
      std::optional<double> base;
      switch (a.start) {
        case Action::Start::kAt:
          base = a.t_s;
          break;
        case Action::Start::kAfter:
          base = eff_end(a.ref);
          break;
        case Action::Start::kWith:
          base = eff_start(a.ref);
          break;
        case Action::Start::kSequential:
          if (prev_[i] >= 0) {
            base = eff_end(prev_[i]);
          } else if (a.parent >= 0) {
            base = waits_[wait_of_[a.parent]].resolved_s +
                   s_.people[a.person].imperfection.reaction_delay_s;
          } else {
            base = 0.0;
          }
          break;
      }
      if (!base) continue;
      const double start = *base + a.delay_s;
      sc.start = start;
      changed = true;
      if (is_locomotion(a.kind)) {
        Segment sg;
        sg.entry = i;
        sg.start = start;
        sg.from = position_at(a.person, start);
        sg.leave = a.kind == ActionKind::kLeave;
        if (a.kind == ActionKind::kStand) {
          sg.to = sg.from;
          sg.arrive = start;
          sg.end = start + duration_of(i);
        } else {
          if (a.has_xy) {
            sg.to = {a.x, a.y, 0};
          } else {
            // Out of the camera's view, sideways, on the side the person is on.
            const CameraModel& c = s_.camera;
            const Vec3 fh{std::cos(c.yaw), std::sin(c.yaw), 0};
            const Vec3 rh{std::sin(c.yaw), -std::cos(c.yaw), 0};
            const Vec3 rel = sg.from - Vec3{c.x, c.y, 0};
            const double along = std::max(0.8, dot(rel, fh));
            const double lat = dot(rel, rh);
            const double half = (c.width / 2.0) / c.fx;
            const double out = (lat < 0 ? -1 : 1) * (along * half + 1.3);
            sg.to = Vec3{c.x, c.y, 0} + along * fh + out * rh;
            sg.to.x = std::clamp(sg.to.x, s_.room_min_x + 0.25, s_.room_max_x - 0.25);
            sg.to.y = std::clamp(sg.to.y, s_.room_min_y + 0.25, s_.room_max_y - 0.25);
          }
          sg.arrive = start + norm(sg.to - sg.from) / a.speed_mps;
          sg.end = sg.arrive + (sg.leave ? 0.0 : kFinalTurn);
        }
        sc.end = sg.end;
        segments_[a.person].push_back(sg);
      } else if (a.kind == ActionKind::kWait) {
        // Armed when the clock reaches the start (step()); the end comes with the answer.
      } else {
        sc.end = start + duration_of(i);
      }
    }
  }
}

int ScriptPlayer::robot_said(const std::string& text) {
  int n = 0;
  for (WaitState& w : waits_) {
    if (w.state != WaitState::State::kArmed) continue;
    const Action& a = s_.script[w.entry];
    const std::regex re(a.pattern, std::regex::ECMAScript | std::regex::icase);
    if (std::regex_search(text, re)) {
      w.state = WaitState::State::kMatched;
      w.resolved_s = t_;
      w.robot_text = text;
      ++n;
    }
  }
  if (n) resolve();
  return n;
}

std::vector<UtteranceStart> ScriptPlayer::take_started_utterances() {
  std::vector<UtteranceStart> out;
  out.swap(started_);
  return out;
}

Vec3 ScriptPlayer::head_target_point(const Target& t) const {
  if (t.kind == Target::Kind::kPerson) {
    const int p = s_.find_person(t.id);
    if (p >= 0) return people_[p].pose.head_centre;
  }
  if (t.kind == Target::Kind::kCamera) return s_.camera.centre();
  return t.point;
}

void ScriptPlayer::step(double t) {
  t_ = t;
  resolve();
  bool changed = false;
  for (WaitState& w : waits_) {
    const Sched& sc = sched_[w.entry];
    if (w.state == WaitState::State::kPending && sc.start && *sc.start <= t) {
      w.state = WaitState::State::kArmed;
      w.armed_s = *sc.start;
    }
    if (w.state == WaitState::State::kArmed && t >= w.armed_s + s_.script[w.entry].timeout_s) {
      w.state = WaitState::State::kTimedOut;
      w.resolved_s = w.armed_s + s_.script[w.entry].timeout_s;
      changed = true;
    }
  }
  if (changed) resolve();
  for (std::size_t i = 0; i < s_.script.size(); ++i) {
    Sched& sc = sched_[i];
    if (sc.started || sc.skipped || !sc.start || *sc.start > t) continue;
    sc.started = true;
    const Action& a = s_.script[i];
    if (a.kind == ActionKind::kSay) {
      UtteranceStart u;
      u.entry = static_cast<int>(i);
      u.person = a.person;
      u.start_s = t;
      u.planned_end_s = t + (*sc.end - *sc.start);
      u.text = a.text;
      started_.push_back(u);
    }
  }
  for (std::size_t p = 0; p < s_.people.size(); ++p) pose_person(static_cast<int>(p));
  // Smoothing state advances after posing so that the first frame starts at the targets.
  first_ = false;
}

void ScriptPlayer::pose_person(int p) {
  const PersonSpec& ps = s_.people[p];
  const Imperfection& im = ps.imperfection;
  const BodyDims d = body_dims(ps);
  PersonState& st = people_[p];
  const double t = t_;
  const double dt = 1.0 / 30.0;
  st.actions.clear();
  st.pointing.reset();
  st.speaking_entry = -1;
  st.hand_entry = {-1, -1};

  // A recorded motion drives the whole body while it runs (the latest-started one).
  int motion_entry = -1;
  double motion_start = -kInf;
  for (int i = 0; i < static_cast<int>(s_.script.size()); ++i) {
    const Action& a = s_.script[i];
    const Sched& sc = sched_[i];
    if (a.person != p || a.kind != ActionKind::kPlayMotion || sc.skipped || !sc.start ||
        *sc.start > t || (sc.end && t >= *sc.end) || *sc.start < motion_start)
      continue;
    motion_entry = i;
    motion_start = *sc.start;
  }

  // Locomotion and heading.
  const int k = latest_segment(p, t);
  const Vec3 pos = position_at(p, t);
  const Segment* seg = k >= 0 ? &segments_[p][k] : nullptr;
  st.walking = seg && t < seg->arrive && norm(seg->to - seg->from) > 0.02;
  st.present = !(seg && seg->leave && t >= seg->arrive);
  double want = facing_[p];
  const Vec3 cam = s_.camera.centre();
  if (st.walking) {
    const Vec3 dir = seg->to - seg->from;
    want = std::atan2(dir.y, dir.x);
  } else if (seg) {
    const Action& a = s_.script[seg->entry];
    if (a.face_deg) {
      want = *a.face_deg * kDeg;
    } else if (a.face_keep || seg->leave) {
      const Vec3 dir = seg->to - seg->from;
      if (!a.face_keep && norm(dir) > 0.02) want = std::atan2(dir.y, dir.x);
    } else {
      want = std::atan2(cam.y - pos.y, cam.x - pos.x);
    }
  }
  facing_[p] = first_ ? want : approach(facing_[p], want, 4.0 * dt);
  MotionPose mp;
  if (motion_entry >= 0) {
    const Action& a = s_.script[motion_entry];
    const MotionClip& clip = *s_.motions[a.motion];
    MotionAnchor& an = anchors_[motion_entry];
    const double start = *sched_[motion_entry].start;
    if (!an.made) {
      an.made = true;
      an.origin = position_at(p, start);
      an.yaw = facing_[p];
      an.scale = d.neck_height / std::max(0.3, clip.frames.front().neck.z);
    }
    mp = place_pose(clip.at(t - start), an.origin, an.yaw, an.scale, a.in_place);
    facing_[p] = pose_facing(mp);
    st.walking = false;
  }
  const double facing = facing_[p];

  BodyPose& b = st.pose;
  b.facing = facing;
  b.forward = {std::cos(facing), std::sin(facing), 0};
  b.left = {-std::sin(facing), std::cos(facing), 0};
  const Vec3 F = b.forward, L = b.left;
  Vec3 root = motion_entry >= 0 ? Vec3{mp.hips.x, mp.hips.y, 0} : pos;
  if (!st.walking && im.sway_m > 0 && motion_entry < 0) {
    const double w = 2 * kPi * im.sway_hz * t;
    root = root + im.sway_m * std::sin(w + sway_phase_[2 * p]) * F +
           (0.7 * im.sway_m * std::sin(0.77 * w + sway_phase_[2 * p + 1])) * L;
  }
  b.root = root;
  auto up = [&](double h) { return root + h * kUp; };
  b.pelvis = up(d.pelvis_centre_height);
  b.neck = up(d.neck_height);
  b.head_centre = up(d.head_centre_height);
  b.spine = lerp(b.pelvis, b.neck, 0.5);
  b.torso_centre = up(d.torso_centre_height);
  b.torso_up = kUp;
  if (motion_entry >= 0) {
    // The trunk and the head's position follow the clip; the head's orientation stays the
    // script's (towards the camera unless a head action directs it), so the face stays in view.
    b.pelvis = mp.hips;
    b.neck = mp.neck;
    b.spine = mp.chest;
    b.head_centre =
        mp.neck + (d.head_centre_height - d.neck_height) * normalized(mp.head - mp.neck);
    b.torso_up = normalized(mp.neck - mp.hips);
    const double f =
        (d.torso_centre_height - d.pelvis_centre_height) / (d.neck_height - d.pelvis_centre_height);
    b.torso_centre = lerp(mp.hips, mp.neck, f);
  }

  // Which entries are active now.
  const int n = static_cast<int>(s_.script.size());
  int head_entry = -1;
  double head_start = -kInf;
  std::array<int, 2> arm_entry{-1, -1};
  std::array<double, 2> arm_start{-kInf, -kInf};
  for (int i = 0; i < n; ++i) {
    const Action& a = s_.script[i];
    const Sched& sc = sched_[i];
    if (a.person != p || sc.skipped || !sc.start || *sc.start > t) continue;
    const double end = sc.end ? *sc.end : kInf;
    if (t < end) {
      ActiveAction aa;
      aa.entry = i;
      aa.kind = a.kind;
      if (a.kind == ActionKind::kWait) aa.phase = "waiting";
      st.actions.push_back(aa);
      if (a.kind == ActionKind::kSay) st.speaking_entry = i;
    }
    double head_end = -kInf;
    if (a.kind == ActionKind::kTurnHead || a.kind == ActionKind::kLookAt)
      head_end = a.duration_s > 0 ? *sc.start + kHeadTurn + a.duration_s : kInf;
    if (a.kind == ActionKind::kPointAt && a.look) head_end = end - kPointLift * 0.7;
    if (t < head_end && *sc.start >= head_start) {
      head_entry = i;
      head_start = *sc.start;
    }
    if (is_arm_action(a.kind) && t < end) {
      for (int side = 0; side < 2; ++side) {
        // cross_hands drives both hands; every other arm action the one it names.
        if (a.kind != ActionKind::kCrossHands && side != side_index(a.hand)) continue;
        if (*sc.start >= arm_start[side]) {
          arm_entry[side] = i;
          arm_start[side] = *sc.start;
        }
      }
    }
  }

  // Head: towards the camera unless an action directs it.
  auto angles_to = [&](Vec3 target, double& yaw_rel, double& pitch) {
    const Vec3 v = target - b.head_centre;
    const double yaw = std::atan2(v.y, v.x);
    yaw_rel = wrap(yaw - facing);
    pitch = std::atan2(-v.z, std::hypot(v.x, v.y));
  };
  double want_yaw = 0, want_pitch = 0;
  st.gaze_target = Target{};
  if (head_entry >= 0) {
    const Action& a = s_.script[head_entry];
    if (a.kind == ActionKind::kTurnHead) {
      want_yaw = a.yaw_deg * kDeg;
      want_pitch = a.pitch_deg * kDeg;
    } else {
      angles_to(head_target_point(a.target), want_yaw, want_pitch);
      st.gaze_target = a.target;
    }
  } else {
    angles_to(cam, want_yaw, want_pitch);
    if (std::abs(want_yaw) > 85 * kDeg)
      want_yaw = 0, want_pitch = 0;
    else {
      st.gaze_target.kind = Target::Kind::kCamera;
      st.gaze_target.id = "camera";
      st.gaze_target.point = cam;
    }
  }
  want_yaw = std::clamp(want_yaw, -90 * kDeg, 90 * kDeg);
  want_pitch = std::clamp(want_pitch, -50 * kDeg, 60 * kDeg);
  if (first_) {
    head_yaw_[p] = want_yaw;
    head_pitch_[p] = want_pitch;
  } else {
    head_yaw_[p] = approach(head_yaw_[p], want_yaw, 5.0 * dt);
    head_pitch_[p] = approach(head_pitch_[p], want_pitch, 4.0 * dt);
  }
  st.head_yaw_rel_deg = head_yaw_[p] / kDeg;
  st.head_pitch_deg = head_pitch_[p] / kDeg;
  auto head_axes = [&](double yaw_abs, double pitch, Vec3& f, Vec3& l, Vec3& u) {
    f = {std::cos(pitch) * std::cos(yaw_abs), std::cos(pitch) * std::sin(yaw_abs),
         -std::sin(pitch)};
    l = {-std::sin(yaw_abs), std::cos(yaw_abs), 0};
    u = cross(f, l);
  };
  head_axes(facing + head_yaw_[p], head_pitch_[p], b.head_forward, b.head_left, b.head_up);
  b.eye_centre = b.head_centre + d.eye_forward * b.head_forward + d.eye_up * b.head_up;

  // Legs.
  const double phase =
      st.walking ? 2 * kPi * (t - seg->start) * s_.script[seg->entry].speed_mps / 1.3 : 0;
  for (int side = 0; side < 2; ++side) {
    const double sgn = side == 0 ? 1 : -1;
    const double th = st.walking ? 0.35 * std::sin(phase + (side ? kPi : 0)) : 0;
    const double flex =
        st.walking ? 0.45 * std::max(0.0, std::sin(phase + (side ? kPi : 0) + kPi / 2)) : 0;
    b.hip[side] = up(d.hip_height) + (sgn * d.hip_half_width) * L;
    const double thigh = d.hip_height - d.knee_height, shin = d.knee_height - d.ankle_height;
    b.knee[side] = b.hip[side] + thigh * (std::sin(th) * F - std::cos(th) * kUp);
    const double a2 = th - flex;
    b.foot[side] = b.knee[side] + shin * (std::sin(a2) * F - std::cos(a2) * kUp);
  }

  // Arms.
  for (int side = 0; side < 2; ++side) {
    const double sgn = side == 0 ? 1 : -1;
    const Vec3 out = sgn * L;
    const Vec3 S = up(d.shoulder_height) + (sgn * d.shoulder_half_width) * L;
    ArmPose& arm = b.arm[side];
    arm.shoulder = S;
    // Rest: hanging, swinging against the same-side leg while walking.
    ArmTarget rest;
    {
      const double th = st.walking ? 0.35 * std::sin(phase + (side ? kPi : 0)) : 0;
      const double w = -0.6 * th;
      const Vec3 dir = normalized(std::sin(w + 0.06) * F + 0.12 * out - std::cos(w) * kUp);
      const auto ew = solve_arm(S, S + (0.985 * (d.upper_arm + d.forearm)) * dir, d.upper_arm,
                                d.forearm, -1.0 * F);
      rest.elbow = ew[0];
      rest.wrist = ew[1];
      rest.axis = normalized(ew[1] - ew[0]);
      rest.normal = perp_to(-1.0 * out, rest.axis, F);
      rest.posture = Posture::kRelaxed;
    }
    ArmTarget pose = rest;
    const int e = arm_entry[side];
    if (e >= 0) {
      const Action& a = s_.script[e];
      const Draw& dr = draws_[e];
      const double start = *sched_[e].start, end = *sched_[e].end;
      const double tau = t - start, total = end - start;
      auto gesture_target = [&](double u) -> ArmTarget {
        // u in [0, 1] over the motion. Hand centre, axis and palm normal, then IK.
        const double sz = a.size_scale * dr.size;
        const int reps = a.repeats;
        Vec3 h, axis = kUp, normal = F;
        Posture post = Posture::kOpenPalm;
        Vec3 pole = normalized(0.8 * out - 0.6 * kUp - 0.2 * F);
        switch (a.kind) {
          case ActionKind::kWave: {
            const Vec3 c = S + 0.25 * kUp + 0.15 * F + 0.10 * out;
            h = c + (0.12 * sz * std::sin(2 * kPi * (reps ? reps : 3) * u)) * L;
            break;
          }
          case ActionKind::kDrawTriangle: {
            const Vec3 c = S + 0.38 * F - 0.02 * kUp - 0.12 * out;
            const Vec3 v[3] = {c + (0.16 * sz) * kUp, c + sz * (-0.15 * L - 0.10 * kUp),
                               c + sz * (0.15 * L - 0.10 * kUp)};
            const int cycles = reps ? reps : 1;
            const double x = std::fmod(u * cycles, 1.0) * 3.0;
            const int edge = std::min(2, static_cast<int>(x));
            h = u >= 1 ? v[0] : lerp(v[edge], v[(edge + 1) % 3], x - edge);
            axis = F;
            normal = -1.0 * kUp;
            post = Posture::kPointing;
            break;
          }
          case ActionKind::kBeckon: {
            const Vec3 far = S + 0.45 * F - 0.18 * kUp, near = S + 0.22 * F - 0.10 * kUp;
            const double x = 0.5 - 0.5 * std::cos(2 * kPi * (reps ? reps : 2) * u);
            h = far + (x * std::min(1.0, sz)) * (near - far);
            axis = F;
            normal = kUp;
            pole = normalized(0.5 * out - kUp);
            break;
          }
          case ActionKind::kPickUp:
          case ActionKind::kPutDown: {
            const Vec3 low = S + 0.30 * F - 0.45 * kUp + 0.05 * out;
            const Vec3 high = low + std::min(1.3, sz) * (Vec3{0, 0, 0.40} + 0.02 * F);
            const double x = smooth(u);
            h = a.kind == ActionKind::kPickUp ? lerp(low, high, x) : lerp(high, low, x);
            axis = F;
            normal = -1.0 * out;
            post = Posture::kFist;
            break;
          }
          case ActionKind::kCrossHands: {
            // In front of the chest, fingers up, palms forward; each hand from its own side
            // (0.16 m from the body's mid line) to the other side and back, once per cycle.
            // The right hand passes 0.08 m in front of the left and 0.04 m higher, so the
            // hands overlap in the image without going through each other.
            const Vec3 c = root + (d.shoulder_height - 0.14) * kUp + 0.30 * F;
            const double x = 0.5 - 0.5 * std::cos(2 * kPi * (reps ? reps : 2) * u);
            const double front = side == 1 ? 0.05 : -0.03, high = side == 1 ? 0.02 : -0.02;
            h = c + (0.16 * std::min(1.5, sz) * (1 - 2 * x)) * out + front * F + high * kUp;
            pole = normalized(0.7 * out - 0.7 * kUp);
            break;
          }
          case ActionKind::kHandBehindBody: {
            // Behind the lower back near the mid line, hidden by the torso from the front.
            h = root + (d.hip_height + 0.13 * d.scale) * kUp - (d.torso_depth + 0.09) * F +
                (0.05 * d.scale) * out;
            axis = -1.0 * kUp;
            normal = -1.0 * F;
            post = Posture::kRelaxed;
            pole = normalized(out - 0.6 * F);
            break;
          }
          default: {  // hold_posture
            h = S + 0.32 * F + 0.02 * kUp - 0.06 * out;
            post = a.posture;
            // turn_left / turn_right: the flat hand held level, fingers towards the person's
            // left / right (thesis Figure 4-5 c).
            if (post == Posture::kTurnLeft) axis = L;
            if (post == Posture::kTurnRight) axis = -1.0 * L;
            break;
          }
        }
        ArmTarget r;
        r.axis = normalized(axis);
        r.normal = perp_to(normal, r.axis, F);
        r.posture = post;
        const auto ew = solve_arm(S, h - d.wrist_to_palm * r.axis, d.upper_arm, d.forearm, pole);
        r.elbow = ew[0];
        r.wrist = ew[1];
        return r;
      };
      auto local = [&](Vec3 w) { return Vec3{dot(w - root, F), dot(w - root, L), (w - root).z}; };
      auto room = [&](Vec3 l) { return root + l.x * F + l.y * L + l.z * kUp; };
      auto room_dir = [&](Vec3 l) { return l.x * F + l.y * L + l.z * kUp; };
      ArmTarget target;
      double lift = kGestureLift;
      std::string ph;
      if (a.kind == ActionKind::kPointAt) {
        lift = kPointLift;
        ArmPlan& plan = plans_[e];
        if (!plan.made) {
          plan.made = true;
          const Vec3 tp = a.target.point;
          Vec3 hf, hl, hu;
          double yr, pt;
          angles_to(tp, yr, pt);
          head_axes(facing + std::clamp(yr, -85 * kDeg, 85 * kDeg), pt, hf, hl, hu);
          const Vec3 eye = b.head_centre + d.eye_forward * hf + d.eye_up * hu;
          const double hb = im.hand_behind_fingertip_m;
          const double c = d.forearm + d.wrist_to_palm + hb;
          Vec3 E, W, f;
          if (a.method == PointMethod::kEyeHand) {
            const Vec3 dd = perturb_direction(tp - eye, dr.aim1, dr.aim2);
            const Vec3 nn = perp_to(eye - S, dd, kUp);
            const double dev = dr.deviation_deg * kDeg;
            f = normalized(std::cos(dev) * dd + std::sin(dev) * nn);
            const Vec3 q = eye - c * f - S;
            const double qd = dot(q, dd);
            const double disc = qd * qd - dot(q, q) + d.upper_arm * d.upper_arm;
            const double s = disc >= 0 ? -qd + std::sqrt(disc) : std::max(0.2, -qd);
            const Vec3 tip = eye + s * dd;
            E = tip - c * f;
            E = S + d.upper_arm * normalized(E - S);
            f = normalized(tip - E);
            W = E + d.forearm * f;
          } else {
            Vec3 u;
            if (a.arm == ArmStyle::kOutstretched) {
              u = normalized(normalized(tp - S) - 0.15 * kUp);
            } else {
              Vec3 hz = tp - S;
              hz.z = 0;
              u = normalized(-0.8 * kUp + 0.45 * normalized(hz) + 0.25 * out);
            }
            E = S + d.upper_arm * u;
            f = perturb_direction(tp - E, dr.aim1, dr.aim2);
            W = E + d.forearm * f;
          }
          plan.elbow = local(E);
          plan.wrist = local(W);
          plan.axis = local(root + f);
          plan.normal = local(root + perp_to(-1.0 * kUp, f, F));
        }
        target.elbow = room(plan.elbow);
        target.wrist = room(plan.wrist);
        target.axis = normalized(room_dir(plan.axis));
        target.normal = normalized(room_dir(plan.normal));
        target.posture = Posture::kPointing;
        ph = tau < lift ? "raise" : tau > total - lift ? "lower" : "hold";
        if (tau < lift)
          pose = blend(rest, target, smooth(tau / lift), S, d);
        else if (tau > total - lift)
          pose = blend(rest, target, smooth((total - tau) / lift), S, d);
        else
          pose = target;
      } else {
        const bool held =
            a.kind == ActionKind::kHoldPosture || a.kind == ActionKind::kHandBehindBody;
        const double pause = held ? 0.0 : kGesturePause;
        if (a.kind == ActionKind::kHoldPosture) lift = kPostureLift;
        if (a.kind == ActionKind::kHandBehindBody) lift = kBehindMove;
        const double motion = std::max(1e-6, total - 2 * (lift + pause));
        const double u = std::clamp((tau - lift - pause) / motion, 0.0, 1.0);
        if (tau < lift) {
          pose = blend(rest, gesture_target(0), smooth(tau / lift), S, d);
          ph = "raise";
        } else if (tau > total - lift) {
          pose = blend(rest, gesture_target(1), smooth((total - tau) / lift), S, d);
          ph = "lower";
        } else {
          pose = gesture_target(u);
          ph = held ? "hold" : (u <= 0 || u >= 1) ? "pause" : "move";
        }
      }
      for (ActiveAction& aa : st.actions)
        if (aa.entry == e) aa.phase = ph;
      st.hand_entry[side] = e;
    }
    arm.elbow = pose.elbow;
    arm.wrist = pose.wrist;
    arm.hand.axis = pose.axis;
    arm.hand.normal = pose.normal;
    arm.hand.posture = pose.posture;
    if (e >= 0 && s_.script[e].kind == ActionKind::kPointAt) {
      arm.hand.fingertip = pose.wrist + (d.wrist_to_palm + im.hand_behind_fingertip_m) * pose.axis;
      arm.hand.centre = arm.hand.fingertip - im.hand_behind_fingertip_m * pose.axis;
    } else {
      arm.hand.centre = pose.wrist + d.wrist_to_palm * pose.axis;
      arm.hand.fingertip = arm.hand.centre + finger_length(pose.posture, d, im) * pose.axis;
    }
    st.posture[side] = pose.posture;
  }

  // The clip's limbs. The palm centre is the clip's hand joint (what the emotion model was
  // trained on), the wrist wrist_to_palm behind it along the forearm.
  if (motion_entry >= 0) {
    for (int side = 0; side < 2; ++side) {
      const Vec3 out = (side == 0 ? 1.0 : -1.0) * L;
      ArmPose& arm = b.arm[side];
      arm.shoulder = mp.shoulder[side];
      arm.elbow = mp.elbow[side];
      HandPose& h = arm.hand;
      h.axis = normalized(mp.hand[side] - mp.elbow[side]);
      h.centre = mp.hand[side];
      arm.wrist = h.centre - d.wrist_to_palm * h.axis;
      h.normal = perp_to(-1.0 * out, h.axis, F);
      h.posture = Posture::kRelaxed;
      h.fingertip = h.centre + finger_length(Posture::kRelaxed, d, im) * h.axis;
      st.posture[side] = Posture::kRelaxed;
      st.hand_entry[side] = -1;
      b.hip[side] = mp.hip[side];
      b.knee[side] = mp.knee[side];
      b.foot[side] = mp.ankle[side];
    }
    for (ActiveAction& aa : st.actions)
      if (aa.entry == motion_entry) aa.phase = "move";
  }

  // Pointing truth from the posed body.
  for (int side = 0; side < 2; ++side) {
    const int e = st.hand_entry[side];
    if (e < 0 || s_.script[e].kind != ActionKind::kPointAt) continue;
    const Action& a = s_.script[e];
    PointingState ptg;
    ptg.entry = e;
    for (const ActiveAction& aa : st.actions)
      if (aa.entry == e) ptg.phase = aa.phase;
    ptg.method = a.method;
    ptg.arm = a.arm;
    ptg.hand = a.hand;
    ptg.target = a.target;
    ptg.target_point = a.target.point;
    const ArmPose& arm = b.arm[side];
    ptg.eye_hand_origin = b.eye_centre;
    ptg.eye_hand_direction = normalized(arm.hand.fingertip - b.eye_centre);
    ptg.forearm_origin = arm.elbow;
    ptg.forearm_direction = normalized(arm.hand.fingertip - arm.elbow);
    if (a.method == PointMethod::kEyeHand) {
      ptg.ray_origin = ptg.eye_hand_origin;
      ptg.ray_direction = ptg.eye_hand_direction;
    } else {
      ptg.ray_origin = ptg.forearm_origin;
      ptg.ray_direction = ptg.forearm_direction;
    }
    ptg.aim_error_deg = angle_between_deg(ptg.ray_direction, ptg.target_point - ptg.ray_origin);
    ptg.forearm_vs_eye_line_deg =
        angle_between_deg(ptg.forearm_direction, ptg.target_point - b.eye_centre);
    if (!st.pointing || ptg.phase == "hold") st.pointing = ptg;
  }
}

}  // namespace hri::sim
