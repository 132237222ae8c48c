#include "perception/hands/motion_eval.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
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

// The test split's tally for `hri eval all`'s report: confusion (truth -> decided -> count),
// recall per gesture, negatives.
nlohmann::json tally_details(const Tally& t, const std::set<std::string>& gestures,
                             const std::string& split) {
  nlohmann::json recall = nlohmann::json::object();
  for (const auto& g : gestures)
    if (t.performed.count(g) && t.performed.at(g) > 0)
      recall[g] = static_cast<double>(t.hit.count(g) ? t.hit.at(g) : 0) / t.performed.at(g);
  return {{"split", split},
          {"confusion", t.confusion},
          {"performed", t.performed},
          {"hit", t.hit},
          {"recall", recall},
          {"negatives", t.negatives},
          {"negatives_fired", t.negatives_fired}};
}

// ---- skeleton fitting

// Joints of one data set: per side (0 left, 1 right) shoulder, elbow, wrist, hand, and the body
// point the hand is taken relative to.
struct SkeletonJoints {
  int arm[2][4];
  int centre;
};
constexpr SkeletonJoints kMsrJoints = {{{0, 7, 9, 11}, {1, 8, 10, 12}}, kMsrShoulderCentre};
constexpr SkeletonJoints kUtJoints = {{{4, 5, 6, 7}, {8, 9, 10, 11}}, kUtShoulderCentre};

enum class BodyScale { kNone, kArm, kShoulders };

struct SkeletonTuning {
  LearnOptions learn;
  int variants = 3;
  BodyScale scale = BodyScale::kArm;
  double reference_m = 0.6;   // the body measure the learnt definitions are expressed for
  double measure_s = 2.0;     // the measure is taken over the person's first seconds in view
  bool periodic_wave = true;  // wave_hand learnt by learn_wave (else as every other gesture)
  double wave_x_k = 0.9;      // learn_wave: x threshold / half-amplitude
  int wave_states = 3;        // learn_wave: alternating cells
  double wave_raised = 0.5;   // learn_wave: the raised part is above this share of the top
  int min_subjects = 1;  // a learnt variant is kept only if it recognises the fit demonstrations
                         // of at least this many subjects (1: every variant is kept)
};

// The person's body measure, known online: the median over the first measure_s seconds from
// frame `from` of the arm length (shoulder-elbow-wrist-hand, mean of both arms) or the shoulder
// width. A skeleton too small to be one (collapsed joints) is not measured; with no measure the
// reference is used (scale 1).
double body_measure(const SkeletonSequence& s, const SkeletonJoints& j, const SkeletonTuning& t,
                    std::size_t from) {
  if (t.scale == BodyScale::kNone || from >= s.joints.size()) return t.reference_m;
  std::vector<double> v;
  for (std::size_t i = from;
       i < s.joints.size() && s.time_us[i] - s.time_us[from] <= t.measure_s * 1e6; ++i) {
    const auto& f = s.joints[i];
    double m = 0;
    if (t.scale == BodyScale::kArm) {
      for (const auto& arm : j.arm)
        for (int b = 0; b < 3; ++b) m += norm(f[arm[b + 1]] - f[arm[b]]) / 2;
    } else {
      m = norm(f[j.arm[0][0]] - f[j.arm[1][0]]);
    }
    if (m > 0.05) v.push_back(m);
  }
  if (v.empty()) return t.reference_m;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

std::vector<TimedPosition> scaled(std::vector<TimedPosition> t, double k) {
  for (auto& p : t) p.position_m = k * p.position_m;
  return t;
}

// One fit demonstration, in body units (the reference person's size).
struct Demo {
  std::string key;  // gesture name, '#', source action (MSR a01/a02/a11 are three ways to wave)
  int subject = 0;
  std::vector<TimedPosition> track;
};

struct Fitted {
  std::vector<GestureDefinition> learnt;  // body units; scaled per person at recognition
  std::map<std::string, int> variants;    // name -> variants
  std::map<std::string, int> dropped;     // name -> variants that did not generalise
  std::vector<std::string> notes;
  // The definitions for a person of body measure `measure_m`: the generic ones (the
  // simulator's, unscaled) and the learnt ones scaled to the person.
  std::vector<GestureDefinition> for_person(double measure_m, const SkeletonTuning& t) const {
    std::vector<GestureDefinition> d = builtin_gesture_definitions();
    for (const auto& g : learnt) {
      auto s = scaled_gesture_definition(g, measure_m / t.reference_m);
      if (s.ok()) d.push_back(std::move(s.value()));
    }
    return d;
  }
};

double percentile(std::vector<double> v, double q) {
  const auto i = static_cast<std::size_t>(q * static_cast<double>(v.size() - 1));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(i), v.end());
  return v[i];
}

// Waving as a periodic definition (body units): the raised hand alternates left and right of
// where it waves. Per demonstration, relative to its first (resting) positions: the raised part
// (y above wave_raised of its highest), its mean c_i and its half-amplitude a_i in x (between the
// 10th and 90th percentiles). States alternate at c -/+ (a, 0, 0) (c the mean of the c_i, a the
// median of the a_i), x threshold wave_x_k * a, y and z thresholds spread_k times the spread of the
// c_i ACROSS the demonstrations (people) with the floor; cycle_from 0, so any number of swings is
// one wave. Two variants: starting left or right.
Result<std::vector<GestureDefinition>> learn_wave(
    const std::vector<std::vector<TimedPosition>>& demos, const std::string& owner,
    const SkeletonTuning& t) {
  std::vector<Vec3> centres;
  std::vector<double> amps;
  for (const auto& d : demos) {
    if (d.size() < 6) continue;
    const Vec3 rest = (1.0 / 3) * (d[0].position_m + d[1].position_m + d[2].position_m);
    double top = -1e9;
    for (const auto& p : d) top = std::max(top, p.position_m.y - rest.y);
    if (top < 0.2) continue;  // never raised: not a wave to learn from
    Vec3 c;
    std::vector<double> xs;
    for (const auto& p : d) {
      const Vec3 q = p.position_m - rest;
      if (q.y < t.wave_raised * top) continue;
      c = c + q;
      xs.push_back(q.x);
    }
    if (xs.size() < 3) continue;
    centres.push_back((1.0 / static_cast<double>(xs.size())) * c);
    amps.push_back((percentile(xs, 0.9) - percentile(xs, 0.1)) / 2);
  }
  if (centres.size() < 2)
    return Status::InvalidArgument("learning a periodic wave: fewer than 2 raised demonstrations");
  // Where the strokes are centred: y and z thresholds from the people's spread; x from the swing.
  const GestureStateDef spread = state_from_points(centres, t.learn);
  const Vec3 mean = spread.centre_m;
  const double a = std::max(0.03, percentile(amps, 0.5));
  std::vector<GestureDefinition> out;
  for (int first : {-1, 1}) {
    GestureDefinition g;
    g.name = "wave_hand";
    g.owner = owner;
    g.cycle_from = 0;
    for (int i = 0; i < t.wave_states; ++i) {
      const double side = (i % 2 == 0) ? first : -first;
      g.states.push_back({mean + Vec3{side * a, 0, 0},
                          {t.wave_x_k * a, spread.threshold_m.y, spread.threshold_m.z}});
    }
    out.push_back(std::move(g));
  }
  return out;
}

// Every gesture (per source action) is learnt from all its fit demonstrations (except those of
// `held_out`) as t.variants DTW-aligned variants.
// The subjects whose demonstrations `def` alone recognises (run as a right-hand recogniser; the
// demonstrations are in right-hand terms and body units, like the definition).
std::set<int> subjects_recognised(const GestureDefinition& def, const std::vector<const Demo*>& ds,
                                  const MotionOptions& o) {
  std::set<int> out;
  MotionGestureRecognizer r(HandSide::kRight, o);
  if (!r.set_definitions({def}).ok()) return out;
  r.set_person(def.owner);
  for (const Demo* d : ds) {
    if (out.count(d->subject)) continue;
    r.reset();
    bool hit = false;
    for (const auto& p : d->track) hit |= r.push(p.time_us, p.position_m, true).has_value();
    if (!d->track.empty())
      while (auto g = r.flush(d->track.back().time_us)) hit = true;
    if (hit) out.insert(d->subject);
  }
  return out;
}

// Every gesture (per source action) is learnt from all its fit demonstrations (except those of
// `held_out`) as t.variants DTW-aligned variants (waving: learn_wave, with periodic_wave); a
// variant that recognises the demonstrations of fewer than t.min_subjects subjects is dropped (it
// matches only its own subject's way of moving).
Fitted learn_demos(const std::vector<Demo>& demos, const std::string& owner,
                   const SkeletonTuning& t, const MotionOptions& o, int held_out = -1) {
  std::map<std::string, std::vector<const Demo*>> by_key;
  for (const auto& d : demos)
    if (d.subject != held_out) by_key[d.key].push_back(&d);
  Fitted f;
  for (const auto& [key, ds] : by_key) {
    const std::string name = key.substr(0, key.find('#'));
    std::vector<std::vector<TimedPosition>> tracks;
    for (const Demo* d : ds) tracks.push_back(d->track);
    auto v = t.periodic_wave && name == "wave_hand"
                 ? learn_wave(tracks, owner, t)
                 : learn_gesture_variants(tracks, name, owner, t.variants, t.learn);
    if (!v.ok()) {
      f.notes.push_back(key + ": " + v.status().message());
      continue;
    }
    for (auto& g : *v) {
      if (t.min_subjects > 1 &&
          static_cast<int>(subjects_recognised(g, ds, o).size()) < t.min_subjects) {
        ++f.dropped[name];
        continue;
      }
      f.learnt.push_back(std::move(g));
      ++f.variants[name];
    }
  }
  return f;
}

// Skeletons of different people performing the same gesture differ by more than the generic cells
// allow: the learnt states are coarser than learn_gesture_definition's defaults, the
// demonstrations are aligned by DTW, and each MSR action is learnt as `variants` variants.
// Chosen on the MSR fit split (odd subjects, seed 1); the figures are in motion_eval.h.
SkeletonTuning skeleton_tuning() {
  SkeletonTuning t;
  auto& l = t.learn;
  l.floor_m = 0.18;
  l.spacing_m = 0.6;
  l.rest_radius_m = 0.06;
  l.spread_k = 2.0;
  l.final_threshold_scale = 2.0;
  l.dtw_align = true;
  // Chosen by fit accuracy minus fit false positives, leave one fit subject out (MSR, seed 1):
  // before this round (metres, no periodic wave, 2 variants) 0.240 / 0.102; arm-length units
  // 0.311 / 0.166 (shoulder width 0.348 / 0.203); + periodic waves of 3 cells 0.400 / 0.155
  // (2 cells 0.396 / 0.187, 4 cells 0.316 / 0.134; in metres 0.303 / 0.075); 3 variants
  // 0.402 / 0.128 (1: 0.373 / 0.112). Keeping only variants that recognise >= 2 fit subjects cost
  // recall (3 variants: 0.333 / 0.102; 4: 0.295 / 0.102), so min_subjects stays 1. Floor 0.25:
  // 0.548 / 0.358 (more recall, three times the false positives).
  t.variants = 3;
  t.scale = BodyScale::kArm;
  t.periodic_wave = true;
  t.wave_states = 3;
  return t;
}

// The furthest share of its states any variant of each gesture reached (diagnosis: where a
// gesture stalls).
using Furthest = std::map<std::string, double>;

std::vector<MotionGesture> run_tracked(HandSide side, const std::vector<TimedPosition>& track,
                                       const std::vector<GestureDefinition>& defs,
                                       const std::string& person, const MotionOptions& o,
                                       Furthest* furthest) {
  MotionGestureRecognizer r(side, o);
  std::vector<MotionGesture> out;
  if (!r.set_definitions(defs).ok()) return out;
  r.set_person(person);
  for (const auto& p : track) {
    if (auto g = r.push(p.time_us, p.position_m, true)) out.push_back(std::move(*g));
    if (!furthest) continue;
    const auto prog = r.progress();
    const auto& act = r.active_definitions();
    for (std::size_t k = 0; k < act.size(); ++k) {
      const double share = (prog[k] + 1.0) / static_cast<double>(act[k].states.size());
      double& f = (*furthest)[act[k].name];
      f = std::max(f, share);
    }
  }
  if (!track.empty())
    while (auto g = r.flush(track.back().time_us)) out.push_back(std::move(*g));
  return out;
}

bool debug_on() { return std::getenv("HRI_MOTION_DEBUG") != nullptr; }

// ---- MSR

struct MsrScorer {
  const SkeletonTuning& tuning;
  const MotionOptions& options;
  std::string owner;
  // Scores one sequence with the fitted definitions (person = owner) or the generic ones ("").
  void operator()(Tally& t, const SkeletonSequence& s, const Fitted& f,
                  const std::string& person) const {
    const auto l = hand_track(s, kMsrLeftHand, kMsrShoulderCentre),
               r = hand_track(s, kMsrRightHand, kMsrShoulderCentre);
    const HandSide side = performing_hand(l, r);
    const double measure = body_measure(s, kMsrJoints, tuning, 0);
    Furthest far;
    const auto reports = run_tracked(side, side == HandSide::kLeft ? l : r,
                                     f.for_person(measure, tuning), person, options, &far);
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
    if (debug_on() && !person.empty() && truth != "negative")
      std::fprintf(stderr, "%s measure %.3f truth %s decided %s furthest %.2f\n", s.file.c_str(),
                   measure, truth.c_str(), decided.c_str(), far[truth]);
  }
};

std::vector<Demo> msr_demos(const std::vector<SkeletonSequence>& fit, const SkeletonTuning& t) {
  std::vector<Demo> demos;
  for (const auto& s : fit) {
    auto it = msr_map().find(s.action);
    if (it == msr_map().end()) continue;
    const auto l = hand_track(s, kMsrLeftHand, kMsrShoulderCentre),
               r = hand_track(s, kMsrRightHand, kMsrShoulderCentre);
    const bool left = performing_hand(l, r) == HandSide::kLeft;
    const double k = t.reference_m / body_measure(s, kMsrJoints, t, 0);
    demos.push_back({it->second + "#a" + std::to_string(s.action), s.subject,
                     scaled(left ? mirrored(l) : r, k)});
  }
  return demos;
}

std::string figures(const Tally& t, const std::set<std::string>& mapped) {
  std::string s = "accuracy " + fmt("%.3f", t.accuracy(mapped)) + " false_positives " +
                  fmt("%.3f", t.fp()) + " (";
  bool first = true;
  for (const auto& g : mapped)
    if (t.performed.count(g)) {
      s += (first ? "" : ", ") + g + " " + std::to_string(t.hit.count(g) ? t.hit.at(g) : 0) + "/" +
           std::to_string(t.performed.at(g));
      first = false;
    }
  return s + ")";
}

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
  const SkeletonTuning tuning = skeleton_tuning();
  const MsrScorer score{tuning, o, "msr:fit"};
  const auto demos = msr_demos(fit, tuning);
  const Fitted f = learn_demos(demos, score.owner, tuning, o);
  std::set<std::string> mapped, generic_names;
  for (const auto& [a, n] : msr_map()) mapped.insert(n);
  for (const auto& d : builtin_gesture_definitions())
    if (mapped.count(d.name)) generic_names.insert(d.name);
  // Leave one subject out inside the fit subjects: what the options are chosen on.
  Tally loso;
  std::set<int> fit_subjects;
  for (const auto& s : fit) fit_subjects.insert(s.subject);
  for (int held : fit_subjects) {
    const Fitted fh = learn_demos(demos, score.owner, tuning, o, held);
    for (const auto& s : fit)
      if (s.subject == held) score(loso, s, fh, score.owner);
  }
  Tally learnt, generic;
  for (const auto& s : test) {
    score(learnt, s, f, score.owner);
    auto it = msr_map().find(s.action);
    if (it == msr_map().end() || generic_names.count(it->second)) score(generic, s, f, "");
  }
  EvalOutcome out;
  std::string rep = "motion (MSR Action3D): " + split + "\n";
  rep += "  fit sequences " + std::to_string(fit.size()) + ", tested " +
         std::to_string(test.size()) + ", skipped files " + std::to_string(skipped.size()) + "\n";
  for (const auto& s : skipped) rep += "    skipped: " + s + "\n";
  for (const auto& s : f.notes) rep += "    not learnt: " + s + "\n";
  for (const auto& [n, c] : f.variants)
    rep += "  learnt " + n + ": " + std::to_string(c) + " variants (owner " + score.owner + ")" +
           (f.dropped.count(n) ? ", " + std::to_string(f.dropped.at(n)) + " dropped" : "") + "\n";
  rep += "fit split, leave one fit subject out (what the options were chosen on): " +
         figures(loso, mapped) + "\n";
  rep += "test split, learnt definitions (override generic wave_hand/pick_up):\n" +
         tally_table(learnt, mapped);
  rep += "generic definitions only (wave_hand, pick_up sequences; every negative):\n" +
         tally_table(generic, generic_names);
  out.report = rep;
  out.metrics = {{"accuracy", fmt("%.3f", learnt.accuracy(mapped))},
                 {"false_positives", fmt("%.3f", learnt.fp())},
                 {"fit_loso_accuracy", fmt("%.3f", loso.accuracy(mapped))},
                 {"fit_loso_false_positives", fmt("%.3f", loso.fp())},
                 {"generic_accuracy", fmt("%.3f", generic.accuracy(generic_names))},
                 {"generic_false_positives", fmt("%.3f", generic.fp())},
                 {"data", "msr"},
                 {"tested", std::to_string(test.size())}};
  out.details = tally_details(learnt, mapped, split);
  return out;
}

// ---- UTKinect

std::pair<std::size_t, std::size_t> label_range(const SkeletonSequence& s, const ActionLabel& l) {
  std::size_t a = 0, b = 0;
  for (std::size_t i = 0; i < s.frame.size(); ++i) {
    if (s.frame[i] < l.start_frame) a = i + 1;
    if (s.frame[i] <= l.end_frame) b = i + 1;
  }
  return {a, b};
}

struct UtScorer {
  const SkeletonTuning& tuning;
  const MotionOptions& options;
  std::string owner;
  void operator()(Tally& tl, const UtTake& t, const Fitted& f, const std::string& person) const {
    const double measure = body_measure(t.sequence, kUtJoints, tuning, 0);
    const auto defs = f.for_person(measure, tuning);
    std::vector<MotionGesture> reports;
    for (HandSide side : {HandSide::kLeft, HandSide::kRight}) {
      auto r =
          run_tracked(side,
                      hand_track(t.sequence, side == HandSide::kLeft ? kUtLeftHand : kUtRightHand,
                                 kUtShoulderCentre),
                      defs, person, options, nullptr);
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
      if (debug_on() && !person.empty() && truth != "negative")
        std::fprintf(stderr, "%s %s measure %.3f decided %s\n", t.sequence.file.c_str(),
                     truth.c_str(), measure, decided.c_str());
    }
  }
};

std::vector<Demo> ut_demos(const std::vector<UtTake>& fit, const SkeletonTuning& tuning) {
  std::vector<Demo> demos;
  for (const auto& t : fit) {
    const double k = tuning.reference_m / body_measure(t.sequence, kUtJoints, tuning, 0);
    for (const auto& l : t.labels) {
      auto it = ut_map().find(l.action);
      if (it == ut_map().end() || !l.present) continue;
      const auto [a, b] = label_range(t.sequence, l);
      const auto lt = hand_track(t.sequence, kUtLeftHand, kUtShoulderCentre, a, b);
      const auto rt = hand_track(t.sequence, kUtRightHand, kUtShoulderCentre, a, b);
      const bool left = performing_hand(lt, rt) == HandSide::kLeft;
      demos.push_back({it->second, t.sequence.subject, scaled(left ? mirrored(lt) : rt, k)});
    }
  }
  return demos;
}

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
  const SkeletonTuning tuning = skeleton_tuning();
  const UtScorer score{tuning, o, "utkinect:fit"};
  const auto demos = ut_demos(fit, tuning);
  const Fitted f = learn_demos(demos, score.owner, tuning, o);
  std::set<std::string> mapped;
  for (const auto& [a, n] : ut_map()) mapped.insert(n);
  Tally loso;
  std::set<int> fit_subjects;
  for (const auto& t : fit) fit_subjects.insert(t.sequence.subject);
  for (int held : fit_subjects) {
    const Fitted fh = learn_demos(demos, score.owner, tuning, o, held);
    for (const auto& t : fit)
      if (t.sequence.subject == held) score(loso, t, fh, score.owner);
  }
  Tally learnt, generic;
  for (const auto& t : test) {
    score(learnt, t, f, score.owner);
    score(generic, t, f, "");
  }
  EvalOutcome out;
  std::string rep = "motion (UTKinect-Action3D, spotting in continuous takes): " + split + "\n";
  rep += "  fit takes " + std::to_string(fit.size()) + ", tested " + std::to_string(test.size()) +
         ", skipped " + std::to_string(skipped.size()) + "\n";
  for (const auto& s : skipped) rep += "    skipped: " + s + "\n";
  for (const auto& s : f.notes) rep += "    not learnt: " + s + "\n";
  for (const auto& [n, c] : f.variants)
    rep += "  learnt " + n + ": " + std::to_string(c) + " variants (owner " + score.owner + ")" +
           (f.dropped.count(n) ? ", " + std::to_string(f.dropped.at(n)) + " dropped" : "") + "\n";
  rep += "fit split, leave one fit subject out (the MSR-chosen options; nothing tuned here): " +
         figures(loso, mapped) + "\n";
  rep += "test split, learnt definitions:\n" + tally_table(learnt, mapped);
  rep += "generic definitions only:\n" + tally_table(generic, mapped);
  out.report = rep;
  out.metrics = {{"accuracy", fmt("%.3f", learnt.accuracy(mapped))},
                 {"false_positives", fmt("%.3f", learnt.fp())},
                 {"fit_loso_accuracy", fmt("%.3f", loso.accuracy(mapped))},
                 {"fit_loso_false_positives", fmt("%.3f", loso.fp())},
                 {"generic_accuracy", fmt("%.3f", generic.accuracy(mapped))},
                 {"generic_false_positives", fmt("%.3f", generic.fp())},
                 {"data", "utkinect"},
                 {"tested", std::to_string(test.size())}};
  out.details = tally_details(learnt, mapped, split);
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
