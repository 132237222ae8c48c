// Attention (thesis 6.2.2): 6.1 with hand-computed numbers and the 45° rule, low confidences
// discarded, a scripted tracker stream through the real stage giving one stable attention.vector
// dated output − duration, bad samples refused and counted, a silent tracker ending its group;
// and the built-in head-pose estimate against the simulator's truth on a generated scene of head
// turns (seed 2 reports with the constants fitted on seed 1; the "[.fit]" case refits them).
#include "perception/pointing/attention.h"

#include <catch2/catch.hpp>
#include <cmath>
#include <fstream>
#include <random>
#include <thread>

#include "perception/presence.h"
#include "perception/source_kinds.h"
#include "perception/vision/face_tracker.h"
#include "tests/test_util.h"

using namespace hri;

namespace {

Vec3 unit(Vec3 v) { return (1.0 / norm(v)) * v; }
Vec3 vec(const Point3& p) { return {p.x, p.y, p.z}; }
Point3 pt(Vec3 v) { return {v.x, v.y, v.z}; }
constexpr double kPi = 3.14159265358979323846;

GazeSample sample(Vec3 head_dir, double c1, Vec3 gaze_dir, double c2) {
  GazeSample g;
  g.person_id = "person-1";
  g.tracker = "facelab";
  g.head_position = {2, 0, 1.6};
  g.eye_position = {1.93, 0, 1.62};
  g.head_direction = pt(head_dir);
  g.head_confidence = c1;
  g.gaze_direction = pt(gaze_dir);
  g.gaze_confidence = c2;
  g.delay_ms = 80;
  return g;
}

// Level with the head, so the 45° rule is a plain horizontal angle.
AttentionOptions level_tracker() {
  AttentionOptions o;
  o.tracker_position = Vec3{0, 0, 1.6};
  o.head_pose.enabled = false;
  return o;
}

Frame frame_at(std::int64_t t_us) {
  CameraModel cam;
  cam.width = 64;
  cam.height = 48;
  Frame f = blank_frame(cam);
  f.time_us = t_us;
  return f;
}

}  // namespace

TEST_CASE("6.1 combines head and gaze by their confidences while the head faces the tracker",
          "[attention]") {
  const AttentionOptions o = level_tracker();
  // Head straight at the tracker, gaze 45° to its left; c1 = 0.8, c2 = 0.2:
  // v = 0.8 (-1, 0, 0) + 0.2 (-0.70711, 0.70711, 0) = (-0.94142, 0.14142, 0),
  // normalised (-0.98891, 0.14856, 0), 8.543° from the head.
  auto a = combine_head_gaze(sample({-1, 0, 0}, 0.8, unit({-1, 1, 0}), 0.2), {0, 0, 1.6}, o);
  REQUIRE(a);
  CHECK(a->gaze_used);
  CHECK(a->direction.x == Approx(-0.98891).margin(1e-4));
  CHECK(a->direction.y == Approx(0.14856).margin(1e-4));
  CHECK(a->direction.z == Approx(0).margin(1e-9));
  CHECK(angle_deg(a->direction, {-1, 0, 0}) == Approx(8.543).margin(0.01));
  CHECK(a->origin.x == Approx(1.93));  // the eyes, not the head centre
  // Equal confidences: the bisector.
  a = combine_head_gaze(sample({-1, 0, 0}, 0.5, {0, 1, 0}, 0.5), {0, 0, 1.6}, o);
  REQUIRE(a);
  CHECK(angle_deg(a->direction, unit({-1, 1, 0})) == Approx(0).margin(1e-6));
}

TEST_CASE("Beyond 45 degrees from the tracker the head alone is the attention", "[attention]") {
  const AttentionOptions o = level_tracker();
  const Vec3 gaze = unit({-1, -0.3, 0});
  auto turned = [](double deg) {  // the head turned `deg` to the left of facing the tracker
    const double r = deg * kPi / 180;
    return Vec3{-std::cos(r), std::sin(r), 0};
  };
  auto at44 = combine_head_gaze(sample(turned(44), 0.6, gaze, 0.9), {0, 0, 1.6}, o);
  auto at46 = combine_head_gaze(sample(turned(46), 0.6, gaze, 0.9), {0, 0, 1.6}, o);
  REQUIRE(at44);
  REQUIRE(at46);
  CHECK(at44->gaze_used);
  CHECK(angle_deg(at44->direction, turned(44)) > 20);  // pulled towards the gaze
  CHECK_FALSE(at46->gaze_used);
  CHECK(angle_deg(at46->direction, turned(46)) == Approx(0).margin(1e-6));
  CHECK(at46->confidence == Approx(0.6));
  // A head turned 90° with a confident gaze: still the head (the gaze is ignored).
  auto side = combine_head_gaze(sample({0, 1, 0}, 0.7, {-1, 0, 0}, 1.0), {0, 0, 1.6}, o);
  REQUIRE(side);
  CHECK(angle_deg(side->direction, {0, 1, 0}) == Approx(0).margin(1e-6));
  // Without a tracker position the frame's camera centre is the tracker (stage test below).
}

TEST_CASE("Samples with both confidences under the minimum are discarded", "[attention]") {
  const AttentionOptions o = level_tracker();  // min_confidence 0.2
  CHECK_FALSE(combine_head_gaze(sample({-1, 0, 0}, 0.1, {-1, 0.2, 0}, 0.15), {0, 0, 1.6}, o));
  // One confident estimate is enough while frontal: 6.1 weights 1/6 and 5/6.
  auto a = combine_head_gaze(sample({-1, 0, 0}, 0.1, {0, 1, 0}, 0.5), {0, 0, 1.6}, o);
  REQUIRE(a);
  CHECK(a->direction.y / -a->direction.x == Approx(5.0));
  // Turned away, the gaze is ignored and a head of confidence 0.1 is not enough.
  CHECK_FALSE(combine_head_gaze(sample({0, 1, 0}, 0.1, {-1, 0, 0}, 0.9), {0, 0, 1.6}, o));
  // Only a gaze direction (head not reported): the gaze alone.
  a = combine_head_gaze(sample({0, 0, 0}, 0, {-1, 0.1, 0}, 0.6), {0, 0, 1.6}, o);
  REQUIRE(a);
  CHECK(angle_deg(a->direction, {-1, 0.1, 0}) == Approx(0).margin(1e-6));

  // Through the stage: counted as discarded, and they give no vector.
  auto stage = AttentionStage::create(o);
  REQUIRE(stage.ok());
  for (int i = 0; i < 60; ++i)
    REQUIRE(
        (*stage)->observe_gaze(sample({-1, 0, 0}, 0.1, {-1, 0, 0}, 0.1), 1000000 + i * 33333).ok());
  CHECK((*stage)->process(frame_at(3000000), {}).empty());
  CHECK((*stage)->flush(3000000).empty());
  CHECK((*stage)->stats().gaze_discarded == 60);
}

TEST_CASE("A scripted tracker stream gives one stable attention.vector dated output - duration",
          "[attention]") {
  auto stage = AttentionStage::create(level_tracker());
  REQUIRE(stage.ok());
  const std::int64_t t0 = 1700000000000000;
  auto t = [&](int i) { return t0 + i * 33333; };  // 30 Hz occurrence times (output − delay)
  std::mt19937_64 rng(7);
  std::normal_distribution<double> tremor(0, 0.004);  // ~0.25°
  const Vec3 a{-1, 0.3, -0.1}, b{-1, -0.4, -0.1};     // b is ~38° from a
  for (int i = 0; i < 46; ++i) {
    const Vec3 d = unit(a) + Vec3{0, tremor(rng), tremor(rng)};
    REQUIRE((*stage)->observe_gaze(sample(d, 0.9, d, 0.6), t(i)).ok());
  }
  for (int i = 46; i < 60; ++i)  // 0.43 s at b: too short to be a group of its own
    REQUIRE((*stage)->observe_gaze(sample(b, 0.9, b, 0.6), t(i)).ok());
  auto events = (*stage)->process(frame_at(t(60)), {});
  auto flushed = (*stage)->flush(t(60));
  CHECK(flushed.empty());
  REQUIRE(events.size() == 1);
  const Event& e = events[0];
  CHECK(e.type == kAttentionVector);
  const auto v = e.payload.get<AttentionVector>();
  CHECK(v.source == "gaze_tracker");
  CHECK(v.person_id == "person-1");
  CHECK(angle_deg(vec(v.direction), a) < 1.0);
  CHECK(vec(v.origin).x == Approx(1.93));
  // The median of 5 lags by two samples: b's first two filtered vectors still read a, the third
  // ends the group. So the group runs t(0) .. t(47) and is output at t(48).
  CHECK(v.output_at == t(48));
  CHECK(v.duration_s == Approx((t(47) - t(0)) * 1e-6));
  CHECK(e.occurred_at == v.output_at - std::llround(v.duration_s * 1e6));
  CHECK(e.occurred_at == t(0) + (t(48) - t(47)));
  CHECK(v.quality > 0.6);  // 5.5: 0.8 · 1.53/2 + 0.2 · min(MIN_v / v, 1)
  CHECK(v.quality <= 1.0);
  CHECK((*stage)->stats().gaze_samples == 60);
}

TEST_CASE("A tracker that falls silent ends its group at the last sample", "[attention]") {
  AttentionOptions o = level_tracker();
  o.tracker_timeout_s = 0.2;
  auto stage = AttentionStage::create(o);
  REQUIRE(stage.ok());
  const std::int64_t t0 = 1700000000000000;
  for (int i = 0; i < 40; ++i)  // 1.3 s
    REQUIRE((*stage)->observe_gaze(sample({-1, 0, 0}, 0.9, {-1, 0, 0}, 0.9), t0 + i * 33333).ok());
  CHECK((*stage)->process(frame_at(t0 + 40 * 33333), {}).empty());  // still open
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  auto events = (*stage)->process(frame_at(t0 + 50 * 33333), {});
  REQUIRE(events.size() == 1);
  const auto v = events[0].payload.get<AttentionVector>();
  CHECK(v.output_at == t0 + 39 * 33333);
  CHECK(events[0].occurred_at == t0);
}

TEST_CASE("Bad gaze samples are refused by the attention stage and counted", "[attention]") {
  auto stage = AttentionStage::create(level_tracker());
  REQUIRE(stage.ok());
  GazeSample zero = sample({0, 0, 0}, 0.9, {0, 0, 0}, 0.9);
  Status s = (*stage)->observe_gaze(zero, 1);
  CHECK(s.code() == Status::Code::kInvalidArgument);
  CHECK_THAT(s.message(), Catch::Contains("zero vectors"));
  GazeSample out_of_range = sample({-1, 0, 0}, 1.2, {-1, 0, 0}, 0.9);
  s = (*stage)->observe_gaze(out_of_range, 1);
  CHECK_THAT(s.message(), Catch::Contains("head_confidence"));
  GazeSample nobody = sample({-1, 0, 0}, 0.9, {-1, 0, 0}, 0.9);
  nobody.person_id.clear();
  CHECK_FALSE((*stage)->observe_gaze(nobody, 1).ok());
  CHECK((*stage)->stats().gaze_refused == 3);
  CHECK((*stage)->stats().gaze_samples == 0);
  // Samples older than the person's last one are late, not reordered into the past.
  REQUIRE((*stage)->observe_gaze(sample({-1, 0, 0}, 0.9, {-1, 0, 0}, 0.9), 2000000).ok());
  (void)(*stage)->process(frame_at(2000000), {});
  REQUIRE((*stage)->observe_gaze(sample({-1, 0, 0}, 0.9, {-1, 0, 0}, 0.9), 1000000).ok());
  (void)(*stage)->process(frame_at(2100000), {});
  CHECK((*stage)->stats().gaze_late == 1);
}

TEST_CASE("Options that make no sense are refused", "[attention]") {
  AttentionOptions o;
  o.min_confidence = 1.5;
  CHECK_FALSE(AttentionStage::create(o).ok());
  o = {};
  o.stability.group_deg = 0;
  CHECK_FALSE(AttentionStage::create(o).ok());
  CHECK(AttentionStage::create().ok());
}

// --- The built-in head-pose estimate on the simulator ------------------------------------------

namespace {

// A generated scene: one person at seeded spots turning their head to seeded yaw / pitch (and
// looking at the camera between), so the fitting seed and the report seed differ in poses too.
nlohmann::json head_scene(std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> yaw(-70, 70), pitch(-20, 30), x(1.6, 3.2), y(-0.5, 0.5);
  nlohmann::json script = nlohmann::json::array();
  for (int leg = 0; leg < 3; ++leg) {
    script.push_back({{"action", "walk_to"}, {"x", x(rng)}, {"y", y(rng)}});
    for (int i = 0; i < 6; ++i)
      script.push_back({{"action", "turn_head"},
                        {"yaw_deg", std::round(yaw(rng))},
                        {"pitch_deg", std::round(pitch(rng))},
                        {"duration_s", 1.2}});
    script.push_back({{"action", "look_at"}, {"target", "camera"}, {"duration_s", 1.5}});
  }
  return {{"format", "hri-scenario/1"},
          {"name", "head_turns_" + std::to_string(seed)},
          {"duration_s", 40},
          {"start_time_us", 1700000000000000},
          {"people", {{{"id", "ann"}, {"start", {{"x", 2.4}, {"y", 0.0}, {"facing_deg", 180}}}}}},
          {"script", script}};
}

struct HeadRow {
  double raw_yaw, raw_pitch, sight_yaw, sight_pitch;  // the estimate's, before gains
  double truth_yaw, truth_pitch;                      // absolute, degrees
  double error_deg;                                   // estimate vs the truth gaze direction
};

struct HeadRun {
  int visible = 0;    // frames where the truth shows the person in the image
  int estimated = 0;  // of which with an estimate
  std::vector<HeadRow> rows;
  std::vector<AttentionVector> vectors;
  std::vector<std::pair<std::int64_t, Vec3>> truth;  // frame time, truth gaze direction
  // Mean angle between each vector and the mean truth direction over its span.
  double vector_error() const {
    double s = 0;
    int n = 0;
    for (const auto& v : vectors) {
      const std::int64_t from = v.output_at - std::llround(v.duration_s * 1e6);
      Vec3 sum;
      for (const auto& [t, d] : truth)
        if (t >= from && t <= v.output_at) sum = sum + d;
      if (norm(sum) == 0) continue;
      s += angle_deg(vec(v.direction), sum);
      ++n;
    }
    return n ? s / n : 0;
  }
  double mean_error() const {
    double s = 0;
    for (const auto& r : rows) s += r.error_deg;
    return rows.empty() ? 0 : s / rows.size();
  }
  double share() const { return visible ? static_cast<double>(estimated) / visible : 0; }
};

double wrap(double a) {
  while (a > 180) a -= 360;
  while (a <= -180) a += 360;
  return a;
}

HeadRun run_head_scene(std::uint64_t seed, const AttentionOptions& ao) {
  test::TempDir dir;
  const std::string path = dir.file("head_turns.json");
  std::ofstream(path) << head_scene(seed).dump(1);
  SourceOptions so;
  so.realtime = false;
  so.fast_speech = true;
  so.seed = seed;
  auto src = open_sim_source(path, so);
  REQUIRE(src.ok());
  auto faces = FaceTracker::create();
  REQUIRE(faces.ok());
  PresenceOptions po;
  po.id_seed = seed;
  PresenceTracker presence(po);
  auto stage = AttentionStage::create(ao);
  REQUIRE(stage.ok());
  HeadRun run;
  std::int64_t last = 0;
  for (;;) {
    auto f = (*src)->next(std::chrono::milliseconds(1000));
    if (!f.ok()) break;
    last = (*f)->time_us;
    auto obs = (*faces)->process(**f);
    REQUIRE(obs.ok());
    (void)presence.update(**f, *obs);
    for (const Event& e : (*stage)->process(**f, presence.people()))
      run.vectors.push_back(e.payload.get<AttentionVector>());
    const auto truth = nlohmann::json::parse((*f)->truth_json);
    const auto& p = truth["people"][0];
    if (!p.value("visible", false) || !p.contains("head")) continue;
    ++run.visible;
    {
      const auto& g = p["gaze"]["direction"];
      run.truth.emplace_back(last,
                             Vec3{g[0].get<double>(), g[1].get<double>(), g[2].get<double>()});
    }
    const auto& hp = (*stage)->last_head_poses();
    if (hp.empty()) continue;
    ++run.estimated;
    const HeadPoseEstimate& h = hp.begin()->second;
    const auto& g = p["gaze"]["direction"];
    const Vec3 truth_dir{g[0].get<double>(), g[1].get<double>(), g[2].get<double>()};
    run.rows.push_back({h.raw_yaw_deg, h.raw_pitch_deg, h.sight_yaw_deg, h.sight_pitch_deg,
                        p["head"]["yaw_deg"].get<double>(), p["head"]["pitch_deg"].get<double>(),
                        angle_deg(h.direction, truth_dir)});
  }
  for (const Event& e : (*stage)->flush(last))
    run.vectors.push_back(e.payload.get<AttentionVector>());
  return run;
}

}  // namespace

TEST_CASE("The built-in head pose follows the simulator's head turns (seed 2, report)",
          "[attention][sim]") {
  const HeadRun run = run_head_scene(2, AttentionOptions{});
  // The share of frames with a frontal-ish truth face (within 45° of the camera) that got one.
  double frontal_err = 0;
  int frontal = 0;
  for (const auto& r : run.rows)
    if (std::abs(wrap(r.truth_yaw - r.sight_yaw)) < 45) {
      frontal_err += r.error_deg;
      ++frontal;
    }
  std::printf(
      "attention head_pose (seed 2, report): frames_visible=%d estimated=%d share=%.3f "
      "mean_err=%.1f deg frontal_mean_err=%.1f deg over %d vectors=%zu vector_err=%.1f deg\n",
      run.visible, run.estimated, run.share(), run.mean_error(),
      frontal ? frontal_err / frontal : 0.0, frontal, run.vectors.size(), run.vector_error());
  CHECK(run.share() > 0.5);
  CHECK(run.mean_error() < 20);
  CHECK(run.vectors.size() >= 12);  // of 21 holds (18 turns, 3 looks at the camera)
  CHECK(run.vector_error() < 15);
  for (const auto& v : run.vectors) {
    CHECK(v.source == "head_pose");
    CHECK(v.duration_s >= 1.0);
  }
}

TEST_CASE("Fit the head-pose gains on seed 1", "[.fit]") {
  AttentionOptions o;
  o.head_pose.yaw_gain = 1;
  o.head_pose.pitch_gain = 1;
  o.head_pose.pitch_offset_deg = 0;
  const HeadRun run = run_head_scene(1, o);
  // yaw: truth_rel = g · raw (through the origin); pitch: truth − sight = g · raw + offset.
  double sxy = 0, sxx = 0, n = 0, px = 0, py = 0, pxx = 0, pxy = 0;
  for (const auto& r : run.rows) {
    const double rel = wrap(r.truth_yaw - r.sight_yaw);
    sxy += r.raw_yaw * rel;
    sxx += r.raw_yaw * r.raw_yaw;
    const double dp = r.truth_pitch - r.sight_pitch;
    px += r.raw_pitch;
    py += dp;
    pxx += r.raw_pitch * r.raw_pitch;
    pxy += r.raw_pitch * dp;
    ++n;
  }
  REQUIRE(n > 10);
  const double yaw_gain = sxy / sxx;
  const double pg = (n * pxy - px * py) / (n * pxx - px * px);
  const double off = (py - pg * px) / n;
  std::printf(
      "attention head_pose fit (seed 1): rows=%.0f share=%.3f mean_err(gains 1)=%.1f deg "
      "yaw_gain=%.3f pitch_gain=%.3f pitch_offset_deg=%.2f\n",
      n, run.share(), run.mean_error(), yaw_gain, pg, off);
  o.head_pose.yaw_gain = yaw_gain;
  o.head_pose.pitch_gain = pg;
  o.head_pose.pitch_offset_deg = off;
  const HeadRun fitted = run_head_scene(1, o);
  std::printf(
      "attention head_pose (seed 1, fitted): share=%.3f mean_err=%.1f deg vectors=%zu "
      "vector_err=%.1f deg\n",
      fitted.share(), fitted.mean_error(), fitted.vectors.size(), fitted.vector_error());
}
