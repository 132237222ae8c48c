// Skin colour model: fit on the real UCI samples, the builtin model, the CSV reader's errors.
#include "perception/vision/skin_model.h"

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <set>

#include "tests/test_util.h"

using namespace hri;

namespace {

const std::string kSkinCsv = HRI_SOURCE_DIR "/../shared/data/skin-segmentation/skin_nonskin.csv";

}  // namespace

TEST_CASE("Skin model fitted on part A classifies the held-out colours of part B") {
  if (!std::filesystem::exists(kSkinCsv)) {
    WARN("skipped: " << kSkinCsv << " is absent (../shared/data not installed)");
    return;
  }
  auto all = read_skin_csv(kSkinCsv);
  REQUIRE(all.ok());
  REQUIRE(all->size() == 183793);
  std::vector<SkinSample> a, b;
  for (const auto& s : *all) (skin_split_is_held_out(1, s) ? b : a).push_back(s);
  // The split is by colour: no held-out colour is in the fitting part.
  auto key = [](const SkinSample& s) { return (s.b << 16) | (s.g << 8) | s.r; };
  std::set<int> fit_colours;
  for (const auto& s : a) fit_colours.insert(key(s));
  for (const auto& s : b) REQUIRE(fit_colours.count(key(s)) == 0);
  auto m = SkinModel::fit(a);
  REQUIRE(m.ok());
  const SkinCounts c = m->evaluate(b);
  // Measured: precision 0.9936, recall 0.9991 (seed 1); the bound leaves a margin.
  CHECK(c.precision() >= 0.97);
  CHECK(c.recall() >= 0.97);
  CHECK(m->threshold() > 1.0);
}

TEST_CASE("Builtin skin model loads and separates skin tones from other colours") {
  auto m = SkinModel::builtin();
  REQUIRE(m.ok());
  CHECK(m->bins() == 64);
  // B, G, R of light to dark skin tones.
  const std::uint8_t skin[][3] = {{180, 200, 240}, {130, 160, 220}, {90, 120, 180}, {60, 80, 130}};
  for (const auto& s : skin) {
    INFO("skin colour " << int(s[0]) << "," << int(s[1]) << "," << int(s[2]));
    CHECK(m->is_skin(s[0], s[1], s[2]));
  }
  const std::uint8_t other[][3] = {{255, 0, 0},    {0, 255, 0},   {128, 128, 128}, {255, 255, 255},
                                   {200, 120, 40}, {40, 160, 40}, {0, 0, 0}};
  for (const auto& s : other) {
    INFO("non-skin colour " << int(s[0]) << "," << int(s[1]) << "," << int(s[2]));
    CHECK_FALSE(m->is_skin(s[0], s[1], s[2]));
    CHECK(m->probability(s[0], s[1], s[2]) < m->probability(130, 160, 220));
  }
}

TEST_CASE("Skin probability map and mask of a frame agree with the per-colour queries") {
  auto m = SkinModel::builtin();
  REQUIRE(m.ok());
  CameraModel cam;
  cam.width = 4;
  cam.height = 2;
  Frame f = blank_frame(cam);
  const std::uint8_t px[8][3] = {{130, 160, 220}, {255, 0, 0},   {90, 120, 180}, {0, 0, 0},
                                 {128, 128, 128}, {60, 80, 130}, {0, 255, 0},    {180, 200, 240}};
  for (int i = 0; i < 8; ++i)
    for (int k = 0; k < 3; ++k) f.bgr[i * 3 + k] = px[i][k];
  const auto p = m->probability_map(f);
  const auto mask = m->skin_mask(f);
  REQUIRE(p.size() == 8);
  for (int i = 0; i < 8; ++i) {
    CHECK(p[i] == Approx(m->probability(px[i][0], px[i][1], px[i][2])));
    CHECK((mask[i] == 255) == m->is_skin(px[i][0], px[i][1], px[i][2]));
  }
  CHECK(mask[0] == 255);
  CHECK(mask[1] == 0);
}

TEST_CASE("Skin model survives its own file format") {
  auto m = SkinModel::builtin();
  REQUIRE(m.ok());
  auto again = SkinModel::from_json(m->to_json("{\"note\":\"test\"}"), "round trip");
  REQUIRE(again.ok());
  CHECK(again->threshold() == Approx(m->threshold()));
  for (int b = 0; b < 256; b += 17)
    for (int g = 0; g < 256; g += 17)
      for (int r = 0; r < 256; r += 17) CHECK(again->is_skin(b, g, r) == m->is_skin(b, g, r));
  auto bad = SkinModel::from_json("{\"format\":\"hri.skin_model.v1\",\"bins\":64}", "truncated");
  REQUIRE_FALSE(bad.ok());
  CHECK(bad.status().message().find("truncated") != std::string::npos);
}

TEST_CASE("Malformed skin CSV is refused with the file and line named") {
  test::TempDir dir;
  auto write = [&](const std::string& text) {
    const std::string p = dir.file("s.csv");
    std::ofstream(p) << text;
    return p;
  };
  auto r = read_skin_csv(write("b,g,r,skin\n1,2,3,1\n4,5,x,2\n"));
  REQUIRE_FALSE(r.ok());
  CHECK(r.status().code() == Status::Code::kInvalidArgument);
  CHECK(r.status().message().find("s.csv:3") != std::string::npos);
  r = read_skin_csv(write("b,g,r,skin\n1,2,3,3\n"));
  REQUIRE_FALSE(r.ok());
  CHECK(r.status().message().find(":2") != std::string::npos);
  r = read_skin_csv(write("b,g,r,skin\n1,2,300,1\n"));
  REQUIRE_FALSE(r.ok());
  r = read_skin_csv(write("b,g,r,skin\n1,2,3\n"));
  REQUIRE_FALSE(r.ok());
  r = read_skin_csv(write("r,g,b,class\n1,2,3,1\n"));
  REQUIRE_FALSE(r.ok());
  CHECK(r.status().message().find(":1") != std::string::npos);
  r = read_skin_csv(dir.file("missing.csv"));
  REQUIRE_FALSE(r.ok());
  CHECK(r.status().code() == Status::Code::kNotFound);
  r = read_skin_csv(write("b,g,r,skin\n10,20,30,1\r\n40,50,60,2\n"));
  REQUIRE(r.ok());
  REQUIRE(r->size() == 2);
  CHECK(r->at(0).skin);
  CHECK_FALSE(r->at(1).skin);
  CHECK(int(r->at(1).r) == 60);
}

TEST_CASE("Skin model fit refuses samples of one class only") {
  std::vector<SkinSample> only_skin(10, SkinSample{100, 130, 200, true});
  auto m = SkinModel::fit(only_skin);
  REQUIRE_FALSE(m.ok());
  CHECK(m.status().code() == Status::Code::kInvalidArgument);
}
