#include "perception/hands/motion_gestures.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "storage/events/embedded_file.h"

namespace hri {

extern const EmbeddedFile kEmbeddedModels[];

namespace {

constexpr const char* kFormat = "hri-gestures/1";
constexpr const char* kBuiltinName = "gestures.json";

bool finite(const Vec3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

const char* hand_name(GestureHand h) {
  switch (h) {
    case GestureHand::kLeft:
      return "left";
    case GestureHand::kRight:
      return "right";
    default:
      return "any";
  }
}

Result<Vec3> vec3_from(const nlohmann::json& j, const std::string& what) {
  if (!j.is_array() || j.size() != 3) return Status::InvalidArgument(what + " is not [x, y, z]");
  Vec3 v;
  double* out[3] = {&v.x, &v.y, &v.z};
  for (int i = 0; i < 3; ++i) {
    if (!j[i].is_number()) return Status::InvalidArgument(what + " holds a non-number");
    *out[i] = j[i].get<double>();
  }
  if (!finite(v)) return Status::InvalidArgument(what + " is not finite");
  return v;
}

}  // namespace

Status validate_gesture_definition(const GestureDefinition& d) {
  const std::string who = "gesture '" + d.name + "'" + (d.owner.empty() ? "" : " of " + d.owner);
  if (d.name.empty()) return Status::InvalidArgument("a gesture definition has no name");
  if (d.states.empty()) return Status::InvalidArgument(who + " has no states");
  for (std::size_t i = 0; i < d.states.size(); ++i) {
    const auto& s = d.states[i];
    const std::string at = who + " state " + std::to_string(i);
    if (!finite(s.centre_m)) return Status::InvalidArgument(at + ": centre is not finite");
    if (!finite(s.threshold_m)) return Status::InvalidArgument(at + ": threshold is not finite");
    if (s.threshold_m.x <= 0 || s.threshold_m.y <= 0 || s.threshold_m.z <= 0)
      return Status::InvalidArgument(at + ": thresholds must be > 0");
  }
  if (d.cycle_from < -1 || d.cycle_from >= static_cast<int>(d.states.size()))
    return Status::InvalidArgument(who + ": cycle_from " + std::to_string(d.cycle_from) +
                                   " is not -1 or a state index");
  return Status::Ok();
}

Result<std::vector<GestureDefinition>> parse_gesture_definitions(std::string_view json_text,
                                                                 const std::string& owner) {
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(json_text);
  } catch (const nlohmann::json::exception& e) {
    return Status::InvalidArgument(std::string("gesture definitions are not JSON: ") + e.what());
  }
  if (!doc.is_object() || !doc.contains("format") || doc["format"] != kFormat)
    return Status::InvalidArgument(
        std::string("gesture definitions: /format must be \"") + kFormat + "\"", "/format");
  if (!doc.contains("gestures") || !doc["gestures"].is_array())
    return Status::InvalidArgument("gesture definitions: /gestures must be an array", "/gestures");
  std::vector<GestureDefinition> out;
  const auto& gs = doc["gestures"];
  for (std::size_t gi = 0; gi < gs.size(); ++gi) {
    const auto& g = gs[gi];
    const std::string ptr = "/gestures/" + std::to_string(gi);
    if (!g.is_object()) return Status::InvalidArgument(ptr + ": not an object", ptr);
    GestureDefinition d;
    if (!g.contains("name") || !g["name"].is_string() || g["name"].get<std::string>().empty())
      return Status::InvalidArgument(ptr + "/name: a gesture needs a non-empty name",
                                     ptr + "/name");
    d.name = g["name"].get<std::string>();
    const std::string who = ptr + " (gesture '" + d.name + "')";
    d.owner = owner;
    if (owner.empty() && g.contains("owner")) {
      if (!g["owner"].is_string())
        return Status::InvalidArgument(who + ": owner is not a string", ptr + "/owner");
      d.owner = g["owner"].get<std::string>();
    }
    if (g.contains("hand")) {
      const std::string h = g["hand"].is_string() ? g["hand"].get<std::string>() : "";
      if (h == "any")
        d.hand = GestureHand::kAny;
      else if (h == "left")
        d.hand = GestureHand::kLeft;
      else if (h == "right")
        d.hand = GestureHand::kRight;
      else
        return Status::InvalidArgument(who + ": hand must be \"any\", \"left\" or \"right\"",
                                       ptr + "/hand");
    }
    if (g.contains("mirror_left")) {
      if (!g["mirror_left"].is_boolean())
        return Status::InvalidArgument(who + ": mirror_left is not true/false",
                                       ptr + "/mirror_left");
      d.mirror_left = g["mirror_left"].get<bool>();
    }
    if (g.contains("cycle_from")) {
      if (!g["cycle_from"].is_number_integer())
        return Status::InvalidArgument(who + ": cycle_from is not an integer", ptr + "/cycle_from");
      d.cycle_from = g["cycle_from"].get<int>();
    }
    if (!g.contains("states") || !g["states"].is_array())
      return Status::InvalidArgument(who + ": states must be an array", ptr + "/states");
    for (std::size_t si = 0; si < g["states"].size(); ++si) {
      const auto& s = g["states"][si];
      const std::string sp = ptr + "/states/" + std::to_string(si);
      if (!s.is_object() || !s.contains("centre_m") || !s.contains("threshold_m"))
        return Status::InvalidArgument(
            who + ": state " + std::to_string(si) + " needs centre_m and threshold_m", sp);
      auto c = vec3_from(s["centre_m"], who + " state " + std::to_string(si) + " centre_m");
      if (!c.ok()) return Status::InvalidArgument(c.status().message(), sp + "/centre_m");
      auto t = vec3_from(s["threshold_m"], who + " state " + std::to_string(si) + " threshold_m");
      if (!t.ok()) return Status::InvalidArgument(t.status().message(), sp + "/threshold_m");
      d.states.push_back({*c, *t});
    }
    Status st = validate_gesture_definition(d);
    if (!st.ok()) return Status::InvalidArgument(ptr + ": " + st.message(), ptr);
    out.push_back(std::move(d));
  }
  return out;
}

std::string gesture_definitions_to_json(const std::vector<GestureDefinition>& defs) {
  auto arr = [](const Vec3& v) { return nlohmann::json::array({v.x, v.y, v.z}); };
  nlohmann::json gs = nlohmann::json::array();
  for (const auto& d : defs) {
    nlohmann::json states = nlohmann::json::array();
    for (const auto& s : d.states)
      states.push_back({{"centre_m", arr(s.centre_m)}, {"threshold_m", arr(s.threshold_m)}});
    nlohmann::json g = {{"name", d.name},
                        {"hand", hand_name(d.hand)},
                        {"mirror_left", d.mirror_left},
                        {"states", states}};
    if (d.cycle_from >= 0) g["cycle_from"] = d.cycle_from;
    if (!d.owner.empty()) g["owner"] = d.owner;
    gs.push_back(std::move(g));
  }
  return nlohmann::json{{"format", kFormat}, {"gestures", gs}}.dump(1);
}

const std::vector<GestureDefinition>& builtin_gesture_definitions() {
  static const std::vector<GestureDefinition> defs = [] {
    for (const EmbeddedFile* f = kEmbeddedModels; f->name; ++f)
      if (std::string_view(f->name) == kBuiltinName) {
        auto r = parse_gesture_definitions(f->text, "");
        if (!r.ok()) throw std::logic_error("builtin gestures.json: " + r.status().to_string());
        return std::move(r.value());
      }
    throw std::logic_error("no builtin gestures.json in this build (perception/models/)");
  }();
  return defs;
}

// ---------------------------------------------------------------------------------------------
// The recogniser.

Result<GestureDefinition> scaled_gesture_definition(GestureDefinition def, double k) {
  if (!std::isfinite(k) || k <= 0)
    return Status::InvalidArgument("gesture '" + def.name + "': scale " + std::to_string(k) +
                                   " is not a finite number > 0");
  for (auto& s : def.states) {
    s.centre_m = k * s.centre_m;
    s.threshold_m = k * s.threshold_m;
  }
  return def;
}

MotionGestureRecognizer::MotionGestureRecognizer(HandSide hand, MotionOptions options)
    : hand_(hand), options_(options) {}

Status MotionGestureRecognizer::set_definitions(std::vector<GestureDefinition> defs) {
  for (const auto& d : defs) {
    Status s = validate_gesture_definition(d);
    if (!s.ok()) return s;
  }
  all_ = std::move(defs);
  rebuild_active();
  return Status::Ok();
}

void MotionGestureRecognizer::set_person(const std::string& owner) {
  if (owner == person_) return;
  person_ = owner;
  rebuild_active();
}

void MotionGestureRecognizer::rebuild_active() {
  active_.clear();
  auto for_hand = [&](const GestureDefinition& d) {
    return d.hand == GestureHand::kAny ||
           (d.hand == GestureHand::kLeft) == (hand_ == HandSide::kLeft);
  };
  std::map<std::string, bool> personal;  // names the current person has defined for this hand
  if (!person_.empty())
    for (const auto& d : all_)
      if (d.owner == person_ && for_hand(d)) personal[d.name] = true;
  for (const auto& d : all_) {
    if (!for_hand(d)) continue;
    const bool mine = !person_.empty() && d.owner == person_;
    const bool generic_kept = d.owner.empty() && !personal.count(d.name);
    if (!mine && !generic_kept) continue;
    GestureDefinition a = d;
    if (hand_ == HandSide::kLeft && a.mirror_left)
      for (auto& s : a.states) s.centre_m.x = -s.centre_m.x;
    active_.push_back(std::move(a));
  }
  reset();
}

void MotionGestureRecognizer::reset() {
  raw_.clear();
  have_smoothed_ = false;
  pending_.clear();
  window_.clear();
  paused_ = false;
  have_last_ = false;
  last_transition_us_ = 0;
  attempts_.clear();
}

std::vector<int> MotionGestureRecognizer::progress() const {
  std::vector<int> p(active_.size(), -1);
  for (const auto& a : attempts_)
    for (std::size_t k = 0; k < a.fsms.size(); ++k)
      if (!a.fsms[k].dropped) p[k] = std::max(p[k], a.fsms[k].state);
  return p;
}

bool MotionGestureRecognizer::inside(const GestureStateDef& s, const Vec3& rel) const {
  const double dx = (rel.x - s.centre_m.x) / s.threshold_m.x;
  const double dy = (rel.y - s.centre_m.y) / s.threshold_m.y;
  const double dz = (rel.z - s.centre_m.z) / s.threshold_m.z;
  return dx * dx + dy * dy + dz * dz < 1.0;
}

void MotionGestureRecognizer::step(Attempt& a, const Vec3& p, std::int64_t t, bool paused) {
  const Vec3 rel = p - a.anchor;
  for (std::size_t k = 0; k < a.fsms.size(); ++k) {
    Fsm& f = a.fsms[k];
    const GestureDefinition& d = active_[k];
    if (f.dropped) continue;
    const int n = static_cast<int>(d.states.size());
    const int next = f.state < 0 ? 0 : f.state + 1 < n ? f.state + 1 : d.cycle_from;
    bool in_cur = f.state >= 0 && inside(d.states[f.state], rel);
    const int to = !in_cur && next >= 0 && inside(d.states[next], rel) ? next : -1;  // 4.12
    if (to >= 0) {
      f.state = to;
      ++f.transitions;
      f.frozen = false;
      a.last_transition_us = t;
      last_transition_us_ = t;
      in_cur = true;
      if (f.state == n - 1) f.finished = true;
    }
    if (f.finished && f.state == n - 1) {
      if (in_cur) {
        f.end_us = t;
        if (paused) f.confirmed = true;
      } else if (f.confirmed) {
        f.frozen = true;  // the gesture is over for it (e.g. the arm is lowered)
      } else if (d.cycle_from < 0) {
        f.dropped = true;  // overshot its final state without stopping there
        continue;
      }
    }
    if (f.state >= 0 && !f.frozen) {  // 4.13
      f.error_sum += norm(rel - d.states[f.state].centre_m);
      ++f.error_n;
    }
  }
}

std::optional<MotionGesture> MotionGestureRecognizer::take(std::optional<MotionGesture> g) {
  if (g) pending_.push_back(std::move(*g));
  if (pending_.empty()) return std::nullopt;
  MotionGesture first = std::move(pending_.front());
  pending_.erase(pending_.begin());
  return first;
}

std::optional<MotionGesture> MotionGestureRecognizer::push(std::int64_t time_us,
                                                           const Vec3& position_m, bool tracked) {
  if (options_.smooth_s <= 0 && options_.rate_hz <= 0)
    return take(push_conditioned(time_us, position_m, tracked));
  const auto gap_us = static_cast<std::int64_t>(options_.max_gap_s * 1e6);
  if (!tracked || !finite(position_m)) {
    raw_.clear();  // nothing is averaged or interpolated across a missing position
    have_smoothed_ = false;
    return take(push_conditioned(time_us, position_m, false));
  }
  Vec3 q = position_m;
  if (options_.smooth_s > 0) {
    const auto win_us = static_cast<std::int64_t>(options_.smooth_s * 1e6);
    raw_.push_back({time_us, position_m});
    std::erase_if(raw_, [&](const TimedPosition& r) { return r.time_us <= time_us - win_us; });
    Vec3 sum;
    for (const auto& r : raw_) sum = sum + r.position_m;
    q = (1.0 / static_cast<double>(raw_.size())) * sum;
  }
  if (options_.rate_hz <= 0 || !have_smoothed_ || time_us - smoothed_.time_us > gap_us ||
      time_us <= smoothed_.time_us) {
    const auto period_us =
        options_.rate_hz > 0 ? static_cast<std::int64_t>(1e6 / options_.rate_hz) : 0;
    have_smoothed_ = true;
    smoothed_ = {time_us, q};
    next_tick_us_ = time_us + period_us;
    return take(push_conditioned(time_us, q, true));
  }
  const auto period_us =
      std::max<std::int64_t>(1, static_cast<std::int64_t>(1e6 / options_.rate_hz));
  const double span = static_cast<double>(time_us - smoothed_.time_us);
  for (; next_tick_us_ <= time_us; next_tick_us_ += period_us) {
    const double u = static_cast<double>(next_tick_us_ - smoothed_.time_us) / span;
    if (auto g = push_conditioned(next_tick_us_,
                                  smoothed_.position_m + u * (q - smoothed_.position_m), true))
      pending_.push_back(std::move(*g));
  }
  smoothed_ = {time_us, q};
  return take(std::nullopt);
}

std::optional<MotionGesture> MotionGestureRecognizer::push_conditioned(std::int64_t time_us,
                                                                       const Vec3& position_m,
                                                                       bool tracked) {
  const auto gap_us = static_cast<std::int64_t>(options_.max_gap_s * 1e6);
  std::optional<MotionGesture> out;
  if (have_last_ && time_us - last_.time_us > gap_us) {
    // The track was lost too long: whatever was going on has ended; a pause cannot span it.
    out = end_episode(last_.time_us, nullptr);
    attempts_.clear();
    window_.clear();
    paused_ = false;
    have_last_ = false;
  }
  if (!tracked || !finite(position_m)) return out;
  have_last_ = true;
  last_ = {time_us, position_m};

  const auto pause_us = static_cast<std::int64_t>(options_.pause_s * 1e6);
  window_.push_back({time_us, position_m});
  while (window_.size() >= 2 && window_[1].time_us <= time_us - pause_us)
    window_.erase(window_.begin());
  bool paused = false;
  Vec3 mean;
  if (time_us - window_.front().time_us >= pause_us && window_.size() >= 2) {
    for (const auto& w : window_) mean = mean + w.position_m;
    mean = (1.0 / static_cast<double>(window_.size())) * mean;
    paused = true;
    for (const auto& w : window_)
      if (norm(w.position_m - mean) > options_.pause_radius_m) {
        paused = false;
        break;
      }
  }
  if (paused) {
    Attempt* open = nullptr;
    for (auto& a : attempts_)
      if (a.open) open = &a;
    if (open && options_.drifting_pause_moves &&
        norm(mean - open->origin) > options_.pause_radius_m) {
      // The "pause" drifts: a slow stroke, not a pause. The attempt keeps its anchor and follows
      // the motion; the pause goes on in a new attempt.
      open->open = false;
      open = nullptr;
    }
    if (!open) {
      attempts_.emplace_back();
      open = &attempts_.back();
      open->origin = mean;
    }
    open->anchor = mean;
    open->start_us = time_us;
    open->last_transition_us = time_us;
    open->fsms.assign(active_.size(), Fsm{});
  } else {
    for (auto& a : attempts_) a.open = false;
  }
  paused_ = paused;

  for (auto& a : attempts_)
    if (!a.open) step(a, position_m, time_us, paused);

  // Attempts that never finished anything and have been quiet for T_thr are over.
  const auto thr_us = static_cast<std::int64_t>(options_.t_thr_s * 1e6);
  std::erase_if(attempts_, [&](const Attempt& a) {
    if (a.open) return false;
    for (const auto& f : a.fsms)
      if (f.finished && !f.dropped) return false;
    return time_us - a.last_transition_us > thr_us;
  });

  bool any_finished = false;
  for (const auto& a : attempts_)
    for (const auto& f : a.fsms) any_finished |= f.finished && !f.dropped;
  if (!out && any_finished && time_us - last_transition_us_ >= thr_us)
    out = end_episode(time_us, &position_m);
  return out;
}

std::optional<MotionGesture> MotionGestureRecognizer::flush(std::int64_t time_us) {
  raw_.clear();
  have_smoothed_ = false;
  if (!pending_.empty()) return take(std::nullopt);  // flushed again until it returns nothing
  auto g = end_episode(time_us, nullptr);
  attempts_.clear();
  window_.clear();
  paused_ = false;
  have_last_ = false;
  return g;
}

std::optional<MotionGesture> MotionGestureRecognizer::end_episode(std::int64_t /*time_us*/,
                                                                  const Vec3* /*last*/) {
  const Attempt* best_a = nullptr;
  std::size_t best_k = 0;
  double best_err = 0;
  std::map<std::size_t, GestureCandidate> cands;  // per active definition, its best showing
  for (const auto& a : attempts_) {
    for (std::size_t k = 0; k < a.fsms.size(); ++k) {
      const Fsm& f = a.fsms[k];
      if (f.transitions == 0) continue;
      const auto& d = active_[k];
      GestureCandidate c;
      c.name = d.name;
      c.owner = d.owner;
      c.prs = std::min(1.0, static_cast<double>(f.transitions) / d.states.size());
      c.error = f.error_n ? f.error_sum / static_cast<double>(f.error_n) : 0;
      c.finished = f.finished && !f.dropped;
      auto it = cands.find(k);
      if (it == cands.end() || c.finished > it->second.finished ||
          (c.finished == it->second.finished &&
           (c.prs > it->second.prs || (c.prs == it->second.prs && c.error < it->second.error))))
        cands[k] = c;
      if (c.finished && (!best_a || c.error < best_err)) {
        best_a = &a;
        best_k = k;
        best_err = c.error;
      }
    }
  }
  std::optional<MotionGesture> g;
  if (best_a) {
    const Fsm& f = best_a->fsms[best_k];
    MotionGesture m;
    m.name = active_[best_k].name;
    m.owner = active_[best_k].owner;
    m.hand = hand_;
    m.prs = 1.0;
    m.error = best_err;
    m.start_us = best_a->start_us;
    m.end_us = std::max(f.end_us, best_a->last_transition_us);
    for (auto& [k, c] : cands) m.candidates.push_back(c);
    std::sort(m.candidates.begin(), m.candidates.end(), [](const auto& x, const auto& y) {
      if (x.finished != y.finished) return x.finished;
      if (x.prs != y.prs) return x.prs > y.prs;
      return x.error < y.error;
    });
    g = std::move(m);
  }
  // Everything in progress belongs to this episode; only a pause still going on stays open.
  std::erase_if(attempts_, [](const Attempt& a) { return !a.open; });
  return g;
}

// ---------------------------------------------------------------------------------------------
// Learning from demonstrations.

namespace {

std::vector<Vec3> smooth_positions(const std::vector<TimedPosition>& d, double window_s) {
  const auto half = static_cast<std::int64_t>(window_s * 0.5e6);
  std::vector<Vec3> out(d.size());
  std::size_t lo = 0, hi = 0;
  Vec3 sum;
  for (std::size_t i = 0; i < d.size(); ++i) {
    while (hi < d.size() && d[hi].time_us <= d[i].time_us + half) sum = sum + d[hi++].position_m;
    while (d[lo].time_us < d[i].time_us - half) sum = sum - d[lo++].position_m;
    out[i] = (1.0 / static_cast<double>(hi - lo)) * sum;
  }
  return out;
}

// Points at n + 1 evenly spaced arc-length fractions 0..1 of a polyline.
std::vector<Vec3> resample(const std::vector<Vec3>& p, int n, double* length) {
  std::vector<double> s(p.size(), 0);
  for (std::size_t i = 1; i < p.size(); ++i) s[i] = s[i - 1] + norm(p[i] - p[i - 1]);
  *length = s.back();
  std::vector<Vec3> out;
  std::size_t j = 0;
  for (int i = 0; i <= n; ++i) {
    const double target = s.back() * i / n;
    while (j + 1 < p.size() - 1 && s[j + 1] < target) ++j;
    const double seg = s[j + 1] - s[j];
    const double u = seg > 0 ? std::clamp((target - s[j]) / seg, 0.0, 1.0) : 0;
    out.push_back(p[j] + u * (p[j + 1] - p[j]));
  }
  return out;
}

Vec3 at_fraction(const std::vector<Vec3>& r, double f) {
  const double x = f * static_cast<double>(r.size() - 1);
  const auto i = std::min(static_cast<std::size_t>(x), r.size() - 2);
  const double u = x - static_cast<double>(i);
  return r[i] + u * (r[i + 1] - r[i]);
}

// Dynamic time warping of two polylines: the mean distance of matched points along the best
// warping path; `match` (optional) gets, per point of `ref`, the mean of the points of `p`
// matched to it.
double dtw(const std::vector<Vec3>& ref, const std::vector<Vec3>& p, std::vector<Vec3>* match) {
  const std::size_t n = ref.size(), m = p.size();
  constexpr double kInf = 1e300;
  std::vector<double> c((n + 1) * (m + 1), kInf);
  std::vector<int> len((n + 1) * (m + 1), 0);
  auto at = [&](std::size_t i, std::size_t j) { return i * (m + 1) + j; };
  c[at(0, 0)] = 0;
  for (std::size_t i = 1; i <= n; ++i)
    for (std::size_t j = 1; j <= m; ++j) {
      std::size_t from = at(i - 1, j - 1);
      if (c[at(i - 1, j)] < c[from]) from = at(i - 1, j);
      if (c[at(i, j - 1)] < c[from]) from = at(i, j - 1);
      c[at(i, j)] = c[from] + norm(ref[i - 1] - p[j - 1]);
      len[at(i, j)] = len[from] + 1;
    }
  if (match) {
    std::vector<Vec3> sum(n);
    std::vector<int> cnt(n, 0);
    std::size_t i = n, j = m;
    while (i > 0 && j > 0) {
      sum[i - 1] = sum[i - 1] + p[j - 1];
      ++cnt[i - 1];
      const double d = c[at(i - 1, j - 1)], u = c[at(i - 1, j)], l = c[at(i, j - 1)];
      if (d <= u && d <= l) {
        --i;
        --j;
      } else if (u <= l) {
        --i;
      } else {
        --j;
      }
    }
    match->assign(n, Vec3{});
    for (std::size_t k = 0; k < n; ++k) (*match)[k] = cnt[k] ? (1.0 / cnt[k]) * sum[k] : ref[k];
  }
  return c[at(n, m)] / std::max(1, len[at(n, m)]);
}

// The demonstrations smoothed, taken relative to their first position, trimmed of the rest at
// both ends and resampled by arc length to kSamples + 1 points.
constexpr int kSamples = 200;
Result<std::vector<std::vector<Vec3>>> prepare_demonstrations(
    const std::vector<std::vector<TimedPosition>>& demonstrations, const std::string& who,
    const LearnOptions& o, std::vector<double>* lengths) {
  std::vector<std::vector<Vec3>> paths;
  for (std::size_t di = 0; di < demonstrations.size(); ++di) {
    const auto& d = demonstrations[di];
    const std::string at = who + ": demonstration " + std::to_string(di);
    if (d.size() < 2) return Status::InvalidArgument(at + " is empty (needs 2+ positions)");
    for (const auto& p : d)
      if (!finite(p.position_m)) return Status::InvalidArgument(at + " has a non-finite position");
    auto sm = smooth_positions(d, o.smooth_s);
    const Vec3 origin = sm.front();
    for (auto& p : sm) p = p - origin;
    std::size_t first = 0, last = sm.size() - 1;
    while (first < sm.size() && norm(sm[first]) <= o.rest_radius_m) ++first;
    if (first == sm.size()) return Status::InvalidArgument(at + " does not move");
    while (last > first && norm(sm[last] - sm.back()) <= o.rest_radius_m) --last;
    std::vector<Vec3> trimmed(sm.begin() + static_cast<std::ptrdiff_t>(first ? first - 1 : 0),
                              sm.begin() + static_cast<std::ptrdiff_t>(last + 1));
    trimmed.push_back(sm.back());
    if (trimmed.size() < 2) return Status::InvalidArgument(at + " does not move");
    double len = 0;
    paths.push_back(resample(trimmed, kSamples, &len));
    lengths->push_back(len);
  }
  return paths;
}

// The demonstration with the smallest sum of DTW distances to the others.
std::size_t medoid(const std::vector<std::vector<Vec3>>& paths,
                   const std::vector<std::size_t>& members) {
  std::size_t best = members.front();
  double best_sum = 1e300;
  for (std::size_t a : members) {
    double sum = 0;
    for (std::size_t b : members)
      if (a != b) sum += dtw(paths[a], paths[b], nullptr);
    if (sum < best_sum) {
      best_sum = sum;
      best = a;
    }
  }
  return best;
}

Result<GestureDefinition> learn_from_paths(std::vector<std::vector<Vec3>> paths,
                                           std::vector<double> lengths, const std::string& name,
                                           const std::string& owner, const LearnOptions& o);

}  // namespace

GestureStateDef state_from_points(const std::vector<Vec3>& points, const LearnOptions& o) {
  Vec3 mean, sq;
  for (const Vec3& q : points) {
    mean = mean + q;
    sq = sq + Vec3{q.x * q.x, q.y * q.y, q.z * q.z};
  }
  const double n = static_cast<double>(points.size());
  mean = (1.0 / n) * mean;
  sq = (1.0 / n) * sq;
  auto thr = [&](double m, double s2) {
    return std::max(o.floor_m, o.spread_k * std::sqrt(std::max(0.0, s2 - m * m)));
  };
  return {mean, {thr(mean.x, sq.x), thr(mean.y, sq.y), thr(mean.z, sq.z)}};
}

Result<GestureDefinition> learn_gesture_definition(
    const std::vector<std::vector<TimedPosition>>& demonstrations, const std::string& name,
    const std::string& owner, const LearnOptions& o) {
  const std::string who = "learning gesture '" + name + "'";
  if (name.empty()) return Status::InvalidArgument("learning a gesture needs a name");
  if (demonstrations.empty()) return Status::InvalidArgument(who + ": no demonstration");
  std::vector<double> lengths;
  auto paths = prepare_demonstrations(demonstrations, who, o, &lengths);
  if (!paths.ok()) return paths.status();
  return learn_from_paths(std::move(paths.value()), std::move(lengths), name, owner, o);
}

namespace {

Result<GestureDefinition> learn_from_paths(std::vector<std::vector<Vec3>> paths,
                                           std::vector<double> lengths, const std::string& name,
                                           const std::string& owner, const LearnOptions& o) {
  const std::string who = "learning gesture '" + name + "'";
  if (o.dtw_align && paths.size() > 1) {
    // The medoid is the reference; every demonstration is warped onto it, so that a state's
    // centre averages the same part of the motion (arc-length fractions mix the raise of a
    // short demonstration with the waving of a long one).
    std::vector<std::size_t> all(paths.size());
    for (std::size_t i = 0; i < all.size(); ++i) all[i] = i;
    const std::size_t ref = medoid(paths, all);
    std::swap(paths[0], paths[ref]);
    std::swap(lengths[0], lengths[ref]);
    for (std::size_t i = 1; i < paths.size(); ++i) {
      std::vector<Vec3> m;
      dtw(paths[0], paths[i], &m);
      paths[i] = std::move(m);
    }
  }
  const double length0 = lengths[0];
  // Turning points of the first demonstration: direction change over +-w samples.
  const auto& r0 = paths[0];
  const int w = 6;
  std::vector<double> turn(r0.size(), 0);
  for (int i = w; i + w < static_cast<int>(r0.size()); ++i) {
    const Vec3 a = r0[i] - r0[i - w], b = r0[i + w] - r0[i];
    const double na = norm(a), nb = norm(b);
    if (na > 1e-9 && nb > 1e-9)
      turn[i] = std::acos(std::clamp(dot(a, b) / (na * nb), -1.0, 1.0)) * 180.0 / M_PI;
  }
  std::vector<double> keys = {0.0};
  for (int i = w; i + w < static_cast<int>(r0.size()); ++i) {
    if (turn[i] < o.turn_deg) continue;
    bool peak = true;
    for (int j = i - w; j <= i + w && peak; ++j)
      peak = turn[j] <= turn[i] && (j >= i || turn[j] < turn[i]);
    if (peak) keys.push_back(static_cast<double>(i) / kSamples);
  }
  keys.push_back(1.0);
  std::vector<double> fractions;
  for (double spacing = o.spacing_m;; spacing *= 1.25) {
    fractions.clear();
    for (std::size_t s = 1; s < keys.size(); ++s) {
      const double seg = (keys[s] - keys[s - 1]) * length0;
      const int n = std::max(1, static_cast<int>(std::lround(seg / spacing)));
      for (int j = 1; j <= n; ++j)
        fractions.push_back(keys[s - 1] + (keys[s] - keys[s - 1]) * j / n);
    }
    if (static_cast<int>(fractions.size()) <= o.max_states) break;
  }
  GestureDefinition def;
  def.name = name;
  def.owner = owner;
  for (double f : fractions) {
    std::vector<Vec3> at;
    for (const auto& p : paths) at.push_back(at_fraction(p, f));
    def.states.push_back(state_from_points(at, o));
  }
  // The hand at a state's centre must be clearly outside the previous state, or 4.12 could never
  // move on without overshooting. With dtw_align a state that close to the previous one is
  // merged into it (averaged demonstrations can bunch centres where the people differed; shrinking
  // the previous state instead would leave a cell no one passes through); the last state stays.
  constexpr double kMargin = 1.4;
  auto ratio = [](const GestureStateDef& prev, const GestureStateDef& cur) {
    const Vec3 dlt = cur.centre_m - prev.centre_m;
    return std::sqrt(std::pow(dlt.x / prev.threshold_m.x, 2) +
                     std::pow(dlt.y / prev.threshold_m.y, 2) +
                     std::pow(dlt.z / prev.threshold_m.z, 2));
  };
  if (o.dtw_align && def.states.size() > 2) {
    std::vector<GestureStateDef> kept = {def.states.front()};
    for (std::size_t i = 1; i < def.states.size(); ++i) {
      const bool last = i + 1 == def.states.size();
      if (ratio(kept.back(), def.states[i]) >= kMargin || last) {
        if (last && kept.size() > 1 && ratio(kept.back(), def.states[i]) < kMargin) kept.pop_back();
        kept.push_back(def.states[i]);
      }
    }
    def.states = std::move(kept);
  }
  for (std::size_t i = 1; i < def.states.size(); ++i) {
    auto& prev = def.states[i - 1];
    const double r = ratio(prev, def.states[i]);
    if (r < kMargin) {
      const double k = std::max(r, 1e-6) / kMargin;
      prev.threshold_m = k * prev.threshold_m;
    }
  }
  def.states.back().threshold_m = o.final_threshold_scale * def.states.back().threshold_m;
  Status st = validate_gesture_definition(def);
  if (!st.ok()) return Status::InvalidArgument(who + ": " + st.message());
  return def;
}

}  // namespace

Result<std::vector<GestureDefinition>> learn_gesture_variants(
    const std::vector<std::vector<TimedPosition>>& demonstrations, const std::string& name,
    const std::string& owner, int variants, const LearnOptions& o) {
  const std::string who = "learning gesture '" + name + "'";
  if (name.empty()) return Status::InvalidArgument("learning a gesture needs a name");
  if (demonstrations.empty()) return Status::InvalidArgument(who + ": no demonstration");
  if (variants < 1) return Status::InvalidArgument(who + ": variants must be >= 1");
  std::vector<double> lengths;
  auto prepared = prepare_demonstrations(demonstrations, who, o, &lengths);
  if (!prepared.ok()) return prepared.status();
  const auto& paths = *prepared;
  const std::size_t n = paths.size();
  const std::size_t k = std::min<std::size_t>(static_cast<std::size_t>(variants), n);
  std::vector<std::vector<double>> dist(n, std::vector<double>(n, 0));
  for (std::size_t a = 0; a < n; ++a)
    for (std::size_t b = a + 1; b < n; ++b)
      dist[a][b] = dist[b][a] = dtw(paths[a], paths[b], nullptr);
  // k-medoids: the first centre is the overall medoid, the next ones farthest from the chosen.
  std::vector<std::size_t> centres;
  {
    std::vector<std::size_t> all(n);
    for (std::size_t i = 0; i < n; ++i) all[i] = i;
    centres.push_back(medoid(paths, all));
  }
  while (centres.size() < k) {
    std::size_t far = 0;
    double far_d = -1;
    for (std::size_t i = 0; i < n; ++i) {
      double d = 1e300;
      for (std::size_t c : centres) d = std::min(d, dist[i][c]);
      if (d > far_d) {
        far_d = d;
        far = i;
      }
    }
    centres.push_back(far);
  }
  std::vector<std::size_t> member_of(n, 0);
  for (int iter = 0; iter < 10; ++iter) {
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t c = 0; c < k; ++c)
        if (dist[i][centres[c]] < dist[i][centres[member_of[i]]]) member_of[i] = c;
    bool moved = false;
    for (std::size_t c = 0; c < k; ++c) {
      std::vector<std::size_t> members;
      for (std::size_t i = 0; i < n; ++i)
        if (member_of[i] == c) members.push_back(i);
      if (members.empty()) continue;
      const std::size_t m = medoid(paths, members);
      moved |= m != centres[c];
      centres[c] = m;
    }
    if (!moved) break;
  }
  std::vector<GestureDefinition> out;
  for (std::size_t c = 0; c < k; ++c) {
    std::vector<std::vector<Vec3>> ps;
    std::vector<double> ls;
    ps.push_back(paths[centres[c]]);
    ls.push_back(lengths[centres[c]]);
    for (std::size_t i = 0; i < n; ++i)
      if (member_of[i] == c && i != centres[c]) {
        ps.push_back(paths[i]);
        ls.push_back(lengths[i]);
      }
    LearnOptions oc = o;
    oc.dtw_align = true;
    auto d = learn_from_paths(std::move(ps), std::move(ls), name, owner, oc);
    if (!d.ok()) return d.status();
    out.push_back(std::move(d.value()));
  }
  return out;
}

}  // namespace hri
