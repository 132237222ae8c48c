// Hand postures by chamfer matching (thesis 4.4): the building blocks against their definitions,
// synthetic shapes through the pipeline, the recogniser's rules, bad input, and real NTU frames.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <map>
#include <random>
#include <vector>

#include "perception/hands/hand_depth.h"
#include "perception/hands/postures.h"
#include "perception/vision/ntu_dataset.h"

using namespace hri;

namespace {

constexpr int kW = kPostureWidth, kH = kPostureHeight;

// Equation 4.22 literally: iterate the 3x3 min until nothing changes.
std::vector<std::uint32_t> dt_by_definition(const std::vector<std::uint8_t>& e, int w, int h) {
  const std::uint32_t inf = 1u << 30;
  std::vector<std::uint32_t> v(e.size());
  for (std::size_t i = 0; i < e.size(); ++i) v[i] = e[i] ? 0 : inf;
  for (bool changed = true; changed;) {
    changed = false;
    std::vector<std::uint32_t> n = v;
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const int xx = x + dx, yy = y + dy;
            if ((dx == 0 && dy == 0) || xx < 0 || yy < 0 || xx >= w || yy >= h) continue;
            const std::uint32_t c = v[yy * w + xx] + (dx && dy ? 4 : 3);
            if (c < n[y * w + x]) {
              n[y * w + x] = c;
              changed = true;
            }
          }
    v = n;
  }
  return v;
}

// A 0/1 mask of a filled rectangle (width a, height b pixels) rotated by deg about the centre of
// a w x h image.
std::vector<std::uint8_t> rotated_rect(int w, int h, double a, double b, double deg, double cx = -1,
                                       double cy = -1) {
  if (cx < 0) cx = w / 2.0;
  if (cy < 0) cy = h / 2.0;
  const double t = deg * M_PI / 180, c = std::cos(t), s = std::sin(t);
  std::vector<std::uint8_t> m(static_cast<std::size_t>(w) * h, 0);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double dx = x - cx, dy = y - cy;
      const double u = c * dx + s * dy, v = -s * dx + c * dy;
      if (std::abs(u) <= a / 2 && std::abs(v) <= b / 2) m[y * w + x] = 1;
    }
  return m;
}

std::vector<std::uint8_t> rect_edges(int x0, int y0, int x1, int y1) {
  std::vector<std::uint8_t> e(kW * kH, 0);
  for (int x = x0; x <= x1; ++x) e[y0 * kW + x] = e[y1 * kW + x] = 1;
  for (int y = y0; y <= y1; ++y) e[y * kW + x0] = e[y * kW + x1] = 1;
  return e;
}

// A hand-like shape: a palm disc (r 5 cm) with n finger bars (to 9 cm above its centre) pointing
// up, drawn into a depth frame at depth z (metres) around pixel (u0, v0); an optional forearm bar
// going down out of the window.
Frame hand_frame(int fingers, bool forearm, double z = 0.9, int u0 = 320, int v0 = 240,
                 double tilt_deg = 0) {
  Frame f = blank_frame(CameraModel{});
  const std::uint16_t hand_mm = static_cast<std::uint16_t>(z * 1000);
  const double px = 525.0 / z;  // pixels per metre
  const double t = tilt_deg * M_PI / 180, c = std::cos(t), s = std::sin(t);
  for (int v = 0; v < f.height(); ++v)
    for (int u = 0; u < f.width(); ++u) {
      // Shape coordinates (metres), y up, rotated by the tilt.
      const double X = (u - u0) / px, Y = -(v - v0) / px;
      const double x = c * X - s * Y, y = s * X + c * Y;
      bool in = x * x + y * y <= 0.05 * 0.05;  // palm
      for (int k = 0; k < fingers; ++k) {
        const double fx = -0.03 + 0.02 * k;
        if (std::abs(x - fx) <= 0.006 && y >= 0 && y <= 0.09) in = true;
      }
      if (forearm && std::abs(x) <= 0.03 && y <= 0 && y >= -0.40) in = true;
      if (in)
        f.depth_mm[static_cast<std::size_t>(v) * f.width() + u] = hand_mm;
      else
        f.depth_mm[static_cast<std::size_t>(v) * f.width() + u] = 2500;  // the wall
    }
  return f;
}

}  // namespace

TEST_CASE("3-4 distance transform equals the iterated definition 4.22", "[postures]") {
  std::vector<std::uint8_t> e(kW * kH, 0);
  e[10 * kW + 10] = 1;
  std::vector<std::uint16_t> dt = distance_transform_34(e, kW, kH);
  // Hand-computed values around one edge pixel at (10, 10).
  CHECK(dt[10 * kW + 10] == 0);
  CHECK(dt[10 * kW + 11] == 3);
  CHECK(dt[11 * kW + 11] == 4);
  CHECK(dt[10 * kW + 13] == 9);   // three steps right
  CHECK(dt[12 * kW + 13] == 11);  // two diagonal + one straight: 4 + 4 + 3
  CHECK(dt[0] == 40);             // (0,0): 10 diagonal steps

  std::mt19937 rng(7);
  for (int trial = 0; trial < 3; ++trial) {
    std::vector<std::uint8_t> r(kW * kH, 0);
    for (int k = 0; k < 25; ++k) r[rng() % r.size()] = 1;
    const std::vector<std::uint16_t> fast = distance_transform_34(r, kW, kH);
    const std::vector<std::uint32_t> slow = dt_by_definition(r, kW, kH);
    REQUIRE(fast.size() == slow.size());
    int diff = 0;
    for (std::size_t i = 0; i < fast.size(); ++i) diff += fast[i] != slow[i];
    CHECK(diff == 0);
  }
  std::vector<std::uint8_t> none(kW * kH, 0);
  CHECK(distance_transform_34(none, kW, kH)[500] == kDtInfinity);
}

TEST_CASE("bilateral chamfer is zero on itself, symmetric, and grows with displacement",
          "[postures]") {
  const auto a = rect_edges(20, 20, 70, 100);
  const auto b = rect_edges(24, 20, 74, 100);  // shifted 4 px
  const auto c = rect_edges(40, 30, 60, 60);
  CHECK(bilateral_chamfer(a, a, kW, kH) == 0.0);
  CHECK(bilateral_chamfer(a, b, kW, kH) == Approx(bilateral_chamfer(b, a, kW, kH)));
  CHECK(bilateral_chamfer(a, b, kW, kH) > 0.0);
  CHECK(bilateral_chamfer(a, c, kW, kH) > bilateral_chamfer(a, b, kW, kH));
  // 4.23 by hand: a straight edge 2 px (DT 6 → 2 px) from every edge pixel of the other.
  std::vector<std::uint8_t> l1(kW * kH, 0), l2(kW * kH, 0);
  for (int y = 0; y < kH; ++y) {
    l1[y * kW + 30] = 1;
    l2[y * kW + 32] = 1;
  }
  CHECK(chamfer_rms(l1, distance_transform_34(l2, kW, kH)) == Approx(2.0));
}

TEST_CASE("EM recovers two known Gaussians", "[postures]") {
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0, 1);
  std::vector<double> xy;
  for (int i = 0; i < 3000; ++i) {  // 3000 at (100, 50) σ=(8, 4); 1500 at (60, 120) σ=(5, 10)
    xy.push_back(100 + 8 * n(rng));
    xy.push_back(50 + 4 * n(rng));
  }
  for (int i = 0; i < 1500; ++i) {
    xy.push_back(60 + 5 * n(rng));
    xy.push_back(120 + 10 * n(rng));
  }
  Result<TwoGaussianFit> f = fit_two_gaussians(xy, 200, 1e-4);
  REQUIRE(f.ok());
  CHECK(f->converged);
  const int a = f->g[0].mean[0] > f->g[1].mean[0] ? 0 : 1, b = 1 - a;
  CHECK(f->g[a].mean[0] == Approx(100).margin(0.6));
  CHECK(f->g[a].mean[1] == Approx(50).margin(0.6));
  CHECK(f->g[b].mean[0] == Approx(60).margin(0.6));
  CHECK(f->g[b].mean[1] == Approx(120).margin(0.8));
  CHECK(f->g[a].weight == Approx(2.0 / 3).margin(0.02));
  CHECK(std::sqrt(f->g[a].cov[0]) == Approx(8).margin(0.5));
  CHECK(std::sqrt(f->g[b].cov[2]) == Approx(10).margin(0.6));
  CHECK(std::abs(f->g[a].cov[1]) < 5);

  CHECK_FALSE(fit_two_gaussians({1, 1, 2, 2}).ok());                    // too few points
  CHECK_FALSE(fit_two_gaussians({0, 0, 1, 1, 2, 2, 3, 3, 4, 4}).ok());  // collinear
}

TEST_CASE("PCA elongation separates a hand-sized blob from a hand with forearm", "[postures]") {
  const int w = 200, h = 200;
  Result<PrincipalAxes> square = principal_axes(rotated_rect(w, h, 60, 70, 0), w, h);
  Result<PrincipalAxes> bar = principal_axes(rotated_rect(w, h, 40, 160, 30), w, h);
  REQUIRE(square.ok());
  REQUIRE(bar.ok());
  const PostureOptions o;
  CHECK(square->elongation() < o.elongation_ratio);
  CHECK(bar->elongation() > o.elongation_ratio);
  CHECK(bar->elongation() == Approx(16.0).epsilon(0.05));  // (160/40)^2 for a uniform rectangle
  // The long side of the bar is 30° from vertical (rotated from y by 30° towards -x on screen).
  CHECK(std::abs(std::abs(bar->angle_deg) - 60) < 1.0);
  CHECK_FALSE(principal_axes(std::vector<std::uint8_t>(w * h, 0), w, h).ok());
}

TEST_CASE("rectification turns a slanted shape upright or level at ±45°", "[postures]") {
  const int w = 200, h = 200;
  PostureOptions o;
  o.elongation_ratio = 1e9;  // no forearm removal here
  for (double deg : {0.0, 20.0, -30.0, 40.0}) {
    // An upright 30x90 bar rotated by deg: stays within 45° of vertical.
    Result<PostureShapeResult> r =
        posture_shape_from_mask(rotated_rect(w, h, 30, 90, deg), w, h, o);
    REQUIRE(r.ok());
    REQUIRE(r->found);
    CHECK(r->shape.vertical);
    // After rectification the shape's own axes are the image's: recompute from the edges' fill.
    std::vector<std::uint8_t> e = r->shape.edges;
    Result<PrincipalAxes> ax = principal_axes(e, kW, kH);
    REQUIRE(ax.ok());
    CHECK(std::abs(std::abs(ax->angle_deg) - 90) < 3.0);
  }
  for (double deg : {60.0, 80.0, -70.0}) {  // more than 45° from vertical: becomes horizontal
    Result<PostureShapeResult> r =
        posture_shape_from_mask(rotated_rect(w, h, 30, 90, deg), w, h, o);
    REQUIRE(r.ok());
    REQUIRE(r->found);
    CHECK_FALSE(r->shape.vertical);
    Result<PrincipalAxes> ax = principal_axes(r->shape.edges, kW, kH);
    REQUIRE(ax.ok());
    CHECK(std::abs(ax->angle_deg) < 3.0);
  }
}

TEST_CASE("the forearm is removed and the hand kept (the part away from where the arm enters)",
          "[postures]") {
  const Frame with = hand_frame(4, true), without = hand_frame(4, false);
  const HandObservation at{320, 240, 0.9};
  Result<PostureShapeResult> a = extract_posture_shape(with, at);
  Result<PostureShapeResult> b = extract_posture_shape(without, at);
  REQUIRE(a.ok());
  REQUIRE(b.ok());
  REQUIRE(a->found);
  REQUIRE(b->found);
  CHECK(a->shape.forearm_removed);
  CHECK_FALSE(b->shape.forearm_removed);
  // With the forearm cut, the shape is close to the hand alone; keeping the forearm is not.
  const double removed = bilateral_chamfer(a->shape.edges, b->shape.edges, kW, kH);
  PostureOptions keep;
  keep.elongation_ratio = 1e9;
  Result<PostureShapeResult> k = extract_posture_shape(with, at, keep);
  REQUIRE(k.ok());
  const double kept = bilateral_chamfer(k->shape.edges, b->shape.edges, kW, kH);
  INFO("chamfer to the hand alone: forearm removed " << removed << ", kept " << kept);
  CHECK(removed < kept);
}

TEST_CASE("templates: JSON round trip, wrong sizes refused, person overrides generic",
          "[postures]") {
  PostureTemplate t{"five", "a", "alice", rect_edges(10, 10, 80, 120)};
  const nlohmann::json j = to_json(t);
  CHECK(j["edges"].get<std::string>().size() == 2048);
  Result<PostureTemplate> back = posture_template_from_json(j);
  REQUIRE(back.ok());
  CHECK(back->edges == t.edges);
  CHECK(back->name == "five");
  CHECK(back->owner == "alice");
  nlohmann::json bad = j;
  bad["edges"] = "AAAA";
  CHECK_FALSE(posture_template_from_json(bad).ok());
  bad = j;
  bad["width"] = 64;
  CHECK_FALSE(posture_template_from_json(bad).ok());
  Result<std::vector<PostureTemplate>> set =
      parse_posture_templates(posture_templates_to_json({t, t}), "bob");
  REQUIRE(set.ok());
  REQUIRE(set->size() == 2);
  CHECK((*set)[1].owner == "bob");
  CHECK_FALSE(parse_posture_templates("{not json", "").ok());

  PostureRecognizer rec;
  PostureTemplate small{"one", "", kGenericOwner, std::vector<std::uint8_t>(100, 0)};
  Status s = rec.set_templates({small});
  CHECK(s.code() == Status::Code::kInvalidArgument);
  CHECK(s.message().find("one") != std::string::npos);
  CHECK(rec.set_templates({PostureTemplate{"", "", kGenericOwner, t.edges}}).code() ==
        Status::Code::kInvalidArgument);

  // Generic "wide" and "narrow"; alice has her own "narrow" that looks like the wide box.
  const auto wide = rect_edges(5, 30, 90, 100), narrow = rect_edges(35, 5, 60, 122);
  REQUIRE(rec.set_templates({{"wide", "", kGenericOwner, wide},
                             {"narrow", "", kGenericOwner, narrow},
                             {"narrow", "", "alice", wide}})
              .ok());
  PostureShape q;
  q.edges = wide;
  Result<PostureResult> g = rec.recognize_shape(q);
  REQUIRE(g.ok());
  CHECK(g->name == "wide");
  CHECK(g->owner == kGenericOwner);
  CHECK(g->scores.size() == 2);
  CHECK(g->scores[0].prs == 1.0);
  CHECK(g->scores[1].prs < 1.0);
  rec.set_person("alice");
  Result<PostureResult> al = rec.recognize_shape(q);
  REQUIRE(al.ok());
  CHECK(al->scores.size() == 2);  // her narrow replaces the generic narrow
  bool has_alice = false;
  for (const PostureScore& sc : al->scores) has_alice |= sc.owner == "alice";
  CHECK(has_alice);
  // Her own template wins a near tie against a generic one (own_preference): a query a little
  // closer to the generic "wide" than to her "stop" is hers, and the generic one's with the
  // preference off.
  const auto hers = rect_edges(9, 34, 86, 96), query = rect_edges(7, 32, 88, 99);
  q.edges = query;
  for (double preference : {1.0, PostureOptions{}.own_preference}) {
    PostureOptions o;
    o.own_preference = preference;
    PostureRecognizer r2(o);
    REQUIRE(
        r2.set_templates({{"wide", "", kGenericOwner, wide}, {"stop", "", "alice", hers}}).ok());
    r2.set_person("alice");
    Result<PostureResult> got = r2.recognize_shape(q);
    REQUIRE(got.ok());
    INFO("preference " << preference << ": " << got->scores[0].name << " " << got->scores[0].score
                       << ", " << got->scores[1].name << " " << got->scores[1].score);
    CHECK(got->name == (preference == 1.0 ? "wide" : "stop"));
  }
  // A generic template that fits clearly better still wins for her.
  q.edges = wide;
  PostureRecognizer r3;
  REQUIRE(r3.set_templates({{"wide", "", kGenericOwner, wide},
                            {"stop", "", "alice", rect_edges(20, 45, 60, 70)}})
              .ok());
  r3.set_person("alice");
  Result<PostureResult> clear = r3.recognize_shape(q);
  REQUIRE(clear.ok());
  CHECK(clear->name == "wide");
}

TEST_CASE("stability: a posture is stable after stable_frames equal results", "[postures]") {
  PostureOptions o;
  o.stable_frames = 4;
  PostureRecognizer rec(o);
  const auto a = rect_edges(5, 30, 90, 100), b = rect_edges(35, 5, 60, 122);
  REQUIRE(rec.set_templates({{"a", "", kGenericOwner, a}, {"b", "", kGenericOwner, b}}).ok());
  PostureShape qa, qb;
  qa.edges = a;
  qb.edges = b;
  for (int i = 1; i <= 3; ++i) {
    auto r = rec.recognize_shape(qa);
    REQUIRE(r.ok());
    CHECK(r->stable_frames == i);
    CHECK_FALSE(r->stable);
  }
  CHECK(rec.recognize_shape(qa)->stable);
  CHECK(rec.recognize_shape(qa)->stable);
  auto switched = rec.recognize_shape(qb);
  CHECK(switched->name == "b");
  CHECK(switched->stable_frames == 1);
  CHECK_FALSE(switched->stable);
  rec.reset();
  CHECK(rec.recognize_shape(qb)->stable_frames == 1);
  // A frame with no hand resets the count too.
  Frame empty = blank_frame(CameraModel{});
  auto none = rec.recognize(empty, {320, 240, 1.0});
  REQUIRE(none.ok());
  CHECK_FALSE(none->hand_found);
  CHECK(rec.recognize_shape(qb)->stable_frames == 1);
}

TEST_CASE("bad input gives an error or no hand, never a crash", "[postures]") {
  PostureRecognizer rec;
  CHECK_FALSE(rec.recognize(hand_frame(4, false), {320, 240, 0.9}).ok());  // no templates yet
  REQUIRE(rec.set_templates({{"x", "", kGenericOwner, rect_edges(5, 5, 90, 120)}}).ok());

  Frame no_depth = blank_frame(CameraModel{});
  no_depth.depth_mm.clear();
  Result<PostureResult> r = rec.recognize(no_depth, {320, 240, 1.0});
  CHECK(r.status().code() == Status::Code::kInvalidArgument);

  const Frame f = hand_frame(4, false);
  for (HandObservation bad : {HandObservation{-1, 240, 0.9}, HandObservation{640, 240, 0.9},
                              HandObservation{320, 480, 0.9}, HandObservation{320, 240, 0},
                              HandObservation{320, 240, NAN}}) {
    Result<PostureResult> b = rec.recognize(f, bad);
    CHECK(b.status().code() == Status::Code::kInvalidArgument);
    CHECK_FALSE(b.status().message().empty());
  }
  // A hand at the border of the image: clipped window, still a result.
  const Frame edge = hand_frame(4, true, 0.9, 3, 470);
  Result<PostureResult> e = rec.recognize(edge, {3, 470, 0.9});
  REQUIRE(e.ok());
  // A pixel with nothing in the band near it: no hand.
  Result<PostureResult> far = rec.recognize(f, {320, 240, 1.6});
  REQUIRE(far.ok());
  CHECK_FALSE(far->hand_found);
  CHECK(make_posture_template(f, {320, 240, 1.6}, "x", "", "").status().code() ==
        Status::Code::kNotFound);
  CHECK_FALSE(medoid_posture_template({}, "x", "", "").ok());
}

TEST_CASE("synthetic finger counts are told apart, also tilted", "[postures]") {
  std::vector<PostureTemplate> t;
  for (int n = 1; n <= 4; ++n) {
    Result<PostureTemplate> m =
        make_posture_template(hand_frame(n, true), {320, 240, 0.9}, std::to_string(n), "", "");
    REQUIRE(m.ok());
    t.push_back(*m);
  }
  PostureRecognizer rec;
  REQUIRE(rec.set_templates(t).ok());
  for (int n = 1; n <= 4; ++n)
    for (double tilt : {0.0, 15.0, -20.0}) {
      Result<PostureResult> r =
          rec.recognize(hand_frame(n, true, 1.1, 300, 250, tilt), {300, 250, 1.1});
      REQUIRE(r.ok());
      INFO("fingers " << n << " tilt " << tilt);
      CHECK(r->name == std::to_string(n));
    }
}

TEST_CASE("real NTU frames: leave-one-subject-out accuracy on a subset", "[postures][ntu]") {
  const std::string root = HRI_SOURCE_DIR "/../shared/data/ntu-kinect-hand-gestures";
  Result<std::vector<NtuCase>> cases = list_ntu_cases(root);
  if (!cases.ok()) {
    WARN("NTU data missing, test skipped: " << cases.status().message());
    return;
  }
  // Subset: subjects P1-P3, variations 1-6 (templates) tested on P4 variations 1-6.
  std::vector<PostureTemplate> templates;
  std::vector<std::pair<std::string, PostureShape>> test;
  for (const NtuCase& c : *cases) {
    if (c.variation > 6) continue;
    Result<Frame> f = load_ntu_frame(c);
    REQUIRE(f.ok());
    Result<HandDetection> h = detect_hand_by_depth(*f);
    REQUIRE(h.ok());
    REQUIRE(h->found);
    Result<PostureShapeResult> s = extract_posture_shape(*f, {h->u, h->v, h->depth_m});
    REQUIRE(s.ok());
    if (!s->found) continue;
    if (c.subject == "P4")
      test.emplace_back(c.gesture, s->shape);
    else
      templates.push_back({c.gesture, c.subject, kGenericOwner, s->shape.edges});
  }
  if (test.empty()) {
    WARN("NTU subject P4 missing, test skipped");
    return;
  }
  PostureRecognizer rec;
  REQUIRE(rec.set_templates(templates).ok());
  int ok = 0;
  for (const auto& [cls, shape] : test) ok += rec.recognize_shape(shape)->name == cls;
  const double acc = static_cast<double>(ok) / test.size();
  WARN("NTU P4 vs templates of P1-P3 (variations 1-6): accuracy " << acc << " over "
                                                                  << test.size());
  CHECK(acc > 0.6);  // chance is 0.1; the full LOSO figure is in `hri eval postures`
}

namespace {

// The contour of a 0/1 kW x kH mask (pixels with a 4-neighbour outside it).
std::vector<std::uint8_t> contour_of(const std::vector<std::uint8_t>& m) {
  std::vector<std::uint8_t> e(m.size(), 0);
  for (int y = 1; y + 1 < kH; ++y)
    for (int x = 1; x + 1 < kW; ++x)
      if (m[y * kW + x] && (!m[y * kW + x - 1] || !m[y * kW + x + 1] || !m[(y - 1) * kW + x] ||
                            !m[(y + 1) * kW + x]))
        e[y * kW + x] = 1;
  return e;
}

double best_score(const PostureOptions& o, const std::vector<PostureTemplate>& t,
                  const std::vector<std::uint8_t>& query, std::string* name = nullptr) {
  PostureRecognizer rec(o);
  REQUIRE(rec.set_templates(t).ok());
  PostureShape s;
  s.edges = query;
  Result<PostureResult> r = rec.recognize_shape(s);
  REQUIRE(r.ok());
  REQUIRE(r->hand_found);
  if (name) *name = r->name;
  return r->scores.front().score;
}

}  // namespace

TEST_CASE("alignment search undoes a shift, a scale and a rotation of the query", "[postures]") {
  PostureOptions plain;
  plain.orientation_channels = 0;
  plain.align_candidates = 0;
  PostureOptions aligned = plain;
  aligned.align_candidates = 5;
  const std::vector<PostureTemplate> t = {{"box", "", kGenericOwner, rect_edges(20, 20, 70, 100)},
                                          {"bar", "", kGenericOwner, rect_edges(34, 14, 60, 116)}};
  // Shifted by 6 px in x and y: without the search the narrower bar scores better or close.
  const std::vector<std::uint8_t> shifted = rect_edges(26, 26, 76, 106);
  const double s0 = best_score(plain, {t[0]}, shifted);
  std::string name;
  const double s1 = best_score(aligned, t, shifted, &name);
  CHECK(s0 > 3.0);
  CHECK(s1 < 0.25 * s0);
  CHECK(name == "box");
  // A zero search range changes nothing.
  PostureOptions zero = aligned;
  zero.align_shift_px = zero.align_scale = zero.align_rotation_deg = 0;
  CHECK(best_score(zero, {t[0]}, shifted) == Approx(s0));
  // Scaled by 1.12 about the centre, and rotated by 8°.
  const std::vector<std::uint8_t> bigger = rect_edges(20, 19, 76, 109);
  CHECK(best_score(aligned, {t[0]}, bigger) < 0.5 * best_score(plain, {t[0]}, bigger));
  const std::vector<PostureTemplate> upright = {
      {"r", "", kGenericOwner, contour_of(rotated_rect(kW, kH, 40, 90, 0))}};
  const std::vector<std::uint8_t> turned = contour_of(rotated_rect(kW, kH, 40, 90, 8));
  CHECK(best_score(aligned, upright, turned) < 0.5 * best_score(plain, upright, turned));
}

TEST_CASE("oriented chamfer tells a crossing line from a parallel one", "[postures]") {
  std::vector<std::uint8_t> vertical(kW * kH, 0), horizontal(kW * kH, 0), parallel(kW * kH, 0);
  for (int y = 24; y <= 104; ++y) vertical[y * kW + 48] = 1;
  for (int y = 24; y <= 104; ++y) parallel[y * kW + 51] = 1;  // 3 px to the side
  for (int x = 8; x <= 88; ++x) horizontal[64 * kW + x] = 1;
  PostureOptions plain;
  plain.orientation_channels = 0;
  plain.align_candidates = 0;
  PostureOptions oriented = plain;
  oriented.orientation_channels = 4;
  const std::vector<PostureTemplate> t = {{"v", "", kGenericOwner, vertical}};
  // The parallel line is as near either way; the crossing one is far only when orientation counts.
  CHECK(best_score(oriented, t, parallel) == Approx(best_score(plain, t, parallel)));
  CHECK(best_score(oriented, t, horizontal) > best_score(plain, t, horizontal) + 2.0);
}

TEST_CASE("near ±45° the other rectification is kept as well", "[postures]") {
  const int w = 200, h = 200;
  PostureOptions o;
  o.elongation_ratio = 1e9;
  Result<PostureShapeResult> tilted =
      posture_shape_from_mask(rotated_rect(w, h, 30, 90, 41), w, h, o);  // axis 49° from x
  REQUIRE(tilted.ok());
  REQUIRE(tilted->found);
  CHECK(tilted->shape.vertical);
  REQUIRE(tilted->shape.alt_edges.size() == tilted->shape.edges.size());
  // The alternative is the level one: its axis is horizontal.
  Result<PrincipalAxes> ax = principal_axes(tilted->shape.alt_edges, kW, kH);
  REQUIRE(ax.ok());
  CHECK(std::abs(ax->angle_deg) < 3.0);
  Result<PostureShapeResult> clear =
      posture_shape_from_mask(rotated_rect(w, h, 30, 90, 10), w, h, o);
  REQUIRE(clear.ok());
  CHECK(clear->shape.alt_edges.empty());
  o.alternate_margin_deg = 0;  // the thesis's single rectification
  Result<PostureShapeResult> single =
      posture_shape_from_mask(rotated_rect(w, h, 30, 90, 41), w, h, o);
  REQUIRE(single.ok());
  CHECK(single->shape.alt_edges.empty());
}

TEST_CASE("fill_contour gives back the mask a contour was taken from", "[postures]") {
  // An L-shaped mask touching the image's left border (as a normalised shape does).
  std::vector<std::uint8_t> mask(kW * kH, 0);
  for (int y = 20; y < 100; ++y)
    for (int x = 0; x < 60; ++x)
      if (x < 25 || y >= 80) mask[y * kW + x] = 1;
  std::vector<std::uint8_t> edges(kW * kH, 0);
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      if (!mask[y * kW + x]) continue;
      const bool edge = x == 0 || y == 0 || x == kW - 1 || y == kH - 1 || !mask[y * kW + x - 1] ||
                        !mask[y * kW + x + 1] || !mask[(y - 1) * kW + x] || !mask[(y + 1) * kW + x];
      edges[y * kW + x] = edge;
    }
  CHECK(fill_contour(edges, kW, kH) == mask);
  CHECK(fill_contour(std::vector<std::uint8_t>(kW * kH, 0), kW, kH) ==
        std::vector<std::uint8_t>(kW * kH, 0));
  CHECK(fill_contour(edges, kW + 1, kH).empty());  // wrong size
}

TEST_CASE("silhouette term: zero on itself, and it ranks a filled difference", "[postures]") {
  // Two templates with nearly the same outline far from the query's extra part: a rectangle, and
  // the same rectangle with a side bar (a thumb). The query is the barred one.
  const std::vector<std::uint8_t> plain = rect_edges(20, 10, 70, 110);
  std::vector<std::uint8_t> thumb = plain;
  for (int y = 50; y <= 60; ++y) thumb[y * kW + 70] = 0;
  for (int x = 70; x <= 90; ++x) thumb[50 * kW + x] = thumb[60 * kW + x] = 1;
  for (int y = 50; y <= 60; ++y) thumb[y * kW + 90] = 1;
  PostureOptions o;
  o.silhouette_weight = 0.5;
  PostureRecognizer rec(o);
  REQUIRE(
      rec.set_templates({{"plain", "", kGenericOwner, plain}, {"thumb", "", kGenericOwner, thumb}})
          .ok());
  PostureShape q;
  q.edges = thumb;
  Result<PostureResult> r = rec.recognize_shape(q);
  REQUIRE(r.ok());
  CHECK(r->name == "thumb");
  CHECK(r->scores.front().score == Approx(0).margin(1e-9));
  // The silhouette term adds to the plain template's score: weight 0 scores it lower.
  PostureRecognizer rec0;
  REQUIRE(rec0.set_templates({{"plain", "", kGenericOwner, plain}}).ok());
  PostureRecognizer rec1(o);
  REQUIRE(rec1.set_templates({{"plain", "", kGenericOwner, plain}}).ok());
  Result<PostureResult> a = rec0.recognize_shape(q), b = rec1.recognize_shape(q);
  REQUIRE(a.ok());
  REQUIRE(b.ok());
  CHECK(b->scores.front().score > a->scores.front().score);
}

TEST_CASE("palm cut: the inscribed circle's centre is the palm, the arm beyond it is dropped",
          "[postures]") {
  // A palm disc (r 25 px) with a forearm bar (40 px wide) running to the bottom border.
  const int w = 200, h = 240;
  std::vector<std::uint8_t> m(static_cast<std::size_t>(w) * h, 0);
  int disc = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const bool palm = (x - 100) * (x - 100) + (y - 80) * (y - 80) <= 25 * 25;
      disc += palm;
      if (palm || (std::abs(x - 100) <= 20 && y >= 80)) m[y * w + x] = 1;
    }
  PostureOptions o;
  o.palm_cut = 1.3;
  Result<PostureShapeResult> cut = posture_shape_from_mask(m, w, h, o);
  REQUIRE(cut.ok());
  REQUIRE(cut->found);
  CHECK(cut->shape.forearm_removed);
  // Kept: the disc plus the bar up to 1.3 r below the centre (at most 41 x 33 px more).
  CHECK(cut->shape.pixels >= disc);
  CHECK(cut->shape.pixels <= disc + 41 * 33);
  // Off: the whole region goes to PCA/EM instead.
  Result<PostureShapeResult> off = posture_shape_from_mask(m, w, h);
  REQUIRE(off.ok());
  CHECK(off->shape.pixels != cut->shape.pixels);
}
