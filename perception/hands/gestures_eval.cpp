#include "perception/hands/gestures_eval.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <map>
#include <sstream>

#include "perception/hands/hands_stage.h"
#include "perception/presence_eval.h"
#include "perception/source_kinds.h"
#include "perception/vision/face_tracker.h"
#include "storage/events/hands_events.h"

namespace hri {
namespace {

using json = nlohmann::json;

struct Interval {
  std::string entry, type, person, hand, expected;  // expected: the event name that is right
  std::int64_t start_us = 0, end_us = 0;
};

std::string motion_name(const std::string& action) {
  if (action == "wave") return "wave_hand";
  if (action == "beckon" || action == "come_here") return "come_here";
  return action;  // draw_triangle, pick_up, put_down
}

std::string posture_name(const std::string& truth) {
  if (truth == "open_palm") return "open_hand";
  if (truth == "pointing") return "one";
  if (truth == "v") return "victory";
  return truth;
}

// The hand whose truth names `entry` as its action ("right" when neither does).
std::string side_of(const json& person, const std::string& entry) {
  for (const char* side : {"left", "right"}) {
    const auto& h = person["hands"][side];
    if (h.contains("action") && h["action"].is_string() && h["action"] == entry) return side;
  }
  return "right";
}

bool is_motion(const std::string& type) {
  return type == "wave" || type == "draw_triangle" || type == "beckon" || type == "come_here" ||
         type == "pick_up" || type == "put_down";
}

struct ScenarioResult {
  std::int64_t frames = 0;
  std::vector<Interval> motions, holds;
  std::vector<Event> events;
  std::map<std::string, std::string> person_of;  // presence person id → truth person id
};

// Runs one scenario through face tracking, presence and the hands stage; collects the truth's
// action intervals and the stage's events.
Result<ScenarioResult> run(const std::string& spec, const EvalArgs& args) {
  auto src = open_eval_scenario(spec, args);
  if (!src.ok()) return src.status();
  auto faces = FaceTracker::create();
  if (!faces.ok()) return faces.status();
  PresenceOptions po;
  po.id_seed = args.seed;
  PresenceTracker presence(po);
  HandsOptions ho;
  ho.seed = args.seed;
  auto stage = HandsStage::create(ho);
  if (!stage.ok()) return stage.status();
  ScenarioResult r;
  std::map<std::string, Interval> open;  // by entry
  std::int64_t last_us = 0;
  while (true) {
    auto f = (*src)->next(std::chrono::milliseconds(2000));
    if (!f.ok()) {
      if (f.status().code() == Status::Code::kNotFound) break;
      return f.status();
    }
    const Frame& frame = **f;
    last_us = frame.time_us;
    auto obs = (*faces)->process(frame);
    if (!obs.ok()) return obs.status();
    (void)presence.update(frame, *obs);
    const auto people = presence.people();
    for (Event& e : (*stage)->process(*f, people)) r.events.push_back(std::move(e));
    ++r.frames;
    const json truth = json::parse(frame.truth_json);
    for (const auto& p : truth["people"]) {
      if (!p.value("present", false) || !p.contains("actions")) continue;
      const std::string pid = p["id"];
      // The presence person nearest this truth person's head is them.
      if (p.contains("head") && !people.empty()) {
        const auto& hp = p["head"]["position"];
        const Vec3 head{hp[0].get<double>(), hp[1].get<double>(), hp[2].get<double>()};
        double best = 0.5;
        for (const auto& [id, st] : people)
          if (norm(st.position - head) < best) {
            best = norm(st.position - head);
            r.person_of[id] = pid;
          }
      }
      for (const auto& a : p["actions"]) {
        const std::string type = a.value("type", "");
        const std::string phase = a.value("phase", "");
        const std::string entry = a.value("entry", "");
        const bool motion = is_motion(type);
        // Holds of a shape with a generic template (not "relaxed"), from the start of the raise:
        // a posture event's time is the first frame of its run, and the hand often has its shape
        // before it is fully up. The lowering is left out.
        const bool hold =
            type == "hold_posture" && (phase == "raise" || phase == "hold") &&
            posture_name(p["hands"][side_of(p, entry)].value("posture", "")) != "relaxed";
        if (!motion && !hold) continue;
        auto it = open.find(entry);
        if (it == open.end()) {
          Interval iv;
          iv.entry = entry;
          iv.type = type;
          iv.person = pid;
          iv.start_us = frame.time_us;
          iv.hand = side_of(p, entry);
          if (motion) iv.expected = motion_name(type);
          if (hold)
            iv.expected =
                posture_name(p["hands"][iv.hand.empty() ? "right" : iv.hand].value("posture", ""));
          it = open.emplace(entry, iv).first;
        }
        it->second.end_us = frame.time_us;
      }
    }
  }
  for (Event& e : (*stage)->flush(last_us)) r.events.push_back(std::move(e));
  for (auto& [entry, iv] : open) (is_motion(iv.type) ? r.motions : r.holds).push_back(iv);
  return r;
}

std::string fmt(double v, int digits) {
  char b[32];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

}  // namespace

Result<EvalOutcome> eval_gestures(const EvalArgs& args) {
  if (args.train)
    return Status::InvalidArgument(
        "eval gestures uses the built-in definitions and templates: --train is not used");
  auto specs = eval_scenarios(args, {"gestures", "hands_short_sleeves"});
  if (!specs.ok()) return specs.status();
  std::map<std::string, std::pair<int, int>> motion_by_name;    // expected → (right, all)
  std::map<std::string, std::map<std::string, int>> confusion;  // expected → got → n
  int motion_false = 0, posture_events = 0, posture_wrong = 0, holds = 0, holds_ok = 0;
  std::ostringstream rep;
  json per = json::array();
  for (const std::string& spec : *specs) {
    auto r = run(spec, args);
    if (!r.ok()) return r.status().with_context("scenario " + spec);
    std::vector<bool> used(r->events.size(), false);
    int sc_motion_ok = 0, sc_false = 0, sc_wrong = 0, sc_post = 0;
    for (const Interval& iv : r->motions) {
      bool ok = false;
      std::string got = "(none)";
      for (size_t i = 0; i < r->events.size(); ++i) {
        const Event& e = r->events[i];
        if (e.type != kGestureMotion) continue;
        const auto m = e.payload.get<GestureMotion>();
        if (m.end_at < iv.start_us || m.start_at > iv.end_us) continue;
        if (r->person_of.count(m.person_id) && r->person_of[m.person_id] != iv.person) continue;
        used[i] = true;
        if (m.name == iv.expected && (iv.hand.empty() || m.hand == iv.hand)) ok = true;
        if (got == "(none)" || m.name == iv.expected) got = m.name;
      }
      auto& c = motion_by_name[iv.expected];
      ++c.second;
      c.first += ok;
      sc_motion_ok += ok;
      ++confusion[iv.expected][got];
    }
    for (size_t i = 0; i < r->events.size(); ++i)
      if (r->events[i].type == kGestureMotion && !used[i]) ++sc_false;
    for (const Interval& iv : r->holds) {
      ++holds;
      bool first = true;
      for (const Event& e : r->events) {
        if (e.type != kGesturePosture || e.occurred_at < iv.start_us || e.occurred_at > iv.end_us)
          continue;
        const auto g = e.payload.get<GesturePosture>();
        if (!iv.hand.empty() && g.hand != iv.hand) continue;
        ++sc_post;
        const bool right = g.name == iv.expected;
        sc_wrong += !right;
        if (first) holds_ok += right;
        first = false;
        ++confusion["posture " + iv.expected][g.name];
      }
    }
    motion_false += sc_false;
    posture_events += sc_post;
    posture_wrong += sc_wrong;
    rep << std::filesystem::path(spec).stem().string() << ": " << r->frames << " frames, motion "
        << sc_motion_ok << "/" << r->motions.size() << " (false " << sc_false
        << "), posture events " << sc_post << " (wrong " << sc_wrong << ") over " << r->holds.size()
        << " holds\n";
    per.push_back({{"scenario", spec},
                   {"frames", r->frames},
                   {"motion_ok", sc_motion_ok},
                   {"motions", r->motions.size()},
                   {"motion_false", sc_false},
                   {"posture_events", sc_post},
                   {"posture_wrong", sc_wrong}});
  }
  rep << "\nper gesture (performed → recognised):\n";
  int m_ok = 0, m_all = 0;
  for (const auto& [name, c] : motion_by_name) {
    rep << "  " << name << ": " << c.first << "/" << c.second << "\n";
    m_ok += c.first;
    m_all += c.second;
  }
  rep << "\nconfusion (truth → reported: count):\n";
  for (const auto& [truth, got] : confusion) {
    rep << "  " << truth << " →";
    for (const auto& [g, n] : got) rep << " " << g << ":" << n;
    rep << "\n";
  }
  EvalOutcome out;
  out.report = rep.str();
  const double recall = m_all ? static_cast<double>(m_ok) / m_all : 0;
  const double perr = posture_events ? static_cast<double>(posture_wrong) / posture_events : 0;
  out.metrics = {{"motion_recall", fmt(recall, 3)},
                 {"motion_false", std::to_string(motion_false)},
                 {"posture_error", fmt(perr, 3)},
                 {"posture_events", std::to_string(posture_events)},
                 {"holds_recognised", std::to_string(holds_ok) + "/" + std::to_string(holds)},
                 {"seed", std::to_string(args.seed)}};
  out.details = {{"scenarios", per},
                 {"motion_recall", recall},
                 {"posture_error", perr},
                 {"confusion", confusion}};
  return out;
}

}  // namespace hri
