#include "perception/hands/motion_eval.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <set>

#include "perception/hands/skeleton_datasets.h"
#include "perception/sim/scenario.h"
#include "perception/sim/script.h"

namespace hri {

namespace {

namespace fs = std::filesystem;

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

bool overlaps(std::int64_t a0, std::int64_t a1, std::int64_t b0, std::int64_t b1) {
  return a0 <= b1 && b0 <= a1;
}

std::vector<MotionGesture> run_recognizer(HandSide side, const std::vector<TimedPosition>& track,
                                          const std::vector<GestureDefinition>& defs,
                                          const std::string& person, const MotionOptions& o) {
  MotionGestureRecognizer r(side, o);
  std::vector<MotionGesture> out;
  if (!r.set_definitions(defs).ok()) return out;
  r.set_person(person);
  for (const auto& p : track)
    if (auto g = r.push(p.time_us, p.position_m, true)) out.push_back(std::move(*g));
  if (!track.empty())
    while (auto g = r.flush(track.back().time_us)) out.push_back(std::move(*g));
  return out;
}

// ---- skeleton helpers

// The hand's positions relative to the shoulder centre of the same frame (gesture frame): body
// sway, bending and walking are not hand motion.
std::vector<TimedPosition> hand_track(const SkeletonSequence& s, int joint, int body,
                                      std::size_t from = 0, std::size_t to = SIZE_MAX) {
  std::vector<TimedPosition> t;
  for (std::size_t i = from; i < std::min(to, s.joints.size()); ++i)
    t.push_back({s.time_us[i], skeleton_to_gesture_frame(s.joints[i][joint] - s.joints[i][body])});
  return t;
}

double path_length(const std::vector<TimedPosition>& t) {
  double len = 0;
  for (std::size_t i = 3; i < t.size(); i += 3) len += norm(t[i].position_m - t[i - 3].position_m);
  return len;
}

// The hand that moved more; its track, mirrored into right-hand terms when `mirror` and left.
HandSide performing_hand(const std::vector<TimedPosition>& l, const std::vector<TimedPosition>& r) {
  return path_length(l) > path_length(r) ? HandSide::kLeft : HandSide::kRight;
}

std::vector<TimedPosition> mirrored(std::vector<TimedPosition> t) {
  for (auto& p : t) p.position_m.x = -p.position_m.x;
  return t;
}

bool fits(int subject, std::uint64_t seed) { return (subject + seed) % 2 == 0; }

const std::map<int, std::string>& msr_map() {
  static const std::map<int, std::string> m = {
      {1, "wave_hand"}, {2, "wave_hand"}, {11, "wave_hand"}, {20, "pick_up"},
      {7, "draw_x"},    {8, "draw_tick"}, {9, "draw_circle"}};
  return m;
}
const std::map<std::string, std::string>& ut_map() {
  static const std::map<std::string, std::string> m = {{"waveHands", "wave_hand"},
                                                       {"pickUp", "pick_up"}};
  return m;
}

struct Tally {
  std::map<std::string, std::map<std::string, int>> confusion;  // truth -> decided -> count
  std::map<std::string, int> performed, hit;
  int negatives = 0, negatives_fired = 0;
  double accuracy(const std::set<std::string>& over) const {
    double s = 0;
    int n = 0;
    for (const auto& g : over) {
      auto it = performed.find(g);
      if (it == performed.end() || it->second == 0) continue;
      s += static_cast<double>(hit.count(g) ? hit.at(g) : 0) / it->second;
      ++n;
    }
    return n ? s / n : 0;
  }
  double fp() const { return negatives ? static_cast<double>(negatives_fired) / negatives : 0; }
};

std::string tally_table(const Tally& t, const std::set<std::string>& gestures) {
  std::set<std::string> cols(gestures.begin(), gestures.end());
  for (const auto& [row, m] : t.confusion)
    for (const auto& [c, n] : m) cols.insert(c);
  std::string s = "  truth \\ decided   ";
  for (const auto& c : cols) s += " " + c;
  s += "\n";
  for (const auto& [row, m] : t.confusion) {
    s += "  " + row + std::string(row.size() < 18 ? 18 - row.size() : 1, ' ');
    for (const auto& c : cols) {
      char b[64];
      std::snprintf(b, sizeof b, " %*d", static_cast<int>(c.size()), m.count(c) ? m.at(c) : 0);
      s += b;
    }
    s += "\n";
  }
  for (const auto& g : gestures)
    if (t.performed.count(g)) {
      const int h = t.hit.count(g) ? t.hit.at(g) : 0;
      char b[160];
      std::snprintf(b, sizeof b, "  recall %-12s %3d/%-3d = %.3f\n", g.c_str(), h,
                    t.performed.at(g), static_cast<double>(h) / t.performed.at(g));
      s += b;
    }
  char b[160];
  std::snprintf(b, sizeof b, "  negatives fired: %d/%d = %.3f\n", t.negatives_fired, t.negatives,
                t.fp());
  return s + b;
}

struct Fitted {
  std::vector<GestureDefinition> defs;  // generic + learnt
  std::map<std::string, int> learnt;    // name -> variants
  std::vector<std::string> notes;
};

// Skeletons of different people performing the same gesture differ by more than the generic cells
// allow: the learnt states are coarser than learn_gesture_definition's defaults, the
// demonstrations are aligned by DTW, and each MSR action is learnt as kSkeletonVariants variants.
// Chosen on the MSR fit split (odd subjects, seed 1) by the highest fit accuracy with fit false
// positives <= 0.10 (the same choice as fit accuracy minus fit false positives) over floor
// {0.12, 0.15, 0.18, 0.22, 0.25} x spread_k {1.5, 2, 3} x spacing {0.2, 0.3, 0.45, 0.6} x
// variants {1, 2, 3} x rate_hz {0, 30} (not the full product); the figures are in motion_eval.h.
constexpr int kSkeletonVariants = 2;
LearnOptions skeleton_learn_options() {
  LearnOptions l;
  l.floor_m = 0.18;
  l.spacing_m = 0.6;
  l.rest_radius_m = 0.06;
  l.spread_k = 2.0;
  l.final_threshold_scale = 2.0;  // fit 0.655 / 0.086 (x1: 0.561 / 0.080, x1.5: 0.633 / 0.080)
  l.dtw_align = true;
  return l;
}

// Every fit demonstration of a gesture becomes one averaged definition (one per class).
void learn_into(Fitted& f,
                const std::map<std::string, std::vector<std::vector<TimedPosition>>>& demos,
                const std::string& owner) {
  for (const auto& [key, ds] : demos) {
    const std::string name = key.substr(0, key.find('#'));
    auto d = learn_gesture_variants(ds, name, owner, kSkeletonVariants, skeleton_learn_options());
    if (!d.ok()) {
      f.notes.push_back(name + ": " + d.status().message());
      continue;
    }
    for (auto& v : *d) {
      f.defs.push_back(std::move(v));
      ++f.learnt[name];
    }
  }
}

// ---- MSR

Result<EvalOutcome> eval_msr(const EvalArgs& args, const MotionOptions& o) {
  std::vector<std::string> skipped;
  auto data = read_msr_folder(*args.data, &skipped);
  if (!data.ok()) return data.status();
  std::vector<SkeletonSequence> fit, test;
  std::string split;
  if (args.train) {
    auto tr = read_msr_folder(*args.train, &skipped);
    if (!tr.ok()) return tr.status();
    fit = std::move(tr.value());
    test = std::move(data.value());
    split = "fit on all of --train, tested on all of --data";
  } else {
    for (auto& s : *data) (fits(s.subject, args.seed) ? fit : test).push_back(std::move(s));
    split = "split by subject: (subject + seed " + std::to_string(args.seed) +
            ") even fits, odd is tested";
  }
  const std::string owner = "msr:fit";
  Fitted f;
  f.defs = builtin_gesture_definitions();
  std::map<std::string, std::vector<std::vector<TimedPosition>>> demos;
  for (const auto& s : fit) {
    auto it = msr_map().find(s.action);
    if (it == msr_map().end()) continue;
    const auto l = hand_track(s, kMsrLeftHand, kMsrShoulderCentre),
               r = hand_track(s, kMsrRightHand, kMsrShoulderCentre);
    const bool left = performing_hand(l, r) == HandSide::kLeft;
    demos[it->second + "#a" + std::to_string(s.action)].push_back(left ? mirrored(l) : r);
  }
  learn_into(f, demos, owner);
  std::set<std::string> mapped, generic_names;
  for (const auto& [a, n] : msr_map()) mapped.insert(n);
  for (const auto& d : builtin_gesture_definitions())
    if (mapped.count(d.name)) generic_names.insert(d.name);
  Tally learnt, generic, fit_tally;
  auto score = [&](Tally& t, const SkeletonSequence& s, const std::string& person) {
    const auto l = hand_track(s, kMsrLeftHand, kMsrShoulderCentre),
               r = hand_track(s, kMsrRightHand, kMsrShoulderCentre);
    const HandSide side = performing_hand(l, r);
    const auto reports = run_recognizer(side, side == HandSide::kLeft ? l : r, f.defs, person, o);
    const MotionGesture* best = nullptr;
    for (const auto& g : reports)
      if (!best || g.error < best->error) best = &g;
    const std::string decided = best ? best->name : "none";
    auto it = msr_map().find(s.action);
    const std::string truth = it == msr_map().end() ? "negative" : it->second;
    ++t.confusion[truth][decided];
    if (truth == "negative") {
      ++t.negatives;
      if (!reports.empty()) ++t.negatives_fired;
    } else {
      ++t.performed[truth];
      if (decided == truth) ++t.hit[truth];
    }
  };
  for (const auto& s : fit) score(fit_tally, s, owner);
  for (const auto& s : test) {
    score(learnt, s, owner);
    auto it = msr_map().find(s.action);
    if (it == msr_map().end() || generic_names.count(it->second)) score(generic, s, "");
  }
  EvalOutcome out;
  std::string rep = "motion (MSR Action3D): " + split + "\n";
  rep += "  fit sequences " + std::to_string(fit.size()) + ", tested " +
         std::to_string(test.size()) + ", skipped files " + std::to_string(skipped.size()) + "\n";
  for (const auto& s : skipped) rep += "    skipped: " + s + "\n";
  for (const auto& s : f.notes) rep += "    not learnt: " + s + "\n";
  for (const auto& [n, c] : f.learnt)
    rep += "  learnt " + n + ": " + std::to_string(c) + " variants (owner " + owner + ")\n";
  rep += "fit split, resubstitution (what the options were chosen on): accuracy " +
         fmt("%.3f", fit_tally.accuracy(mapped)) + " false_positives " +
         fmt("%.3f", fit_tally.fp()) + "\n";
  rep += "test split, learnt definitions (override generic wave_hand/pick_up):\n" +
         tally_table(learnt, mapped);
  rep += "generic definitions only (wave_hand, pick_up sequences; every negative):\n" +
         tally_table(generic, generic_names);
  out.report = rep;
  out.metrics = {{"accuracy", fmt("%.3f", learnt.accuracy(mapped))},
                 {"false_positives", fmt("%.3f", learnt.fp())},
                 {"generic_accuracy", fmt("%.3f", generic.accuracy(generic_names))},
                 {"generic_false_positives", fmt("%.3f", generic.fp())},
                 {"data", "msr"},
                 {"tested", std::to_string(test.size())}};
  return out;
}

// ---- UTKinect

Result<EvalOutcome> eval_ut(const EvalArgs& args, const MotionOptions& o) {
  std::vector<std::string> skipped;
  auto data = read_utkinect_folder(*args.data, &skipped);
  if (!data.ok()) return data.status();
  std::vector<UtTake> fit, test;
  std::string split;
  if (args.train) {
    auto tr = read_utkinect_folder(*args.train, &skipped);
    if (!tr.ok()) return tr.status();
    fit = std::move(tr.value());
    test = std::move(data.value());
    split = "fit on all of --train, tested on all of --data";
  } else {
    for (auto& t : *data)
      (fits(t.sequence.subject, args.seed) ? fit : test).push_back(std::move(t));
    split = "split by subject: (subject + seed " + std::to_string(args.seed) +
            ") even fits, odd is tested";
  }
  const std::string owner = "utkinect:fit";
  auto range = [](const SkeletonSequence& s, const ActionLabel& l) {
    std::size_t a = 0, b = 0;
    for (std::size_t i = 0; i < s.frame.size(); ++i) {
      if (s.frame[i] < l.start_frame) a = i + 1;
      if (s.frame[i] <= l.end_frame) b = i + 1;
    }
    return std::pair{a, b};
  };
  Fitted f;
  f.defs = builtin_gesture_definitions();
  std::map<std::string, std::vector<std::vector<TimedPosition>>> demos;
  for (const auto& t : fit)
    for (const auto& l : t.labels) {
      auto it = ut_map().find(l.action);
      if (it == ut_map().end() || !l.present) continue;
      const auto [a, b] = range(t.sequence, l);
      const auto lt = hand_track(t.sequence, kUtLeftHand, kUtShoulderCentre, a, b);
      const auto rt = hand_track(t.sequence, kUtRightHand, kUtShoulderCentre, a, b);
      const bool left = performing_hand(lt, rt) == HandSide::kLeft;
      demos[it->second].push_back(left ? mirrored(lt) : rt);
    }
  learn_into(f, demos, owner);
  std::set<std::string> mapped;
  for (const auto& [a, n] : ut_map()) mapped.insert(n);
  Tally learnt, generic;
  auto score = [&](Tally& tl, const UtTake& t, const std::string& person) {
    std::vector<MotionGesture> reports;
    for (HandSide side : {HandSide::kLeft, HandSide::kRight}) {
      auto r = run_recognizer(
          side,
          hand_track(t.sequence, side == HandSide::kLeft ? kUtLeftHand : kUtRightHand,
                     kUtShoulderCentre),
          f.defs, person, o);
      reports.insert(reports.end(), r.begin(), r.end());
    }
    auto us = [&](std::int64_t frame) { return frame * 1'000'000 / 30; };
    auto in_mapped = [&](const MotionGesture& g) {
      for (const auto& l : t.labels)
        if (l.present && ut_map().count(l.action) &&
            overlaps(g.start_us, g.end_us, us(l.start_frame), us(l.end_frame)))
          return true;
      return false;
    };
    for (const auto& l : t.labels) {
      if (!l.present) continue;
      auto it = ut_map().find(l.action);
      const std::string truth = it == ut_map().end() ? "negative" : it->second;
      std::string decided = "none";
      bool fired = false;
      for (const auto& g : reports) {
        if (!overlaps(g.start_us, g.end_us, us(l.start_frame), us(l.end_frame))) continue;
        if (truth == "negative") {
          if (!in_mapped(g)) {
            fired = true;
            decided = g.name;
          }
        } else if (g.name == truth || decided == "none") {
          decided = g.name;
        }
      }
      ++tl.confusion[truth == "negative" ? "negative:" + l.action : truth][decided];
      if (truth == "negative") {
        ++tl.negatives;
        tl.negatives_fired += fired;
      } else {
        ++tl.performed[truth];
        if (decided == truth) ++tl.hit[truth];
      }
    }
  };
  Tally fit_tally;
  for (const auto& t : fit) score(fit_tally, t, owner);
  for (const auto& t : test) {
    score(learnt, t, owner);
    score(generic, t, "");
  }
  EvalOutcome out;
  std::string rep = "motion (UTKinect-Action3D, spotting in continuous takes): " + split + "\n";
  rep += "  fit takes " + std::to_string(fit.size()) + ", tested " + std::to_string(test.size()) +
         ", skipped " + std::to_string(skipped.size()) + "\n";
  for (const auto& s : skipped) rep += "    skipped: " + s + "\n";
  for (const auto& s : f.notes) rep += "    not learnt: " + s + "\n";
  for (const auto& [n, c] : f.learnt)
    rep += "  learnt " + n + ": " + std::to_string(c) + " variants (owner " + owner + ")\n";
  rep += "fit split, resubstitution (the MSR-chosen options; nothing tuned here): accuracy " +
         fmt("%.3f", fit_tally.accuracy(mapped)) + " false_positives " +
         fmt("%.3f", fit_tally.fp()) + "\n";
  rep += "test split, learnt definitions:\n" + tally_table(learnt, mapped);
  rep += "generic definitions only:\n" + tally_table(generic, mapped);
  out.report = rep;
  out.metrics = {{"accuracy", fmt("%.3f", learnt.accuracy(mapped))},
                 {"false_positives", fmt("%.3f", learnt.fp())},
                 {"generic_accuracy", fmt("%.3f", generic.accuracy(mapped))},
                 {"generic_false_positives", fmt("%.3f", generic.fp())},
                 {"data", "utkinect"},
                 {"tested", std::to_string(test.size())}};
  return out;
}

}  // namespace

void SimMotionScore::add(const SimMotionScore& o) {
  gestures += o.gestures;
  recognised += o.recognised;
  false_reports += o.false_reports;
  for (const auto& [k, v] : o.per_gesture) {
    per_gesture[k].first += v.first;
    per_gesture[k].second += v.second;
  }
  wrong.insert(wrong.end(), o.wrong.begin(), o.wrong.end());
}

SimMotionScore score_motion_track(const HandTrack& track, const std::vector<TruthGesture>& truth,
                                  const std::vector<GestureDefinition>& defs,
                                  const MotionOptions& options) {
  std::vector<MotionGesture> reports;
  for (HandSide side : {HandSide::kLeft, HandSide::kRight}) {
    auto r =
        run_recognizer(side, side == HandSide::kLeft ? track.left : track.right, defs, "", options);
    reports.insert(reports.end(), r.begin(), r.end());
  }
  SimMotionScore s;
  for (const auto& t : truth) {
    if (!t.scored) continue;
    ++s.gestures;
    ++s.per_gesture[t.name].second;
    for (const auto& g : reports)
      if (g.name == t.name && g.hand == t.hand &&
          overlaps(g.start_us, g.end_us, t.start_us, t.end_us)) {
        ++s.recognised;
        ++s.per_gesture[t.name].first;
        break;
      }
  }
  for (const auto& g : reports) {
    bool ok = false;
    for (const auto& t : truth)
      ok |= g.name == t.name && g.hand == t.hand &&
            overlaps(g.start_us, g.end_us, t.start_us, t.end_us);
    if (!ok) {
      ++s.false_reports;
      s.wrong.push_back(g.name + " (" + to_string(g.hand) + ") at " +
                        fmt("%.2f s", static_cast<double>(g.start_us) / 1e6));
    }
  }
  return s;
}

Result<std::pair<HandTrack, std::vector<TruthGesture>>> simulated_hand_track(
    const std::string& scenario, std::uint64_t seed) {
  auto sc = sim::load_scenario(scenario);
  if (!sc.ok()) return sc.status();
  if (sc->people.empty())
    return Status::InvalidArgument("scenario '" + scenario + "' has nobody in it");
  sim::ScriptPlayer player(*sc, seed);
  HandTrack track;
  const auto frames = static_cast<int>(std::ceil(sc->duration_s * 30));
  for (int i = 0; i < frames; ++i) {
    const double t = i / 30.0;
    player.step(t);
    const auto& p = player.people()[0];
    if (!p.present) continue;
    const auto t_us = static_cast<std::int64_t>(std::llround(t * 1e6));
    for (int side = 0; side < 2; ++side) {
      const Vec3 c = sc->camera.to_camera(p.pose.arm[side].hand.centre);
      (side == 0 ? track.left : track.right).push_back({t_us, {c.x, -c.y, -c.z}});
    }
  }
  std::vector<TruthGesture> truth;
  for (std::size_t e = 0; e < sc->script.size(); ++e) {
    const auto& a = sc->script[e];
    if (a.person != 0) continue;
    std::string name;
    switch (a.kind) {
      case sim::ActionKind::kWave:
        name = "wave_hand";
        break;
      case sim::ActionKind::kDrawTriangle:
        name = "draw_triangle";
        break;
      case sim::ActionKind::kBeckon:
        name = "come_here";
        break;
      case sim::ActionKind::kPickUp:
        name = "pick_up";
        break;
      case sim::ActionKind::kPutDown:
        name = "put_down";
        break;
      default:
        continue;
    }
    const auto s = player.start_of(static_cast<int>(e)), en = player.end_of(static_cast<int>(e));
    if (!s || !en) continue;
    // Entries the scenario cuts off (still running at duration_s) were not performed whole.
    truth.push_back({name, a.hand == sim::Side::kLeft ? HandSide::kLeft : HandSide::kRight,
                     static_cast<std::int64_t>(*s * 1e6), static_cast<std::int64_t>(*en * 1e6),
                     *en <= sc->duration_s});
  }
  return std::pair{std::move(track), std::move(truth)};
}

Result<EvalOutcome> eval_motion(const EvalArgs& args) {
  if (!args.data)
    return Status::InvalidArgument(
        "motion needs --data DIR (../shared/data/msr-action3d-skeleton or "
        "../shared/data/utkinect-action3d-joints)");
  std::error_code ec;
  if (!fs::is_directory(*args.data, ec))
    return Status::NotFound("motion: no folder '" + *args.data + "'");
  bool msr = false, ut = fs::exists(fs::path(*args.data) / "actionLabel.txt", ec);
  for (const auto& e : fs::directory_iterator(*args.data, ec))
    msr |= e.path().filename().string().ends_with("_skeleton3D.txt");
  MotionOptions o;
  o.pause_radius_m = 0.06;  // skeleton joints jitter 1-3 cm a frame at rest (sim truth: none)
  // A drifting pause as a slow stroke: fit 0.561 accuracy, 0.107 false positives (vs 0.080 off);
  // UTKinect fires twice as often. Off for skeletons (on for the simulator's clean hands).
  o.drifting_pause_moves = false;
  o.smooth_s = 0.15;  // causal moving average; on the fit split it beat none (0.498 vs 0.423)
  o.rate_hz = 0;      // 30 Hz interpolation: fit 0.520 accuracy, 0.144 false positives
                      // (vs 0.498 / 0.091 without; spacing 0.3)
  if (msr) return eval_msr(args, o);
  if (ut) return eval_ut(args, o);
  return Status::InvalidArgument("motion: '" + *args.data +
                                 "' holds neither aAA_sSS_eEE_skeleton3D.txt files (MSR) nor "
                                 "actionLabel.txt with joints_sSS_eEE.txt (UTKinect)");
}

}  // namespace hri
