// Scenario parsing: bundled scenarios open; bad scenarios are refused with the JSON pointer of
// the offending value.
#include "perception/sim/scenario.h"

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "perception/sim/sim_source.h"
#include "perception/source_kinds.h"
#include "sim_test_util.h"
#include "tests/test_util.h"

using nlohmann::json;
using namespace hri;
using namespace hri::sim;

namespace {

json with_cup_and_person() {
  json j = simtest::base_scenario();
  j["objects"] = json::array({{{"id", "cup1"}, {"type", "cup"}, {"position", {1.5, 0.5, 0.7}}}});
  j["people"] = json::array({simtest::standing_person(2.0)});
  return j;
}

Status parse_error(const json& j) {
  auto s = parse_scenario(j.dump(), "test.json");
  REQUIRE_FALSE(s.ok());
  return s.status();
}

}  // namespace

TEST_CASE("Every bundled scenario opens and renders its first frame", "[sim][scenario]") {
  const auto names = bundled_scenario_names();
  REQUIRE(std::find(names.begin(), names.end(), "demo") != names.end());
  REQUIRE(names.size() >= 4);
  for (const auto& name : names) {
    INFO(name);
    auto src = open_sim_source(name, simtest::fast_options());
    if (!src.ok() && src.status().code() == Status::Code::kNotFound &&
        !std::filesystem::exists(simtest::fast_options().data_root)) {
      WARN("skipped " << name << ": " << src.status().to_string()
                      << " (../shared/data not installed)");
      continue;
    }
    REQUIRE(src.ok());
    CHECK((*src)->mode() == Mode::kSimulated);
    CHECK((*src)->name() == "sim:" + name);
    auto f = (*src)->next(std::chrono::milliseconds(1000));
    REQUIRE(f.ok());
    CHECK((*f)->bgr.size() == 640u * 480 * 3);
    CHECK((*f)->depth_mm.size() == 640u * 480);
    const json truth = json::parse((*f)->truth_json);
    CHECK(truth["format"] == "hri-sim-truth/1");
    CHECK(truth.contains("scene"));
  }
}

TEST_CASE("A scenario file opens by path and an unknown name says what exists", "[sim][scenario]") {
  hri::test::TempDir dir;
  const std::string path = dir.file("mine.json");
  std::ofstream(path) << with_cup_and_person().dump();
  auto src = open_sim_source(path, simtest::fast_options());
  REQUIRE(src.ok());
  auto missing = open_sim_source("no_such_scenario", simtest::fast_options());
  REQUIRE_FALSE(missing.ok());
  CHECK(missing.status().code() == Status::Code::kNotFound);
  CHECK_THAT(missing.status().message(), Catch::Contains("demo"));
}

TEST_CASE("Bad scenarios name the JSON pointer of what is wrong", "[sim][scenario]") {
  SECTION("unknown object") {
    json j = with_cup_and_person();
    j["script"] = json::array({{{"t", 0}, {"action", "stand"}},
                               {{"action", "look_at"}, {"target", "cup1"}},
                               {{"action", "wave"}},
                               {{"action", "point_at"}, {"target", "cup9"}}});
    const Status s = parse_error(j);
    CHECK(s.code() == Status::Code::kInvalidArgument);
    CHECK(s.field() == "/script/3/target");
    CHECK_THAT(s.message(), Catch::StartsWith("/script/3/target: unknown object 'cup9'"));
  }
  SECTION("unknown action") {
    json j = with_cup_and_person();
    j["script"] = json::array({{{"action", "juggle"}}});
    const Status s = parse_error(j);
    CHECK(s.field() == "/script/0/action");
    CHECK_THAT(s.message(), Catch::Contains("juggle") && Catch::Contains("wave"));
  }
  SECTION("wrong type") {
    json j = with_cup_and_person();
    j["script"] = json::array({{{"action", "walk_to"}, {"x", "two"}, {"y", 0}}});
    const Status s = parse_error(j);
    CHECK(s.field() == "/script/0/x");
    CHECK_THAT(s.message(), Catch::Contains("expected a number, got a string"));
  }
  SECTION("bad format version") {
    json j = with_cup_and_person();
    j["format"] = "hri-scenario/2";
    const Status s = parse_error(j);
    CHECK(s.field() == "/format");
    CHECK_THAT(s.message(), Catch::Contains("hri-scenario/1"));
  }
  SECTION("missing format") {
    json j = with_cup_and_person();
    j.erase("format");
    CHECK_THAT(parse_error(j).message(), Catch::Contains("missing field 'format'"));
  }
  SECTION("misspelt field") {
    json j = with_cup_and_person();
    j["people"][0]["heigth_m"] = 1.7;
    const Status s = parse_error(j);
    CHECK(s.field() == "/people/0/heigth_m");
    CHECK_THAT(s.message(), Catch::Contains("unknown field"));
  }
  SECTION("out of range") {
    json j = with_cup_and_person();
    j["people"][0]["height_m"] = 4.0;
    CHECK(parse_error(j).field() == "/people/0/height_m");
  }
  SECTION("unknown colour and skin tone") {
    json j = with_cup_and_person();
    j["people"][0]["skin"] = "green";
    CHECK(parse_error(j).field() == "/people/0/skin");
    j["people"][0]["skin"] = "dark";
    j["objects"][0]["colour"] = "mauve";
    CHECK(parse_error(j).field() == "/objects/0/colour");
  }
  SECTION("unknown person, unknown reference, bad regex, nested wait") {
    json j = with_cup_and_person();
    j["script"] = json::array({{{"person", "zed"}, {"action", "wave"}}});
    CHECK(parse_error(j).field() == "/script/0/person");
    j["script"] = json::array({{{"after", "nothing"}, {"action", "wave"}}});
    CHECK(parse_error(j).field() == "/script/0/after");
    j["script"] = json::array({{{"on", {{"robot_say_matches", "(unclosed"}}},
                                {"do", json::array({{{"action", "wave"}}})}}});
    CHECK(parse_error(j).field() == "/script/0/on/robot_say_matches");
    j["script"] =
        json::array({{{"on", {{"robot_say_matches", "x"}}},
                      {"do", json::array({{{"action", "say"}, {"text", "hi"}, {"turn", 1}}})}}});
    CHECK(parse_error(j).field() == "/script/0/do/0/turn");
  }
  SECTION("gestures take no duration") {
    json j = with_cup_and_person();
    j["script"] = json::array({{{"action", "wave"}, {"duration_s", 3}}});
    CHECK(parse_error(j).field() == "/script/0/duration_s");
  }
  SECTION("two people need a person on each entry") {
    json j = with_cup_and_person();
    json q = simtest::standing_person(3.0);
    q["id"] = "q";
    j["people"].push_back(q);
    j["script"] = json::array({{{"action", "wave"}}});
    CHECK(parse_error(j).field() == "/script/0");
  }
  SECTION("not JSON") {
    auto s = parse_scenario("{\"format\": ", "broken.json");
    REQUIRE_FALSE(s.ok());
    CHECK_THAT(s.status().message(), Catch::Contains("broken.json"));
  }
}

TEST_CASE("Defaults follow the camera model and the documented imperfections", "[sim][scenario]") {
  const Scenario s = simtest::scenario_from(with_cup_and_person());
  const CameraModel def;
  CHECK(s.camera.fx == def.fx);
  CHECK(s.camera.height_m == def.height_m);
  CHECK(s.people[0].imperfection.aim_sigma_deg == 3.0);
  CHECK(s.people[0].imperfection.reaction_delay_s == 0.8);
  CHECK(s.speech_snr_db == 20);
  // Per-person imperfection overrides the scenario's, which overrides the defaults.
  json j = with_cup_and_person();
  j["imperfection"] = {{"aim_sigma_deg", 1.0}, {"sway_m", 0.0}};
  j["people"][0]["imperfection"] = {{"aim_sigma_deg", 6.0}};
  const Scenario t = simtest::scenario_from(j);
  CHECK(t.people[0].imperfection.aim_sigma_deg == 6.0);
  CHECK(t.people[0].imperfection.sway_m == 0.0);
}

TEST_CASE("The source is finite, paced only when asked, and loops on request", "[sim][source]") {
  json j = simtest::base_scenario(0.5);
  j["people"] = json::array({simtest::standing_person(2.0)});
  auto src = simtest::source_from(j);
  CHECK_FALSE(src->paced());
  CHECK(src->frame_count() == 15);
  for (int i = 0; i < 15; ++i) {
    auto f = simtest::next_frame(*src);
    CHECK(f->index == i);
    CHECK(f->time_us == 1700000000000000 + std::llround(i * 1e6 / 30));
  }
  auto end = src->next(std::chrono::milliseconds(10));
  REQUIRE_FALSE(end.ok());
  CHECK(end.status().code() == Status::Code::kNotFound);

  SourceOptions loop = simtest::fast_options();
  loop.loop = true;
  auto looping = simtest::source_from(j, loop);
  for (int i = 0; i < 40; ++i) {
    auto f = simtest::next_frame(*looping);
    CHECK(f->index == i);
    if (i == 15) CHECK(simtest::truth_of(*f)["loop"] == 1);
  }

  SourceOptions paced = simtest::fast_options();
  paced.realtime = true;
  auto rt = simtest::source_from(j, paced);
  CHECK(rt->paced());
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < 6; ++i) simtest::next_frame(*rt);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  CHECK(s > 5 / 30.0 - 0.01);
  // A timeout shorter than the frame period returns kTimeout rather than blocking.
  auto early = rt->next(std::chrono::milliseconds(0));
  REQUIRE_FALSE(early.ok());
  CHECK(early.status().code() == Status::Code::kTimeout);
}
