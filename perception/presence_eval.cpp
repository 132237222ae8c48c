#include "perception/presence_eval.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>
#include <sstream>

#include "perception/presence.h"
#include "perception/sim/scenario.h"
#include "perception/source_kinds.h"
#include "perception/vision/face_tracker.h"
#include "storage/events/sensing_events.h"

namespace hri {
namespace {

using nlohmann::json;

constexpr double kFrontalDeg = 30;        // faces turned further are not asked for
constexpr double kTrackPx = 20;           // a tracked face is within this of the truth's centre
constexpr double kAwayMinS = 0.5;         // a turn-away episode lasts at least this
constexpr double kRedetectWithinS = 1.0;  // ... and counts when the face is back this soon
constexpr double kAppearDtS = 0.2, kAppearCm = 5, kLeftDtS = 0.2;

Vec3 vec(const json& j) {
  if (j.is_array() && j.size() == 3) return {j[0].get<double>(), j[1].get<double>(), j[2]};
  return {j.value("x", 0.0), j.value("y", 0.0), j.value("z", 0.0)};
}

struct TruthPerson {
  std::int64_t first_face_us = -1;    // first frame with the face in view
  std::int64_t last_visible_us = -1;  // last frame their head is in the picture
  int arrivals = 0;
  bool was_present = false;
  std::optional<std::int64_t> away_since_us;
  std::optional<std::int64_t> back_at_us;  // a turn-away episode waiting to be re-detected
};

struct Appeared {
  std::string truth_id;
  std::int64_t at_us = 0;
  double dt_s = 0, err_cm = 0;
  bool first = false;  // the first appearance of that truth person (the one scored)
  bool ok = false;
};

struct ScenarioScore {
  std::int64_t frames = 0, face_frames = 0, tracked = 0;
  int episodes = 0, redetected = 0;
  std::vector<double> redetect_s;
  std::vector<Appeared> appeared;
  int truth_arrivals = 0, extra = 0;
  int left_total = 0, left_ok = 0;
  std::vector<double> left_dt_s;
  double face_ms = 0;
};

double median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

std::string fmt(double v, int digits = 3) {
  if (std::isnan(v)) return "-";
  char b[32];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

// The point the face tracker measures: the face's surface in front of the head centre (the
// simulator's truth gives it).
Vec3 truth_face_point(const json& person) { return vec(person["head"]["face_point"]); }

Result<ScenarioScore> run_scenario(const std::string& spec, const EvalArgs& args) {
  auto source = open_eval_scenario(spec, args);
  if (!source.ok()) return source.status();
  auto tracker = FaceTracker::create();
  if (!tracker.ok()) return tracker.status();
  PresenceOptions po;
  po.id_seed = args.seed;
  PresenceTracker presence(po);

  ScenarioScore sc;
  std::map<std::string, TruthPerson> truth_people;
  std::map<std::string, std::string> our_to_truth;  // person id → truth person id
  struct Left {
    std::string person_id;
    std::int64_t at_us;
  };
  std::vector<Left> lefts;
  std::map<std::int64_t, std::map<std::string, Vec3>> recent_points;  // frame → truth face points
  double face_ms_total = 0;

  for (;;) {
    auto r = (*source)->next(std::chrono::milliseconds(1000));
    if (!r.ok()) {
      if (r.status().code() == Status::Code::kNotFound) break;
      return r.status().with_context(spec);
    }
    const Frame& f = **r;
    ++sc.frames;
    const json truth = json::parse(f.truth_json);
    const auto t0 = std::chrono::steady_clock::now();
    auto faces = (*tracker)->process(f);
    face_ms_total +=
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (!faces.ok()) return faces.status().with_context(spec);
    const std::vector<Event> events = presence.update(f, *faces);

    auto near_face = [&](const json& box) {
      const double cx = box[0].get<double>() + box[2].get<double>() / 2;
      const double cy = box[1].get<double>() + box[3].get<double>() / 2;
      for (const FaceObservation& o : *faces)
        if (std::hypot(o.box.x + o.box.w / 2 - cx, o.box.y + o.box.h / 2 - cy) <= kTrackPx)
          return true;
      return false;
    };

    auto& points = recent_points[f.index];
    for (const json& p : truth["people"])
      if (p.value("present", false) && p.contains("head"))
        points[p["id"].get<std::string>()] = truth_face_point(p);
    while (recent_points.size() > 60) recent_points.erase(recent_points.begin());
    for (const json& p : truth["people"]) {
      TruthPerson& tp = truth_people[p["id"].get<std::string>()];
      const bool present = p.value("present", false);
      if (present && !tp.was_present) ++tp.arrivals;
      tp.was_present = present;
      if (!present) continue;
      // Gone is when the head has left the picture (a shoulder may linger at the edge).
      if (p.value("visible", false) && p.contains("head")) {
        const Vec3 c = f.camera.to_camera(vec(p["head"]["position"]));
        if (c.z > 0.3) {
          const auto px = f.camera.project(c);
          if (px[0] >= 0 && px[0] < f.width() && px[1] >= 0 && px[1] < f.height())
            tp.last_visible_us = f.time_us;
        }
      }
      // A face the detector can be asked to find: wholly in the picture, unoccluded, and turned
      // less than 30° from the camera (the frontal cascade's limit, thesis 3.2.2.2).
      const json& fb = p["face_box"];
      const bool whole = !fb.is_null() && fb[0].get<double>() >= 0 && fb[1].get<double>() >= 0 &&
                         fb[0].get<double>() + fb[2].get<double>() <= f.width() &&
                         fb[1].get<double>() + fb[3].get<double>() <= f.height();
      const bool in_view = whole && p["head"].value("frontal", false) &&
                           p["head"].value("to_camera_deg", 90.0) <= kFrontalDeg &&
                           !p.value("face_occluded", false);
      if (!in_view) {
        if (tp.first_face_us >= 0 && !tp.away_since_us) tp.away_since_us = f.time_us;
        continue;
      }
      const bool tracked = near_face(p["face_box"]);
      ++sc.face_frames;
      if (tracked) ++sc.tracked;
      if (tp.first_face_us < 0) tp.first_face_us = f.time_us;
      if (tp.away_since_us) {
        if ((f.time_us - *tp.away_since_us) / 1e6 >= kAwayMinS) {
          tp.back_at_us = f.time_us;
          ++sc.episodes;
        }
        tp.away_since_us.reset();
      }
      if (tp.back_at_us) {
        const double since = (f.time_us - *tp.back_at_us) / 1e6;
        if (tracked && since <= kRedetectWithinS) {
          ++sc.redetected;
          sc.redetect_s.push_back(since);
          tp.back_at_us.reset();
        } else if (since > kRedetectWithinS) {
          tp.back_at_us.reset();
        }
      }
    }

    for (const Event& e : events) {
      if (e.type == kPersonAppeared) {
        const auto a = e.payload.get<PersonAppeared>();
        const Vec3 pos{a.position.x, a.position.y, a.position.z};
        Appeared ap;
        ap.at_us = e.occurred_at;
        // Against the truth of the frame it was measured in (confirmation comes frames later).
        double best = 1e9;
        const auto at = recent_points.find(a.frame);
        for (const auto& [id, point] :
             at != recent_points.end() ? at->second : std::map<std::string, Vec3>{}) {
          const double d = norm(point - pos);
          if (d < best) best = d, ap.truth_id = id;
        }
        ap.err_cm = best * 100;
        our_to_truth[a.person_id] = ap.truth_id;
        sc.appeared.push_back(ap);
      } else if (e.type == kPersonLeft) {
        lefts.push_back({e.payload["person_id"], e.occurred_at});
      }
    }
  }
  sc.face_ms = sc.frames ? face_ms_total / static_cast<double>(sc.frames) : 0;

  // Appearance: one per truth arrival, scored on the first, near the first face-in-view frame.
  std::map<std::string, int> appeared_per_truth;
  for (Appeared& ap : sc.appeared) {
    const TruthPerson& tp = truth_people[ap.truth_id];
    const int n = ++appeared_per_truth[ap.truth_id];
    if (n > tp.arrivals) ++sc.extra;
    if (n != 1) continue;
    ap.first = true;
    ap.dt_s = (ap.at_us - tp.first_face_us) / 1e6;
    ap.ok = tp.first_face_us >= 0 && std::abs(ap.dt_s) <= kAppearDtS && ap.err_cm <= kAppearCm;
  }
  for (const auto& [id, tp] : truth_people) sc.truth_arrivals += tp.arrivals;
  // Leaving: each person.left against the last frame its truth person was visible.
  for (const Left& l : lefts) {
    auto m = our_to_truth.find(l.person_id);
    if (m == our_to_truth.end()) continue;
    const TruthPerson& tp = truth_people[m->second];
    ++sc.left_total;
    const double dt = (l.at_us - tp.last_visible_us) / 1e6;
    sc.left_dt_s.push_back(dt);
    if (std::abs(dt) <= kLeftDtS) ++sc.left_ok;
  }
  return sc;
}

}  // namespace

Result<std::unique_ptr<FrameSource>> open_eval_scenario(const std::string& spec,
                                                        const EvalArgs& args) {
  SourceOptions so;
  so.realtime = false;
  so.fast_speech = true;
  so.seed = args.seed;
  return open_sim_source(spec, so);
}

Result<std::vector<std::string>> eval_scenarios(const EvalArgs& args,
                                                std::vector<std::string> defaults) {
  if (!args.data) return defaults;
  std::vector<std::string> specs;
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(*args.data, ec))
    if (entry.path().extension() == ".json") specs.push_back(entry.path().string());
  if (ec) return Status::NotFound("cannot read scenario folder " + *args.data);
  std::sort(specs.begin(), specs.end());
  if (specs.empty()) return Status::NotFound("no scenario files (*.json) in " + *args.data);
  return specs;
}

Result<EvalOutcome> eval_presence(const EvalArgs& args) {
  if (args.train) return Status::InvalidArgument("eval presence fits nothing: --train is not used");
  // The default set: the bundled scenes that need no shared data (play_motion clips are read
  // from the data root; demo_sad is the end-to-end test's).
  std::vector<std::string> bundled;
  for (const std::string& n : sim::bundled_scenario_names()) {
    auto sc = sim::load_scenario(n);
    if (sc.ok() && std::none_of(sc->script.begin(), sc->script.end(), [](const sim::Action& a) {
          return a.kind == sim::ActionKind::kPlayMotion;
        }))
      bundled.push_back(n);
  }
  auto listed = eval_scenarios(args, std::move(bundled));
  if (!listed.ok()) return listed.status();
  const std::vector<std::string> specs = std::move(*listed);
  EvalOutcome out;
  std::ostringstream rep;
  rep << "scenario               frames  tracked_20px   redetected  appeared(dt s, err cm)   "
         "left(dt s)  extra  face ms\n";
  std::int64_t face_frames = 0, tracked = 0;
  int episodes = 0, redetected = 0, appeared_n = 0, appeared_ok = 0, left_n = 0, left_ok = 0;
  int extra = 0, arrivals = 0;
  std::vector<double> dts, errs, left_dts, redetect_s;
  json per = json::array();
  for (const std::string& spec : specs) {
    auto r = run_scenario(spec, args);
    if (!r.ok()) return r.status();
    const ScenarioScore& sc = *r;
    std::string appeared_text;
    int sc_ok = 0, sc_n = 0;
    for (const Appeared& ap : sc.appeared) {
      if (!ap.first) continue;
      ++sc_n;
      sc_ok += ap.ok;
      dts.push_back(ap.dt_s);
      errs.push_back(ap.err_cm);
      appeared_text += (appeared_text.empty() ? "" : " ") + fmt(ap.dt_s, 2) + "/" +
                       fmt(ap.err_cm, 1) + (ap.ok ? "" : "!");
    }
    std::string left_text;
    for (double d : sc.left_dt_s) left_text += (left_text.empty() ? "" : " ") + fmt(d, 2);
    char line[512];
    std::snprintf(
        line, sizeof line, "%-22s %6lld  %5lld/%-6lld  %4d/%-4d   %-24s %-11s %5d  %6.2f\n",
        std::filesystem::path(spec).stem().string().c_str(), static_cast<long long>(sc.frames),
        static_cast<long long>(sc.tracked), static_cast<long long>(sc.face_frames), sc.redetected,
        sc.episodes, appeared_text.empty() ? "-" : appeared_text.c_str(),
        left_text.empty() ? "-" : left_text.c_str(), sc.extra, sc.face_ms);
    rep << line;
    face_frames += sc.face_frames;
    tracked += sc.tracked;
    episodes += sc.episodes;
    redetected += sc.redetected;
    appeared_n += sc_n;
    appeared_ok += sc_ok;
    left_n += sc.left_total;
    left_ok += sc.left_ok;
    extra += sc.extra;
    arrivals += sc.truth_arrivals;
    left_dts.insert(left_dts.end(), sc.left_dt_s.begin(), sc.left_dt_s.end());
    redetect_s.insert(redetect_s.end(), sc.redetect_s.begin(), sc.redetect_s.end());
    per.push_back({{"scenario", spec},
                   {"frames", sc.frames},
                   {"face_frames", sc.face_frames},
                   {"tracked", sc.tracked},
                   {"episodes", sc.episodes},
                   {"redetected", sc.redetected},
                   {"appeared_ok", sc_ok},
                   {"appeared", sc_n},
                   {"left_ok", sc.left_ok},
                   {"left", sc.left_total},
                   {"extra_people", sc.extra},
                   {"face_ms", sc.face_ms}});
  }
  rep << "(appeared: dt = person.appeared time - first frame with the face in view, err = its "
         "position vs the truth face point; '!' misses 0.2 s / 5 cm; left dt = person.left time "
         "- last frame with the head in the picture; seed "
      << args.seed << ")\n";
  auto ratio = [](std::int64_t n, std::int64_t m) {
    return std::to_string(n) + "/" + std::to_string(m);
  };
  const double rate = face_frames ? static_cast<double>(tracked) / face_frames : 0;
  out.metrics = {{"tracked_20px", fmt(rate)},
                 {"redetected", ratio(redetected, episodes)},
                 {"appeared_ok", ratio(appeared_ok, appeared_n)},
                 {"appeared_dt_s", fmt(median(dts), 3)},
                 {"appeared_err_cm", fmt(median(errs), 1)},
                 {"left_ok", ratio(left_ok, left_n)},
                 {"left_dt_s", fmt(median(left_dts), 3)},
                 {"missed_people", std::to_string(std::max(0, arrivals - appeared_n))},
                 {"extra_people", std::to_string(extra)}};
  out.details = {{"scenarios", per}, {"redetect_latency_s", fmt(median(redetect_s), 3)}};
  out.report = rep.str();
  return out;
}

}  // namespace hri
