#include "perception/hands/hands_eval.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>

#include "perception/hands/hand_tracker.h"
#include "perception/presence_eval.h"
#include "perception/sim/scenario.h"
#include "perception/source_kinds.h"
#include "perception/vision/face_tracker.h"

namespace hri {
namespace {

using nlohmann::json;

constexpr double kLossCm = 10;       // a tracked hand further than this is lost
constexpr double kSwapMarginCm = 5;  // nearer the other hand by this much: swapped
constexpr double kVisibleDepthM = 0.06;
constexpr int kWarmupFrames = 15;
// Actions that hold the hand in front of the chest (the forearm pointing at the camera).
const std::set<std::string> kChestActions = {"draw_triangle", "beckon",   "come_here",
                                             "pick_up",       "put_down", "hold_posture"};

Vec3 vec(const json& j) { return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()}; }

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(q * (v.size() - 1) + 0.5));
  return v[k];
}

std::string fmt(double v, int digits = 2) {
  if (std::isnan(v)) return "-";
  char b[32];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

// Is the truth palm centre (room metres) seen: in the picture, with a depth reading near its own
// depth (not hidden behind the body or the other hand)?
bool hand_visible(const Frame& f, Vec3 room) {
  const Vec3 c = f.camera.to_camera(room);
  if (c.z < 0.3) return false;
  const auto px = f.camera.project(c);
  const int u = static_cast<int>(std::lround(px[0])), v = static_cast<int>(std::lround(px[1]));
  if (u < 0 || v < 0 || u >= f.width() || v >= f.height() || f.depth_mm.empty()) return false;
  for (int y = std::max(0, v - 2); y <= std::min(f.height() - 1, v + 2); ++y)
    for (int x = std::max(0, u - 2); x <= std::min(f.width() - 1, u + 2); ++x) {
      const std::uint16_t d = f.depth_at(x, y);
      if (d && std::abs(d / 1000.0 - c.z) < kVisibleDepthM) return true;
    }
  return false;
}

struct HandScore {
  std::vector<double> err_cm;
  std::int64_t visible = 0, tracked = 0, swapped = 0;
  int losses = 0, unrecovered = 0;
  std::vector<double> recovery;
  // Error by the truth's action driving the hand ("rest" when none), and over the frames where
  // the hand is held in front of the chest (chest_actions, outside their raise/lower phases).
  std::map<std::string, std::vector<double>> by_action;
  std::vector<double> chest_cm;
  bool ok = false;      // currently within kLossCm
  bool was_ok = false;  // has been within kLossCm at some point
  int lost_for = -1;    // frames since the current loss began, -1 when none
};

struct ScenarioScore {
  std::string name;
  std::int64_t frames = 0;
  HandScore hand[2];
  double ms = 0;
  HandTracker::Stats stats;
};

// Where the tracker's face box and head come from.
enum class FaceInput { kTruth, kFaceTracker };

Result<ScenarioScore> run_scenario(const std::string& spec, const EvalArgs& args, FaceInput face) {
  auto source = open_eval_scenario(spec, args);
  if (!source.ok()) return source.status();
  HandTrackerOptions topt;
  auto tracker = HandTracker::create(topt, args.seed);
  if (!tracker.ok()) return tracker.status();
  std::unique_ptr<FaceTracker> faces;
  if (face == FaceInput::kFaceTracker) {
    auto ft = FaceTracker::create();
    if (!ft.ok()) return ft.status().with_context("eval hands: face tracker");
    faces = std::move(ft).value();
  }
  ScenarioScore sc;
  sc.name = std::filesystem::path(spec).stem().string();
  double ms_total = 0;
  for (;;) {
    auto r = (*source)->next(std::chrono::milliseconds(1000));
    if (!r.ok()) {
      if (r.status().code() == Status::Code::kNotFound) break;
      return r.status().with_context(spec);
    }
    const Frame& f = **r;
    const json truth = json::parse(f.truth_json);
    const json* person = nullptr;
    for (const json& p : truth["people"])
      if (p.value("present", false) && p.contains("hands")) {
        person = &p;
        break;
      }
    HandTrackerInput in;
    if (faces) {  // the pipeline's way: the most confident face, its depth gives the head
      auto obs = faces->process(f);
      if (!obs.ok()) return obs.status().with_context(spec);
      const FaceObservation* best = nullptr;
      for (const FaceObservation& o : *obs)
        if (!best || o.confidence > best->confidence) best = &o;
      if (best) {
        in.face = PixelBox{best->box.x, best->box.y, best->box.w, best->box.h};
        if (best->depth_m > 0) in.head_camera_m = best->camera_position;
      }
    } else if (person) {
      const json& fb = (*person)["face_box"];
      if (!fb.is_null())
        in.face = PixelBox{fb[0].get<double>(), fb[1].get<double>(), fb[2].get<double>(),
                           fb[3].get<double>()};
      in.head_camera_m = f.camera.to_camera(vec((*person)["head"]["position"]));
    }
    const auto t0 = std::chrono::steady_clock::now();
    auto hands = (*tracker)->update(f, in);
    ms_total +=
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (!hands.ok()) return hands.status().with_context(spec);
    ++sc.frames;
    if (!person || f.index < kWarmupFrames) continue;
    const Vec3 truth_pos[2] = {vec((*person)["hands"]["left"]["position"]),
                               vec((*person)["hands"]["right"]["position"])};
    for (int s = 0; s < 2; ++s) {
      HandScore& h = sc.hand[s];
      if (!hand_visible(f, truth_pos[s])) continue;
      const json& ha = (*person)["hands"][s == 0 ? "left" : "right"]["action"];
      const std::string action = ha.is_string() ? ha.get<std::string>() : "rest";
      std::string phase;
      for (const json& a : (*person)["actions"])
        if (a.value("type", "") == action) phase = a.value("phase", "");
      const bool chest = kChestActions.count(action) && phase != "raise" && phase != "lower";
      ++h.visible;
      const HandState& e = (*hands)[s];
      double err = INFINITY;
      if (e.tracked) {
        ++h.tracked;
        err = norm(e.room_m - truth_pos[s]) * 100;
        h.err_cm.push_back(err);
        h.by_action[action].push_back(err);
        if (chest) h.chest_cm.push_back(err);
        const double other = norm(e.room_m - truth_pos[1 - s]) * 100;
        if (other + kSwapMarginCm < err) ++h.swapped;
      }
      const bool ok = err <= kLossCm;
      if (h.lost_for >= 0) ++h.lost_for;
      if (ok) {
        if (h.lost_for >= 0) h.recovery.push_back(h.lost_for);
        h.lost_for = -1;
        h.was_ok = true;
      } else if (h.ok) {  // a loss starts where a hand within 10 cm stops being so
        ++h.losses;
        h.lost_for = 0;
      }
      h.ok = ok;
    }
  }
  for (HandScore& h : sc.hand)
    if (h.lost_for >= 0) ++h.unrecovered;
  sc.ms = sc.frames ? ms_total / sc.frames : 0;
  sc.stats = (*tracker)->stats();
  return sc;
}

}  // namespace

Result<EvalOutcome> eval_hands(const EvalArgs& args) {
  if (args.train)
    return Status::InvalidArgument(
        "eval hands fits nothing: --train is not used (the tracker's parameters were chosen on "
        "seed 1 of the bundled scenarios; report on other seeds)");
  std::vector<std::string> bundled;
  for (const std::string& n : sim::bundled_scenario_names())
    if (n.rfind("hands_", 0) == 0 || n == "gestures") bundled.push_back(n);
  auto listed = eval_scenarios(args, std::move(bundled));
  if (!listed.ok()) return listed.status();
  const std::vector<std::string> specs = std::move(*listed);
  EvalOutcome out;
  std::ostringstream rep;
  json per = json::array();
  // Pass 1: face box and head from the truth (the tracker's own figures); pass 2: from the face
  // tracker, as the pipeline runs it (metrics prefixed ft_).
  for (const FaceInput face : {FaceInput::kTruth, FaceInput::kFaceTracker}) {
    const bool truth = face == FaceInput::kTruth;
    const std::string prefix = truth ? "" : "ft_";
    rep << (truth ? "face box and head position from the TRUTH:\n"
                  : "\nface box and head position from the FACE TRACKER (as in the pipeline):\n");
    rep << "scenario              hand   visible  tracked  err_cm  p90_cm  losses  recov  unrec  "
           "swapped   ms/frame  scatters(colour/neff/still)  label_swaps\n";
    std::vector<double> all_err, chest;
    std::map<std::string, std::vector<double>> by_action;
    std::int64_t visible = 0, tracked = 0, swapped = 0;
    int losses = 0, unrecovered = 0;
    std::vector<double> recovery;
    std::vector<double> ms;
    for (const std::string& spec : specs) {
      auto r = run_scenario(spec, args, face);
      if (!r.ok()) return r.status();
      const ScenarioScore& sc = *r;
      ms.push_back(sc.ms);
      for (int s = 0; s < 2; ++s) {
        const HandScore& h = sc.hand[s];
        double rec = 0;
        for (double x : h.recovery) rec += x;
        rec = h.recovery.empty() ? NAN : rec / h.recovery.size();
        char line[512];
        std::snprintf(
            line, sizeof line,
            "%-21s %-5s  %7lld  %7s  %6s  %6s  %6d  %5s  %5d  %7lld   %8.2f  %d/%d/%d  %d\n",
            sc.name.c_str(), s == 0 ? "left" : "right", static_cast<long long>(h.visible),
            fmt(h.visible ? static_cast<double>(h.tracked) / h.visible : NAN, 3).c_str(),
            fmt(percentile(h.err_cm, 0.5), 1).c_str(), fmt(percentile(h.err_cm, 0.9), 1).c_str(),
            h.losses, fmt(rec, 1).c_str(), h.unrecovered, static_cast<long long>(h.swapped), sc.ms,
            sc.stats.resamples_low_colour, sc.stats.resamples_low_neff, sc.stats.resamples_still,
            sc.stats.label_swaps);
        rep << line;
        all_err.insert(all_err.end(), h.err_cm.begin(), h.err_cm.end());
        chest.insert(chest.end(), h.chest_cm.begin(), h.chest_cm.end());
        for (const auto& [a, v] : h.by_action)
          by_action[a].insert(by_action[a].end(), v.begin(), v.end());
        visible += h.visible;
        tracked += h.tracked;
        swapped += h.swapped;
        losses += h.losses;
        unrecovered += h.unrecovered;
        recovery.insert(recovery.end(), h.recovery.begin(), h.recovery.end());
        per.push_back({{"face_input", truth ? "truth" : "face_tracker"},
                       {"scenario", spec},
                       {"hand", s == 0 ? "left" : "right"},
                       {"visible_frames", h.visible},
                       {"tracked_frames", h.tracked},
                       {"error_cm_median", percentile(h.err_cm, 0.5)},
                       {"error_cm_p90", percentile(h.err_cm, 0.9)},
                       {"losses", h.losses},
                       {"unrecovered", h.unrecovered},
                       {"recovery_frames_mean", rec},
                       {"swapped_frames", h.swapped},
                       {"ms_per_frame", sc.ms}});
      }
    }
    rep << "error by the truth's action (tracked frames, all scenarios): ";
    for (const auto& [a, v] : by_action)
      rep << a << " " << fmt(percentile(v, 0.5), 1) << "/" << fmt(percentile(v, 0.9), 1) << " cm ("
          << v.size() << ")  ";
    rep << "\nhand in front of the chest (triangle, beckon, pick up, put down, held postures; "
           "not raising or lowering): median "
        << fmt(percentile(chest, 0.5), 1) << " cm, p90 " << fmt(percentile(chest, 0.9), 1)
        << " cm over " << chest.size() << " tracked frames\n";
    double rec = 0;
    for (double x : recovery) rec += x;
    rec = recovery.empty() ? NAN : rec / recovery.size();
    const std::vector<std::pair<std::string, std::string>> m = {
        {"chest_cm", fmt(percentile(chest, 0.5), 1)},
        {"error_cm", fmt(percentile(all_err, 0.5), 1)},
        {"p90_cm", fmt(percentile(all_err, 0.9), 1)},
        {"tracked", fmt(visible ? static_cast<double>(tracked) / visible : NAN, 3)},
        {"losses", std::to_string(losses)},
        {"recovery_frames", fmt(rec, 1)},
        {"unrecovered", std::to_string(unrecovered)},
        {"swapped", std::to_string(swapped) + "/" + std::to_string(visible)},
        {"ms_per_frame", fmt(percentile(ms, 0.5), 2)}};
    for (const auto& [k, v] : m)
      if (truth || k != "ms_per_frame") out.metrics.push_back({prefix + k, v});
  }
  rep << "(a hand is scored where it is visible; loss = untracked or > 10 cm; seed " << args.seed
      << "; the tracker's parameters were chosen on seed 1)\n";
  out.details = {{"per_hand", per}, {"seed", args.seed}};
  out.report = rep.str();
  return out;
}

}  // namespace hri
