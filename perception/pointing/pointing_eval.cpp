#include "perception/pointing/pointing_eval.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <random>
#include <sstream>

#include "perception/hands/hands_stage.h"
#include "perception/pointing/pointing_stage.h"
#include "perception/presence.h"
#include "perception/presence_eval.h"
#include "perception/sim/sim_source.h"
#include "perception/vision/face_tracker.h"

namespace hri {
namespace {

using json = nlohmann::json;

struct ProtoObject {
  const char* id;
  const char* type;
  const char* colour;
  double x, y, z;
};

// The 14 objects (see the header): floor, desk, small table, counter, shelf, near the ceiling.
constexpr ProtoObject kObjects[] = {
    {"apple_floor", "apple", "red", 1.4, 0.6, 0.0},
    {"ball_floor", "ball", "blue", 1.0, -0.9, 0.0},
    {"box_floor", "box", "brown", -0.2, 1.4, 0.0},
    {"cup_desk", "cup", "green", 1.2, 1.4, 0.72},
    {"book_desk", "book", "yellow", 2.0, 1.25, 0.72},
    {"cup_table", "cup", "white", 1.7, -1.6, 0.45},
    {"banana_table", "banana", "yellow", 2.1, -1.2, 0.45},
    {"grapes_counter", "grapes", "purple", -0.1, -1.8, 0.9},
    {"box_shelf", "box", "orange", 2.6, 2.3, 2.0},
    {"ball_ceiling_far", "ball", "white", -0.2, 2.0, 2.3},
    {"ball_ceiling", "ball", "pink", 1.2, -1.6, 2.3},
    {"clock_wall", "clock", "black", 2.2, -1.0, 1.75},
    {"plate_floor", "plate", "white", 1.6, -0.7, 0.0},
    {"cup_stand", "cup", "red", 1.6, -0.5, 1.0},
};

const char* level_height(double z) { return z < 0.7 ? "low" : (z <= 1.5 ? "medium" : "high"); }
const char* level_distance(double d) { return d < 1.5 ? "near" : (d <= 3.0 ? "middle" : "far"); }

// Table 5-4 (Kinect): the eye/face-hand share of the gestures at each target level, [distance
// near, middle, far][height low, medium, high] (fusion/selection.cpp holds the same table as
// its generic preferences).
constexpr double kTable54EyeHand[3][3] = {
    {0.6019, 0.5657, 0.7759},
    {0.6113, 0.5753, 0.7683},
    {0.8398, 0.8187, 0.9231},
};
int height_index(const std::string& h) { return h == "low" ? 0 : h == "medium" ? 1 : 2; }
int distance_index(const std::string& d) { return d == "near" ? 0 : d == "middle" ? 1 : 2; }

struct Style {
  const char* name;
  bool always_eye_hand;
  double lean;  // otherwise: the shift of the eye_hand probability (header)
  const char* forearm_arm;
  const char* eye_arm;
};
constexpr double kLean = 0.2;
constexpr Style kPeople[] = {
    {"ann", true, 0, "outstretched", "outstretched"},
    {"ben", false, -kLean, "outstretched", "outstretched"},
    {"chloe", false, -kLean, "bent", "bent"},
    {"dev", false, kLean, "outstretched", "outstretched"},
    {"emma", true, 0, "bent", "bent"},
    {"femi", false, kLean, "bent", "outstretched"},
};

Vec3 v3(const json& a) { return {a[0].get<double>(), a[1].get<double>(), a[2].get<double>()}; }
Vec3 vec(const Point3& p) { return {p.x, p.y, p.z}; }

std::string fmt(double v, int digits) {
  char b[32];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

Vec3 object_centre(const ObjectRegistered& o) {
  return {o.position.x, o.position.y, o.position.z + o.size.z / 2};
}

// 5.5's selection rule: the object whose line from `from` makes the smallest angle with `dir`.
std::string nearest_object(const std::vector<ObjectRegistered>& objects, Vec3 from, Vec3 dir) {
  std::string best;
  double best_a = 1e9;
  for (const auto& o : objects) {
    const double a = angle_deg(dir, object_centre(o) - from);
    if (a < best_a) {
      best_a = a;
      best = o.object_id;
    }
  }
  return best;
}

struct Gesture {
  std::string entry, person, target, hand, method, arm;  // target "" = not an object
  Vec3 target_point;
  std::int64_t start_us = 0, end_us = 0;  // the hold phase
  Vec3 palm_sum;
  int palm_n = 0;
  Vec3 person_floor;
};

struct ScenarioRun {
  std::string name;
  std::int64_t frames = 0;
  std::vector<Gesture> gestures;  // in order
  std::vector<PointingVector> vectors;
  std::vector<ObjectRegistered> objects;
  double eye_dz_sum = 0;  // truth eyes − (tracked face centre) vertical, m
  std::int64_t eye_n = 0;
  double pointing_ms = 0;
};

Result<std::unique_ptr<FrameSource>> open_protocol(const json& scenario, const EvalArgs& args) {
  auto sc = sim::parse_scenario(scenario.dump(), scenario.value("name", "protocol"));
  if (!sc.ok()) return sc.status();
  SourceOptions so;
  so.realtime = false;
  so.fast_speech = true;
  so.seed = args.seed;
  return std::unique_ptr<FrameSource>(std::make_unique<sim::SimSource>(
      std::move(*sc), so, "sim:" + scenario.value("name", std::string("protocol"))));
}

Result<ScenarioRun> run(std::unique_ptr<FrameSource> src, const std::string& name,
                        const EvalArgs& args) {
  auto faces = FaceTracker::create();
  if (!faces.ok()) return faces.status();
  PresenceOptions po;
  po.id_seed = args.seed;
  PresenceTracker presence(po);
  HandsOptions ho;
  ho.seed = args.seed;
  auto hands = HandsStage::create(ho);
  if (!hands.ok()) return hands.status();
  auto pointing = PointingStage::create();
  if (!pointing.ok()) return pointing.status();
  ScenarioRun r;
  r.name = name;
  std::map<std::string, std::size_t> by_entry;
  std::int64_t last_us = 0;
  double ms = 0;
  auto take = [&](std::vector<Event> events) {
    for (const Event& e : events)
      if (e.type == kPointingVector) r.vectors.push_back(e.payload.get<PointingVector>());
  };
  for (;;) {
    auto f = src->next(std::chrono::milliseconds(2000));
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
    (void)(*hands)->process(*f, people);
    const auto t0 = std::chrono::steady_clock::now();
    take((*pointing)->process(frame, people, (*hands)->latest_hands()));
    ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    ++r.frames;
    const json truth = json::parse(frame.truth_json);
    if (truth.contains("scene") && r.objects.empty()) {
      for (const auto& o : truth["scene"]["objects"]) {
        ObjectRegistered ob;
        ob.object_id = o.value("id", "");
        ob.type = o.value("type", "");
        ob.colour = o.value("colour", "");
        const Vec3 p = v3(o["position"]), s = v3(o["size"]);
        ob.position = {p.x, p.y, p.z};
        ob.size = {s.x, s.y, s.z};
        r.objects.push_back(ob);
      }
    }
    for (const auto& p : truth["people"]) {
      if (!p.value("present", false) || !p.contains("pointing")) continue;
      // The eye offset the face-centre fallback needs (PointingOptions::eye_up_m).
      if (p.contains("joints") && !people.empty()) {
        const Vec3 eyes = v3(p["joints"]["eyes"]);
        for (const auto& [id, st] : people)
          if (st.face_visible && norm(st.position - eyes) < 0.3) {
            r.eye_dz_sum += eyes.z - st.position.z;
            ++r.eye_n;
          }
      }
      const json& pt = p["pointing"];
      if (pt.is_null() || pt.value("phase", "") != "hold") continue;
      const std::string entry = pt.value("entry", "");
      auto it = by_entry.find(entry);
      if (it == by_entry.end()) {
        Gesture g;
        g.entry = entry;
        g.person = p.value("id", "");
        g.target = pt["target"].is_string() ? pt["target"].get<std::string>() : "";
        g.hand = pt.value("hand", "right");
        g.method = pt.value("method", "");
        g.arm = pt.value("arm", "");
        g.target_point = v3(pt["target_point"]);
        g.start_us = frame.time_us;
        g.person_floor = {p["position"][0].get<double>(), p["position"][1].get<double>(), 0};
        it = by_entry.emplace(entry, r.gestures.size()).first;
        r.gestures.push_back(g);
      }
      Gesture& g = r.gestures[it->second];
      g.end_us = frame.time_us;
      g.palm_sum = g.palm_sum + v3(p["hands"][g.hand]["position"]);
      ++g.palm_n;
    }
  }
  take((*pointing)->flush(last_us));
  r.pointing_ms = r.frames ? ms / r.frames : 0;
  // Objects only count as targets when the scene has them.
  for (Gesture& g : r.gestures) {
    bool known = false;
    for (const auto& o : r.objects) known = known || o.object_id == g.target;
    if (!known) g.target.clear();
  }
  return r;
}

struct MethodScore {
  int cs = 0, fs = 0, md = 0, n = 0, errs = 0;
  double err_sum = 0, err_truth_sum = 0;
  int own_n = 0;  // detected gestures performed with this method
  double own_err_sum = 0;
};

// Scores the runs' vectors against their gestures (the header's rules).
EvalOutcome score_runs(const std::vector<ScenarioRun>& runs, const EvalArgs& args,
                       const PointingSelector& selector, const std::string& selector_name) {
  std::map<std::string, MethodScore> score;                            // eye_hand, forearm
  std::map<std::string, std::map<std::string, MethodScore>> by_level;  // "h/d" → method →
  int selected = 0, select_n = 0, spurious = 0, gestures_n = 0, hand_swaps = 0;
  double eye_dz = 0, var_sum = 0, ms_sum = 0;
  std::int64_t eye_n = 0, frames = 0;
  int var_n = 0;
  std::ostringstream per;
  json per_json = json::array();
  for (const ScenarioRun& r : runs) {
    eye_dz += r.eye_dz_sum;
    eye_n += r.eye_n;
    frames += r.frames;
    ms_sum += r.pointing_ms * r.frames;
    std::vector<bool> used(r.vectors.size(), false);
    std::map<std::string, std::vector<std::pair<std::vector<PointingVector>, std::string>>> hist;
    int sc_cs[2] = {0, 0}, sc_sel = 0, sc_n = 0;
    for (const Gesture& g : r.gestures) {
      ++gestures_n;
      const Vec3 palm = g.palm_n ? (1.0 / g.palm_n) * g.palm_sum : Vec3{};
      const std::int64_t lo = g.start_us - 300000, hi = g.end_us + 600000;
      std::vector<PointingVector> gesture;
      json gj = {{"entry", g.entry},   {"target", g.target},
                 {"method", g.method}, {"arm", g.arm},
                 {"hand", g.hand},     {"hold_s", (g.end_us - g.start_us) * 1e-6}};
      const char* methods[] = {"eye_hand", "forearm"};
      for (int mi = 0; mi < 2; ++mi) {
        const std::string m = methods[mi];
        // The gesture's hand first; the other hand's vector only when that has none: the hand
        // tracker's two filters can trade hands (the left filter on the right hand), which
        // changes the vector's hand label but not its direction.
        int best = -1;
        bool swapped = false;
        for (int pass = 0; pass < 2 && best < 0; ++pass) {
          for (std::size_t i = 0; i < r.vectors.size(); ++i) {
            const PointingVector& v = r.vectors[i];
            const std::int64_t start = v.output_at - static_cast<std::int64_t>(v.duration_s * 1e6);
            if (v.method != m || v.output_at < lo || start > hi || (v.hand == g.hand) != !pass)
              continue;
            used[i] = true;
            if (best < 0 || v.duration_s > r.vectors[best].duration_s) best = static_cast<int>(i);
          }
          swapped = pass == 1 && best >= 0;
        }
        hand_swaps += swapped;
        MethodScore& s = score[m];
        const std::string level = g.target.empty()
                                      ? "-"
                                      : std::string(level_height(g.target_point.z)) + "/" +
                                            level_distance(norm(g.target_point - g.person_floor -
                                                                Vec3{0, 0, g.target_point.z}));
        MethodScore& ls = by_level[level][m];
        ++s.n;
        ++ls.n;
        if (best < 0) {
          ++s.md;
          ++ls.md;
          gj[m] = nullptr;
          continue;
        }
        const PointingVector& v = r.vectors[best];
        gesture.push_back(v);
        const Vec3 dir = vec(v.direction), origin = vec(v.origin);
        const double err = angle_deg(dir, g.target_point - origin);
        const double err_truth = angle_deg(dir, g.target_point - palm);
        s.err_sum += err;
        s.err_truth_sum += err_truth;
        if (g.method == m) {
          ++s.own_n;
          s.own_err_sum += err;
        }
        ++s.errs;
        ls.err_sum += err;
        ++ls.errs;
        var_sum += v.variance;
        ++var_n;
        std::string pick;
        if (!g.target.empty()) {
          pick = nearest_object(r.objects, origin, dir);
          const bool ok = pick == g.target;
          (ok ? s.cs : s.fs)++;
          (ok ? ls.cs : ls.fs)++;
          sc_cs[mi] += ok;
        }
        gj[m] = {{"err_deg", err},       {"err_truth_hand_deg", err_truth},
                 {"picked", pick},       {"duration_s", v.duration_s},
                 {"quality", v.quality}, {"variance", v.variance}};
      }
      if (!g.target.empty()) {
        ++select_n;
        ++sc_n;
        std::optional<std::string> pick;
        PointingEvalScene scene;
        scene.objects = r.objects;
        scene.person = {g.person_floor.x, g.person_floor.y, 0};
        scene.user = g.person;
        scene.confirmed = hist[g.person];
        if (selector) {
          pick = selector(gesture, scene);
        } else if (!gesture.empty()) {
          const PointingVector* b = &gesture[0];
          for (const auto& v : gesture)
            if (v.quality > b->quality) b = &v;
          pick = nearest_object(r.objects, vec(b->origin), vec(b->direction));
        }
        const bool ok = pick && *pick == g.target;
        selected += ok;
        sc_sel += ok;
        gj["selected"] = pick ? *pick : "";
        hist[g.person].push_back({gesture, g.target});
      }
      per_json.push_back(gj);
    }
    for (bool u : used) spurious += !u;
    per << "  " << r.name << ": " << r.gestures.size() << " gestures, " << r.frames
        << " frames; CS eye_hand " << sc_cs[0] << ", forearm " << sc_cs[1] << ", selected "
        << sc_sel << "/" << sc_n << "\n";
  }

  auto mean = [](double s, int n) { return n ? s / n : 0.0; };
  std::ostringstream rep;
  rep << "pointing protocol (5.5): " << runs.size() << " scenarios, " << gestures_n << " gestures, "
      << frames << " frames, seed " << args.seed
      << (args.data ? ", --data " + *args.data : std::string(", generated")) << "\n";
  rep << per.str() << "\n";
  rep << "Simulated Kinect     CS   FS   MD  Overall  Angular error  (from truth hand)\n";
  const std::pair<const char*, const char*> rows[] = {{"eye_hand", "Eye/Face-Hand Line"},
                                                      {"forearm", "Forearm Direction "}};
  for (const auto& [m, label] : rows) {
    const MethodScore& s = score[m];
    char line[160];
    std::snprintf(line, sizeof line, "%s  %3d  %3d  %3d  %7d  %11.1f°  (%.1f°)\n", label, s.cs,
                  s.fs, s.md, s.n, mean(s.err_sum, s.errs), mean(s.err_truth_sum, s.errs));
    rep << line;
  }
  rep << "Thesis, Kinect (Table 5-2): eye/face-hand 76/8/6 of 90, 12°; forearm 62/18/10, 20°\n";
  rep << "error over the gestures performed with the method: eye_hand "
      << fmt(mean(score["eye_hand"].own_err_sum, score["eye_hand"].own_n), 1) << "° over "
      << score["eye_hand"].own_n << ", forearm "
      << fmt(mean(score["forearm"].own_err_sum, score["forearm"].own_n), 1) << "° over "
      << score["forearm"].own_n << "\n\n";
  rep << "by target level (height/distance): CS-FS-MD err, eye_hand | forearm\n";
  for (const auto& [level, ms] : by_level) {
    rep << "  " << level << ":";
    for (const char* m : {"eye_hand", "forearm"}) {
      auto it = ms.find(m);
      if (it == ms.end()) continue;
      const MethodScore& s = it->second;
      rep << "  " << s.cs << "-" << s.fs << "-" << s.md << " " << fmt(mean(s.err_sum, s.errs), 1)
          << "°";
    }
    rep << "\n";
  }
  rep << "\nselection with preferences (5.6): ";
  if (selector)
    rep << selected << "/" << select_n << " ("
        << (selector_name.empty() ? "selector" : selector_name) << ")\n";
  else
    rep << selected << "/" << select_n
        << " -- NOTE: no 5.6 selector was handed in (fusion's selection is absent); this is the "
           "nearest-angle rule on the gesture's higher-quality vector\n";
  rep << "spurious vectors (overlapping no gesture): " << spurious
      << "; gesture vectors from the other hand's filter (the tracker traded hands): " << hand_swaps
      << "\n";
  rep << "mean within-group variance: " << fmt(mean(var_sum, var_n), 6)
      << " rad²; eye offset (truth eyes − tracked face centre, vertical): "
      << fmt(eye_n ? eye_dz / eye_n : 0, 3) << " m over " << eye_n << " frames\n";
  rep << "pointing stage cost: " << fmt(frames ? ms_sum / frames : 0, 3) << " ms per frame\n";

  EvalOutcome out;
  out.report = rep.str();
  const MethodScore& e = score["eye_hand"];
  const MethodScore& f = score["forearm"];
  out.metrics = {
      {"eye_hand_err", fmt(mean(e.err_sum, e.errs), 1)},
      {"forearm_err", fmt(mean(f.err_sum, f.errs), 1)},
      {"selected", std::to_string(selected) + "/" + std::to_string(select_n)},
      {"eye_hand_cs", std::to_string(e.cs) + "/" + std::to_string(e.n)},
      {"forearm_cs", std::to_string(f.cs) + "/" + std::to_string(f.n)},
      {"eye_hand_md", std::to_string(e.md)},
      {"forearm_md", std::to_string(f.md)},
      {"eye_hand_own_err", fmt(mean(e.own_err_sum, e.own_n), 1)},
      {"forearm_own_err", fmt(mean(f.own_err_sum, f.own_n), 1)},
      {"selector", selector ? (selector_name.empty() ? "given" : selector_name) : "nearest_angle"},
      {"seed", std::to_string(args.seed)}};
  out.details = {{"gestures", per_json},
                 {"eye_offset_m", eye_n ? eye_dz / eye_n : 0},
                 {"spurious", spurious},
                 {"hand_swaps", hand_swaps}};
  return out;
}

}  // namespace

std::vector<json> pointing_protocol(std::uint64_t seed) {
  std::mt19937_64 rng(seed * 7919 + 17);
  auto uni = [&](double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); };
  const char* skins[] = {"light", "medium", "dark", "light_medium", "medium_dark", "medium"};
  // No skin-like shirt colours: the hand tracker's colour cue (README "Hand tracking") is measured
  // by `hri eval hands`; here a brown long-sleeved shirt hid both hands for a whole person.
  const char* shirts[] = {"blue", "green", "grey", "navy", "purple", "cyan"};
  json furniture = json::array({
      {{"id", "desk"},
       {"kind", "table"},
       {"position", {1.5, 1.5}},
       {"size", {1.2, 0.6, 0.72}},
       {"colour", "light_wood"}},
      {{"id", "small_table"},
       {"kind", "table"},
       {"position", {1.9, -1.4}},
       {"size", {0.6, 0.6, 0.45}},
       {"colour", "wood"}},
      {{"id", "counter"},
       {"kind", "counter"},
       {"position", {-0.1, -1.9}},
       {"size", {0.8, 0.6, 0.9}},
       {"colour", "white"}},
      {{"id", "shelf"},
       {"kind", "shelf"},
       {"position", {2.6, 2.3}},
       {"size", {0.8, 0.3, 2.0}},
       {"colour", "wood"}},
      {{"id", "stand"},
       {"kind", "box"},
       {"position", {1.6, -0.5}},
       {"size", {0.25, 0.25, 1.0}},
       {"colour", "dark_grey"}},
  });
  json objects = json::array();
  for (const ProtoObject& o : kObjects)
    objects.push_back(
        {{"id", o.id}, {"type", o.type}, {"colour", o.colour}, {"position", {o.x, o.y, o.z}}});
  std::vector<json> out;
  int k = 0;
  // The method draws have their own stream, so the rest of the protocol (order, holds,
  // positions) is what it was for the seed before the methods followed Table 5-4.
  std::mt19937_64 method_rng(seed * 104729 + 31);
  for (const Style& st : kPeople) {
    const double px = uni(2.4, 2.8), py = uni(-0.2, 0.2), height = uni(1.6, 1.9);
    const double typical_hold = uni(1.2, 2.4);
    std::vector<int> order;
    for (int i = 0; i < 14; ++i) order.push_back(i);
    order.push_back(std::uniform_int_distribution<int>(0, 13)(rng));
    std::shuffle(order.begin(), order.end(), rng);
    json script = json::array();
    double t = 1.5;
    for (std::size_t i = 0; i < order.size(); ++i) {
      const ProtoObject& o = kObjects[order[i]];
      const double dist = std::hypot(o.x - px, o.y - py);
      const std::string h = level_height(o.z), d = level_distance(dist);
      // Two always-eye_hand people, so the others' eye_hand probability makes each level's
      // expected share over the six Table 5-4's: (6 T - 2) / 4, shifted by their lean.
      const double table = kTable54EyeHand[distance_index(d)][height_index(h)];
      const double p_eye =
          st.always_eye_hand ? 1.0 : std::clamp((6 * table - 2) / 4 + st.lean, 0.0, 1.0);
      const bool eye = std::uniform_real_distribution<double>(0, 1)(method_rng) < p_eye;
      const std::string method = eye ? "eye_hand" : "forearm";
      const std::string arm = method == "forearm" ? st.forearm_arm : st.eye_arm;
      const double hold = std::clamp(typical_hold * uni(0.6, 1.4), 0.7, 3.0);
      const double gap = uni(0.8, 1.4);
      json a = {{"action", "point_at"},
                {"person", st.name},
                {"target", o.id},
                {"method", method},
                {"arm", arm},
                {"hand", o.y < py - 0.3 ? "left" : "right"},
                {"duration_s", std::round(hold * 100) / 100}};
      if (i == 0)
        a["t"] = t;
      else
        a["delay_s"] = std::round(gap * 100) / 100;
      t += (i == 0 ? 0 : gap) + 1.4 + hold;
      script.push_back(a);
    }
    json person = {{"id", st.name},
                   {"height_m", std::round(height * 100) / 100},
                   {"skin", skins[k % 6]},
                   {"shirt", shirts[k % 6]},
                   {"sleeves", k % 2 ? "long" : "short"},
                   {"start", {{"x", px}, {"y", py}, {"facing_deg", 180}}}};
    out.push_back({{"format", "hri-scenario/1"},
                   {"name", std::string("pointing_protocol_") + st.name},
                   {"duration_s", std::ceil(t + 2.0)},
                   {"start_time_us", 1700000000000000LL + 100000000LL * k},
                   {"room", {{"furniture", furniture}}},
                   {"objects", objects},
                   {"people", json::array({person})},
                   {"script", script}});
    ++k;
  }
  return out;
}

Result<EvalOutcome> eval_pointing(const EvalArgs& args, const PointingSelector& selector,
                                  const std::string& selector_name) {
  if (args.train)
    return Status::InvalidArgument(
        "eval pointing fits nothing from data: --train is not used (see perception/README.md)");
  std::vector<ScenarioRun> runs;
  if (args.data) {
    auto specs = eval_scenarios(args, {});
    if (!specs.ok()) return specs.status();
    for (const std::string& spec : *specs) {
      auto src = open_eval_scenario(spec, args);
      if (!src.ok()) return src.status().with_context(spec);
      auto r = run(std::move(*src), std::filesystem::path(spec).stem().string(), args);
      if (!r.ok()) return r.status().with_context(spec);
      runs.push_back(std::move(*r));
    }
  } else {
    for (const json& sc : pointing_protocol(args.seed)) {
      auto src = open_protocol(sc, args);
      if (!src.ok()) return src.status().with_context(sc.value("name", ""));
      auto r = run(std::move(*src), sc.value("name", ""), args);
      if (!r.ok()) return r.status().with_context(sc.value("name", ""));
      runs.push_back(std::move(*r));
    }
  }
  return score_runs(runs, args, selector, selector_name);
}

}  // namespace hri
