// The world model through the real `hri serve`: the objects and places routes, the "world" and
// "pointing_profiles" projections make_reducers registers, and their state after a restart.
#include <signal.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include "tests/integration/hri_process.h"
#include "tests/integration/http_call.h"
#include "tests/support/api_client.h"
#include "tests/test_util.h"

using namespace hri;
using namespace hri::test;
using json = nlohmann::json;

TEST_CASE("ServeKeepsTheWorldModelAndPointingProfilesAcrossARestart", "[integration][world]") {
  TempDir dir;
  const std::vector<std::string> args = {"--db", dir.file("hri.db")};
  {
    HriServer s(args);
    call(s, "POST", "/api/v1/objects",
         {{"object_id", "cup1"}, {"type", "cup"}, {"position", {{"x", 1}, {"y", 2}, {"z", 0.7}}}},
         201);
    call(s, "POST", "/api/v1/places", {{"name", "kitchen"}, {"x", 4}, {"y", 1}}, 201);
    json e = call(s, "POST", "/api/v1/objects", {{"object_id", "book"}, {"type", "book"}}, 400);
    CHECK(e["error"]["field"] == "/position");
    call(s, "PUT", "/api/v1/objects/cup1",
         {{"type", "cup"}, {"position", {{"x", 1}, {"y", 2}, {"z", 0.9}}}}, 200);
    // The navigation stack's pose and a learned preference, as any integrator posts them.
    json events = json::array(
        {{{"type", "robot.pose"},
          {"occurred_at", 1'700'000'000'000'000},
          {"payload", {{"x", 0.5}, {"y", 0.0}, {"yaw_deg", 90}}}},
         {{"type", "profile.pointing"},
          {"occurred_at", 1'700'000'000'000'001},
          {"user_id", "ann"},
          {"payload",
           {{"op", "count"}, {"method", "forearm"}, {"height", "low"}, {"distance", "near"}}}}});
    call(s, "POST", "/api/v1/events", events, 201);
    json names = call(s, "GET", "/api/v1/projections", nullptr, 200)["projections"];
    CHECK(std::find(names.begin(), names.end(), "world") != names.end());
    CHECK(std::find(names.begin(), names.end(), "pointing_profiles") != names.end());
    CHECK(s.stop_with(SIGTERM) == 0);
  }
  HriServer s(args);  // restores the reducers' checkpoints saved at stop
  json cup = call(s, "GET", "/api/v1/objects/cup1", nullptr, 200);
  CHECK(cup["position"]["z"] == 0.9);
  CHECK(call(s, "GET", "/api/v1/places", nullptr, 200)["places"].size() == 1);
  json world = call(s, "GET", "/api/v1/projections/world", nullptr, 200)["state"];
  CHECK(world["robot"]["yaw_deg"] == 90.0);
  json ann = call(s, "GET", "/api/v1/projections/pointing_profiles", nullptr, 200)["state"];
  REQUIRE(ann["users"]["ann"]["counts"].size() == 1);
  CHECK(ann["users"]["ann"]["counts"][0]["method"] == "forearm");
  CHECK(ann["users"]["ann"]["counts"][0]["correct"] == 1.0);
  call(s, "POST", "/api/v1/objects",
       {{"object_id", "cup1"}, {"type", "cup"}, {"position", {{"x", 0}, {"y", 0}, {"z", 0}}}}, 409);
}
