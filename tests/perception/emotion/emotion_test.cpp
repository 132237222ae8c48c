#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>
#include <random>
#include <set>

#include "perception/emotion/body.h"
#include "perception/emotion/bvh.h"
#include "perception/emotion/classifier.h"
#include "perception/emotion/dataset.h"
#include "perception/emotion/emotion_eval.h"
#include "perception/emotion/emotion_stage.h"
#include "perception/emotion/nelder_mead.h"

using namespace hri;
using namespace hri::emotion;

namespace {

const std::string kBandai = HRI_SOURCE_DIR "/../shared/data/bandai-namco-motion-emotion";

// Root at (1, 2, 3) rotated 90° about Z; Arm offset (10, 0, 0) rotated 90° about X, Hand at
// (0, 5, 0) in Arm's frame.
const char* kTwoJoints = R"(HIERARCHY
ROOT Root
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Arm
  {
    OFFSET 10 0 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 5 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
1 2 3 90 0 0 0 90 0
0 0 0 0 0 0 0 0 0
)";

Body t_pose() {
  // Facing +Z, +Y up, left = +X; metres.
  std::map<std::string, Point3> p = {{"HipCenter", {0, 1.0, 0}},
                                     {"ShoulderCenter", {0, 1.5, 0}},
                                     {"Head", {0, 1.7, 0}},
                                     {"ShoulderLeft", {0.2, 1.5, 0}},
                                     {"ElbowLeft", {0.5, 1.5, 0}},
                                     {"HandLeft", {0.8, 1.5, 0}},
                                     {"ShoulderRight", {-0.2, 1.5, 0}},
                                     {"ElbowRight", {-0.5, 1.5, 0}},
                                     {"HandRight", {-0.8, 1.5, 0}},
                                     {"HipLeft", {0.1, 1.0, 0}},
                                     {"KneeLeft", {0.1, 0.5, 0}},
                                     {"AnkleLeft", {0.1, 0.0, 0}},
                                     {"HipRight", {-0.1, 1.0, 0}},
                                     {"KneeRight", {-0.1, 0.5, 0}},
                                     {"AnkleRight", {-0.1, 0.0, 0}}};
  return *map_body(p, *builtin_joint_mapping("kinect20"));
}

}  // namespace

TEST_CASE("BVH forward kinematics matches a hand-computed pose", "[emotion][bvh]") {
  auto clip = parse_bvh(kTwoJoints);
  REQUIRE(clip.ok());
  REQUIRE(clip->joints.size() == 3);
  CHECK(clip->joints[2].name == "Arm_End");
  CHECK(clip->channel_count == 9);
  const auto p = forward_kinematics(*clip, 0);
  // Root: translation (1,2,3), Rz(90): x->y. Arm origin = (1,2,3) + Rz(90)(10,0,0) = (1,12,3).
  CHECK(p[0].x == Approx(1));
  CHECK(p[0].y == Approx(2));
  CHECK(p[1].x == Approx(1).margin(1e-9));
  CHECK(p[1].y == Approx(12));
  CHECK(p[1].z == Approx(3));
  // Arm rotation Rx(90): (0,5,0) -> (0,0,5); then Rz(90): (0,0,5) stays (0,0,5).
  CHECK(p[2].x == Approx(1).margin(1e-9));
  CHECK(p[2].y == Approx(12));
  CHECK(p[2].z == Approx(8));
  const auto rest = forward_kinematics(*clip, 1);
  CHECK(rest[2].x == Approx(10));
  CHECK(rest[2].y == Approx(5));
}

TEST_CASE("BVH with missing channels is rejected with the line", "[emotion][bvh]") {
  std::string short_decl = kTwoJoints;
  short_decl.replace(short_decl.find("CHANNELS 3 Zrotation Xrotation Yrotation"), 40,
                     "CHANNELS 3 Zrotation Xrotation");
  auto a = parse_bvh(short_decl);
  REQUIRE_FALSE(a.ok());
  CHECK(a.status().message().find("declares 3 channels but lists 2") != std::string::npos);
  std::string short_frame = kTwoJoints;
  short_frame.replace(short_frame.find("0 0 0 0 0 0 0 0 0"), 17, "0 0 0 0 0 0 0 0");
  auto b = parse_bvh(short_frame);
  REQUIRE_FALSE(b.ok());
  CHECK(b.status().message().find("frame has 8 values, the hierarchy 9 channels") !=
        std::string::npos);
}

TEST_CASE("a skeleton with missing joints names them", "[emotion][body]") {
  std::map<std::string, Point3> p = {{"HipCenter", {0, 1, 0}}, {"Head", {0, 1.7, 0}}};
  auto b = map_body(p, *builtin_joint_mapping("kinect20"));
  REQUIRE_FALSE(b.ok());
  CHECK(b.status().message().find("ShoulderCenter") != std::string::npos);
  CHECK(b.status().message().find("AnkleRight") != std::string::npos);
  CHECK(b.status().message().find("Head,") == std::string::npos);
  CHECK_FALSE(builtin_joint_mapping("openni").ok());
}

TEST_CASE("Table 7-1 features of a T-pose", "[emotion][body]") {
  const auto f = posture_features(t_pose());
  CHECK(f[0] == Approx(0).margin(1e-9));  // head upright
  CHECK(f[1] == Approx(0).margin(1e-9));
  // Right hand-shoulder: outwards along the whole arm (lateral 1), no frontal, no vertical.
  CHECK(f[2] == Approx(1));
  CHECK(f[3] == Approx(0).margin(1e-9));
  CHECK(f[4] == Approx(0).margin(1e-9));
  CHECK(f[5] == Approx(1));                // left hand-shoulder lateral, mirrored
  CHECK(f[20] == Approx(0.2));             // feet 0.2 m apart over a 1 m leg
  CHECK(f[22] == Approx(-1));              // ankle 1 m below the hip centre
  CHECK(f[36] == Approx(0).margin(1e-9));  // shoulders square to the hips
  // Turning the whole body about the vertical changes nothing.
  Body turned = t_pose();
  for (auto& j : turned.joints) j = {j.z, j.y, -j.x};
  const auto g = posture_features(turned);
  for (int i = 0; i < kPostureFeatureCount; ++i) CHECK(g[i] == Approx(f[i]).margin(1e-9));
}

TEST_CASE("Nelder-Mead finds Rosenbrock's minimum from several starts", "[emotion][nm]") {
  const Objective rosen = [](const std::vector<double>& x) {
    return 100 * std::pow(x[1] - x[0] * x[0], 2) + std::pow(1 - x[0], 2);
  };
  NelderMeadOptions o;
  o.max_evals = 2000;
  o.tol_f = 1e-12;
  o.tol_x = 1e-8;
  for (const auto& s : std::vector<std::vector<double>>{{-1.2, 1}, {0, 0}, {2, 2}, {-1, -1}}) {
    const auto r = nelder_mead(rosen, s, o);
    INFO("start " << s[0] << "," << s[1] << " evals " << r.evals);
    CHECK(r.x[0] == Approx(1).margin(1e-3));
    CHECK(r.x[1] == Approx(1).margin(1e-3));
    CHECK(r.f < 1e-6);
  }
  // A quadratic's minimum elsewhere, and the best of several starts is kept.
  const Objective bowl = [](const std::vector<double>& x) {
    return std::pow(x[0] - 3, 2) + 2 * std::pow(x[1] + 1, 2);
  };
  std::vector<NelderMeadResult> each;
  const auto best = nelder_mead_starts(bowl, {{10, 10}, {1, 1}}, o, &each);
  CHECK(each.size() == 2);
  CHECK(best.x[0] == Approx(3).margin(1e-3));
  CHECK(best.x[1] == Approx(-1).margin(1e-3));
}

TEST_CASE("group folds are disjoint, cover everything and keep groups whole", "[emotion][cv]") {
  std::vector<int> groups;
  for (int g = 0; g < 9; ++g)
    for (int i = 0; i < 3 + g; ++i) groups.push_back(g);
  const auto fold = group_folds(groups, 3, 7);
  REQUIRE(fold.size() == groups.size());
  std::map<int, std::set<int>> folds_of_group;
  std::map<int, int> size;
  for (std::size_t i = 0; i < groups.size(); ++i) {
    CHECK(fold[i] >= 0);
    CHECK(fold[i] < 3);
    folds_of_group[groups[i]].insert(fold[i]);
    ++size[fold[i]];
  }
  for (const auto& [g, fs] : folds_of_group) CHECK(fs.size() == 1);
  CHECK(size.size() == 3);
  for (const auto& [f, n] : size) CHECK(n >= 15);  // 63 samples, balanced
  // Fewer groups than k: one fold per group.
  const auto two = group_folds({5, 5, 9}, 4, 1);
  CHECK(std::set<int>(two.begin(), two.end()).size() == 2);
}

TEST_CASE("LDA + SVM separates synthetic classes and the model round-trips", "[emotion][svm]") {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise(0, 0.3);
  std::vector<Sample> train, test;
  for (int i = 0; i < 240; ++i) {
    Sample s;
    s.label = i % 3;
    s.group = (i / 3) % 6;  // every group holds every class
    for (int d = 0; d < 10; ++d) s.x.push_back(noise(rng) + (d == s.label ? 2.0 : 0.0));
    s.x.push_back(5.0);  // constant: singular within-class scatter
    (i < 180 ? train : test).push_back(s);
  }
  TrainOptions o;
  o.starts = 2;
  o.max_evals = 20;
  TrainReport rep;
  auto m = Classifier::train(train, {"a", "b", "c"}, o, &rep);
  REQUIRE(m.ok());
  CHECK(rep.folds == 3);
  CHECK(rep.cv_error < 0.1);
  int right = 0;
  for (const auto& s : test) right += m->predict(s.x) == s.label;
  CHECK(right >= 57);  // of 60
  auto back = Classifier::deserialize(m->serialize());
  REQUIRE(back.ok());
  for (const auto& s : test) CHECK(back->predict(s.x) == m->predict(s.x));
  CHECK(back->c() == Approx(m->c()));
  // A class without samples, and a model of another version.
  CHECK_FALSE(Classifier::train(train, {"a", "b", "c", "d"}, o).ok());
  std::string text = m->serialize();
  text.replace(text.find("\"version\": 2"), 12, "\"version\": 7");
  auto old = Classifier::deserialize(text);
  REQUIRE_FALSE(old.ok());
  CHECK(old.status().code() == Status::Code::kNotSupported);
  CHECK(old.status().message().find("version 7") != std::string::npos);
  CHECK_FALSE(Classifier::deserialize("{\"format\": \"other\"}").ok());
}

TEST_CASE("hand-shape rules decide by priority", "[emotion][hands]") {
  const std::vector<HandRule> rules = {
      {"victory", "happy", 2}, {"fist", "angry", 1}, {"thumbs_up", "happy", 0}};
  CHECK(apply_hand_rules(rules, "fist", "victory") == std::optional<std::string>("happy"));
  CHECK(apply_hand_rules(rules, "fist", "") == std::optional<std::string>("angry"));
  CHECK(apply_hand_rules(rules, "fist", "thumbs_up") == std::optional<std::string>("angry"));
  CHECK_FALSE(apply_hand_rules(rules, "open_hand", "").has_value());
  CHECK(apply_hand_rules(default_hand_rules(), "", "thumbs_up") ==
        std::optional<std::string>("happy"));
  CHECK(hand_shape_of("open_hand", "fist") == HandShape::kClosed);
  CHECK(hand_shape_of("five", "") == HandShape::kOpen);
  CHECK(hand_shape_of("", "victory") == HandShape::kNone);
  CHECK(vote({1, 2, 2, 1}, 3) == 1);  // tie: the latest voted wins
  CHECK(vote({0, 2, 2}, 3) == 2);
  CHECK(vote({}, 3) == -1);
}

TEST_CASE("motion energy is zero for a still body and grows with the motion", "[emotion][body]") {
  std::vector<Body> still(31, t_pose()), moving = still, faster = still;
  for (int f = 0; f < 31; ++f) {
    moving[f].joints[kHandLeft].y += 0.01 * f;  // 0.3 m/s at 30 fps
    faster[f].joints[kHandLeft].y += 0.02 * f;
  }
  const double dt = 1.0 / 30;
  CHECK(motion_energy(still, 15, dt, 15) == Approx(0).margin(1e-12));
  const double e1 = motion_energy(moving, 15, dt, 15), e2 = motion_energy(faster, 15, dt, 15);
  // One joint of 19 at 0.3 m/s, over a 1.7 m body.
  CHECK(e1 == Approx(0.3 / 19 / 1.7).epsilon(1e-6));
  CHECK(e2 == Approx(2 * e1).epsilon(1e-6));
}

TEST_CASE("expressive frames are the high-energy ones", "[emotion][body]") {
  CHECK(select_expressive({1, 5, 2, 4}, 0.5) == std::vector<int>{1, 3});
  CHECK(select_expressive({1, 5, 2, 4}, 1.0).size() == 4);
}

TEST_CASE("Bandai Namco clips load by forward kinematics", "[emotion][data]") {
  if (!std::filesystem::exists(kBandai)) {
    WARN("skipped: " << kBandai << " is absent (../shared/data not installed)");
    return;
  }
  auto set = load_clips(kBandai);
  REQUIRE(set.ok());
  CHECK(set->clips.size() == 38);
  const Body& b = set->clips[0].frames[0];
  const double height =
      b.joints[kHead].y - std::min(b.joints[kAnkleLeft].y, b.joints[kAnkleRight].y);
  CHECK(height > 1.2);  // an adult standing, metres
  CHECK(height < 2.0);
  std::vector<std::string> contents;
  const auto s = clip_samples(set->clips[0], 0, &contents);
  CHECK_FALSE(s.empty());
  CHECK(s[0].x.size() == static_cast<std::size_t>(kFeatureCount));
}

TEST_CASE("hri eval emotion on the shared clips (nested CV)", "[.emotion_eval]") {
  if (!std::filesystem::exists(kBandai)) {
    WARN("skipped: " << kBandai << " is absent (../shared/data not installed)");
    return;
  }
  EvalArgs args;
  args.task = "emotion";
  args.data = kBandai;
  auto out = eval_emotion(args);
  REQUIRE(out.ok());
  std::string line = "emotion:";
  for (const auto& [k, v] : out->metrics) line += " " + k + "=" + v;
  WARN(out->report << line);
}

namespace {

// A synthetic person at 30 fps: "neutral" stands in a T-pose, "angry" swings the forearms fast,
// "happy" holds the hands above the head.
Body synthetic_body(const std::string& kind, double t) {
  Body b = t_pose();
  if (kind == "angry") {
    const double a = 0.25 * std::sin(2 * M_PI * 2.0 * t);
    b.joints[kHandLeft].y += a;
    b.joints[kWristLeft].y += a;
    b.joints[kHandRight].y -= a;
    b.joints[kWristRight].y -= a;
  } else if (kind == "happy") {
    for (Joint j : {kHandLeft, kWristLeft, kHandRight, kWristRight}) b.joints[j].y = 2.0;
  }
  return b;
}

Classifier synthetic_model() {
  const std::vector<std::string> classes = {"angry", "happy", "neutral"};
  const double dt = 1.0 / 30;
  std::vector<Sample> samples;
  for (int c = 0; c < 3; ++c) {
    std::vector<Body> seq;
    for (int f = 0; f < 90; ++f) seq.push_back(synthetic_body(classes[c], f * dt));
    for (int f = 15; f < 75; f += 6) {
      Sample s;
      s.x = frame_features(seq, f, dt, 15);
      s.label = c;
      s.group = f % 3;
      samples.push_back(s);
    }
  }
  auto m = Classifier::fit(samples, classes, 10, 1);
  REQUIRE(m.ok());
  return *m;
}

}  // namespace

TEST_CASE("the online stage classifies a stream, smooths and limits its rate", "[emotion][stage]") {
  EmotionStage stage(synthetic_model());
  const std::int64_t frame_us = 33'333;
  std::vector<StageEstimate> out;
  std::int64_t t = 1'000'000'000;
  auto play = [&](const std::string& kind, double seconds, const std::string& person = "p1") {
    for (int f = 0; f < static_cast<int>(seconds * 30); ++f, t += frame_us) {
      StageFrame fr{person, t, synthetic_body(kind, t / 1e6), "", ""};
      if (auto e = stage.push(fr)) out.push_back(*e);
    }
  };
  play("neutral", 6);
  REQUIRE_FALSE(out.empty());
  // Nothing before min_candidates candidates were decided (each waits window_s for its motion):
  // candidates at 0, 0.2 and 0.4 s, the last decided at 0.9 s.
  CHECK(out.front().at_us - 1'000'000'000 >= 900'000);
  CHECK(out.front().at_us - 1'000'000'000 < 900'000 + frame_us);
  for (std::size_t i = 1; i < out.size(); ++i) CHECK(out[i].at_us - out[i - 1].at_us >= 1'000'000);
  CHECK(out.back().label == "neutral");
  CHECK(out.back().decided_by == "svm");
  CHECK(out.back().scores.at("neutral") == Approx(1.0));
  CHECK(out.back().frames >= 1);
  // The state follows the body once the window holds the new behaviour.
  out.clear();
  play("angry", 6);
  REQUIRE_FALSE(out.empty());
  CHECK(out.front().label == "neutral");  // the window still holds the calm seconds
  CHECK(out.back().label == "angry");
  // A hand rule decides at once.
  out.clear();
  StageFrame v{"p1", t + 2'000'000, synthetic_body("neutral", 0), "victory", ""};
  t += 2'000'000;
  auto ruled = stage.push(v);
  REQUIRE(ruled.has_value());
  CHECK(ruled->label == "happy");
  CHECK(ruled->decided_by == "hand_rule");
  // An older frame is ignored; a second person has a state of their own.
  StageFrame old{"p1", t - 5'000'000, synthetic_body("neutral", 0), "", ""};
  CHECK_FALSE(stage.push(old).has_value());
  CHECK(stage.stale() == 1);
  play("happy", 4, "p2");
  REQUIRE_FALSE(out.empty());
  CHECK(out.back().person_id == "p2");
  CHECK(out.back().label == "happy");
}

TEST_CASE("the online stage decides a recorded clip as the offline rule does", "[emotion][stage]") {
  if (!std::filesystem::exists(kBandai)) {
    WARN("skipped: " << kBandai << " is absent (../shared/data not installed)");
    return;
  }
  auto set = load_clips(kBandai);
  REQUIRE(set.ok());
  // Fitted on every clip but the first of each class, tried on those held out.
  std::vector<Sample> train;
  std::vector<std::string> contents;
  std::set<int> held_labels;
  std::vector<const Clip*> held;
  for (std::size_t c = 0; c < set->clips.size(); ++c) {
    const Clip& clip = set->clips[c];
    if (held_labels.insert(clip.label).second) {
      held.push_back(&clip);
      continue;
    }
    for (auto& s : clip_samples(clip, static_cast<int>(c), &contents)) train.push_back(s);
  }
  auto model = Classifier::fit(train, emotion_classes(), 10, 1);
  REQUIRE(model.ok());
  REQUIRE(held.size() == 4);
  const SamplingOptions so;
  for (const Clip* clip : held) {
    // Offline: the candidates whose motion window the clip holds in full at its end, the more
    // expressive half of them, their vote.
    const double dt = clip->dt_s;
    const int n = static_cast<int>(clip->frames.size());
    const int step = static_cast<int>(std::lround(so.step_s / dt));
    const int half = static_cast<int>(std::lround(so.window_s / dt));
    std::vector<int> cand;
    std::vector<double> energy;
    // (The stage's test: the candidate's time plus window_s is not after the last frame's.)
    const auto us = [](double s) { return static_cast<std::int64_t>(std::llround(s * 1e6)); };
    for (int f = 0, k = 0; us(k * so.step_s) + us(so.window_s) <= us((n - 1) * dt);
         f += step, ++k) {
      cand.push_back(f);
      energy.push_back(motion_energy(clip->frames, f, dt, half));
    }
    std::vector<int> decisions;
    for (int k : select_expressive(energy, so.keep_fraction))
      decisions.push_back(model->predict(frame_features(clip->frames, cand[k], dt, half)));
    const int offline = vote(decisions, 4);
    // Online: frame by frame, one window over the whole clip, an estimate after every frame.
    StageOptions o;
    o.smooth_s = n * dt + 1;
    o.emit_every_s = 0;
    o.min_candidates = 1;
    EmotionStage stage(*model, o);
    std::optional<StageEstimate> last;
    for (int f = 0; f < n; ++f) {
      StageFrame fr{"p", us(f * dt), clip->frames[f], "", ""};
      if (auto e = stage.push(fr)) last = e;
    }
    REQUIRE(last.has_value());
    CHECK(stage.candidates() == static_cast<std::int64_t>(cand.size()));
    CHECK(last->frames == static_cast<int>(decisions.size()));
    CHECK(last->label == emotion_classes()[offline]);
  }
}
