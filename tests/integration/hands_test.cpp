// Teaching a person's own hand postures and gestures through the real `hri serve` over loopback
// HTTP: from a folder written by `hri record` (a simulated person holding a posture close to the
// camera), from uploaded PNG frames, and from trajectories; listed, removed, and refused with
// clear errors. The templates are made by the real perception code inside the server.
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "storage/crypto.h"
#include "tests/integration/hri_process.h"
#include "tests/support/api_client.h"
#include "tests/test_util.h"

using namespace hri;
using namespace hri::test;
using namespace std::chrono_literals;
using json = nlohmann::json;

namespace {

// A person 1.3 m from the camera holding an open palm in front of the chest for the whole take.
const char* kHoldScenario = R"({
  "format": "hri-scenario/1", "name": "hold", "duration_s": 3.0,
  "people": [{"id": "ann", "start": {"x": 1.3, "y": 0.0, "facing_deg": 180}}],
  "script": [{"t": 0.0, "id": "palm", "action": "hold_posture", "posture": "open_palm",
              "duration_s": 2.5}]
})";

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

HttpResponse post(std::uint16_t port, const std::string& path, const json& body) {
  return http_request("127.0.0.1", port, "POST", path, body.dump());
}

json get_json(std::uint16_t port, const std::string& path) {
  auto r = http_request("127.0.0.1", port, "GET", path);
  REQUIRE(r.status == 200);
  return json::parse(r.body);
}

// Polls the person's list until it has `n` items (the projection trails the log a little).
json wait_for_items(std::uint16_t port, const std::string& path, const std::string& key, size_t n) {
  json j;
  for (int i = 0; i < 100; ++i) {
    j = get_json(port, path);
    if (j[key].size() == n) break;
    std::this_thread::sleep_for(50ms);
  }
  return j;
}

}  // namespace

TEST_CASE("APersonTeachesPosturesAndGesturesThroughTheApi", "[integration][hands]") {
  TempDir dir;
  std::ofstream(dir.file("hold.json")) << kHoldScenario;
  const std::string rec = dir.file("rec");
  auto recorded = run_hri({"record", "--source", "sim:" + dir.file("hold.json"), "--out", rec,
                           "--frames", "75", "--fast"});
  REQUIRE(recorded.exit_code == 0);

  HriServer server({"--db", dir.file("hri.db")});
  const auto port = server.port();

  // From the recording.
  auto r = post(port, "/api/v1/users/ann/postures", {{"name", "stop"}, {"recording", rec}});
  INFO(r.body);
  REQUIRE(r.status == 201);
  json created = json::parse(r.body);
  CHECK(created["taught_from"] == "recording");
  CHECK(created["demonstrations"].get<int>() >= 1);

  // From uploaded frames (the recording's own PNGs), as variant b.
  json frame = {{"colour", crypto::to_base64(read_file(rec + "/color/000040.png"))},
                {"depth", crypto::to_base64(read_file(rec + "/depth/000040.png"))}};
  r = post(port, "/api/v1/users/ann/postures",
           {{"name", "stop"}, {"variant", "b"}, {"frames", {frame}}});
  INFO(r.body);
  REQUIRE(r.status == 201);

  json list = wait_for_items(port, "/api/v1/users/ann/postures", "postures", 2);
  REQUIRE(list["postures"].size() == 2);
  CHECK(list["postures"][0]["template"]["width"] == 96);
  CHECK(get_json(port, "/api/v1/users/bob/postures")["postures"].empty());

  // The log holds the facet events, about ann.
  auto events = json::parse(
      http_request("127.0.0.1", port, "GET", "/api/v1/events?type=profile.postures").body);
  REQUIRE(events["events"].size() == 2);
  CHECK(events["events"][0]["user_id"] == "ann");
  CHECK(events["events"][0]["payload"]["op"] == "add");

  // A gesture from two demonstrations of a square in the gesture frame.
  json demo = json::array();
  const double sq[][2] = {{0, 0}, {0.2, 0}, {0.2, 0.2}, {0, 0.2}, {0, 0}};
  for (int k = 0; k < 4; ++k)
    for (int s = 0; s < 10; ++s) {
      const double a = s / 10.0;
      demo.push_back({{"t_us", (k * 10 + s) * 33'333},
                      {"x", sq[k][0] + a * (sq[k + 1][0] - sq[k][0])},
                      {"y", sq[k][1] + a * (sq[k + 1][1] - sq[k][1])},
                      {"z", 0.0}});
    }
  r = post(port, "/api/v1/users/ann/gestures",
           {{"name", "draw_square"}, {"trajectories", {demo, demo}}});
  INFO(r.body);
  REQUIRE(r.status == 201);
  CHECK(json::parse(r.body)["demonstrations"] == 2);
  json gestures = wait_for_items(port, "/api/v1/users/ann/gestures", "gestures", 1);
  REQUIRE(gestures["gestures"].size() == 1);
  CHECK(gestures["gestures"][0]["definition"]["states"].size() >= 4);

  // Removal, then 404 for what is gone.
  auto del = http_request("127.0.0.1", port, "DELETE", "/api/v1/users/ann/postures/stop?variant=b");
  CHECK(del.status == 200);
  CHECK(wait_for_items(port, "/api/v1/users/ann/postures", "postures", 1)["postures"].size() == 1);
  del = http_request("127.0.0.1", port, "DELETE", "/api/v1/users/ann/postures/stop?variant=b");
  CHECK(del.status == 404);
  CHECK(
      http_request("127.0.0.1", port, "DELETE", "/api/v1/users/ann/gestures/draw_square").status ==
      200);

  // Bad requests are clear errors.
  auto bad = post(port, "/api/v1/users/ann/postures", {{"name", "stop"}});
  CHECK(bad.status == 400);
  CHECK_THAT(bad.body, Catch::Contains("needs one of"));
  bad = post(port, "/api/v1/users/ann/postures",
             {{"name", "stop"}, {"frames", {{{"colour", "bm90IGFuIGltYWdl"}, {"depth", "AAAA"}}}}});
  CHECK(bad.status == 400);
  CHECK_THAT(bad.body, Catch::Contains("/frames/0"));
  bad = post(port, "/api/v1/users/ann/postures", {{"name", ""}, {"recording", rec}});
  CHECK(bad.status == 400);
  bad = post(port, "/api/v1/users/ann/gestures", {{"name", 7}, {"trajectories", {demo}}});
  CHECK(bad.status == 400);
  CHECK_THAT(bad.body, Catch::Contains("/name"));
  bad =
      post(port, "/api/v1/users/ann/postures", {{"name", "stop"}, {"recording", dir.file("nope")}});
  CHECK(bad.status == 404);
  bad = post(port, "/api/v1/users/ann/postures", {{"name", "stop"}, {"live", true}});
  CHECK(bad.status == 503);  // --source none: no camera
  // ... and the robot did not ask for a demonstration it could not watch.
  CHECK(get_json(port, "/api/v1/events?type=robot.say")["events"].empty());
  bad = post(port, "/api/v1/users/ann/gestures",
             {{"name", "still"}, {"trajectories", {{demo[0], demo[0]}}}});
  CHECK(bad.status == 400);  // a demonstration that does not move
  CHECK(http_request("127.0.0.1", port, "GET", "/api/v1/users/ann/faces").status == 404);
  CHECK(http_request("127.0.0.1", port, "PUT", "/api/v1/users/ann/postures", "{}").status == 405);
  CHECK(server.stop_with(SIGTERM) == 0);
}

TEST_CASE("APostureIsTaughtLiveFromTheCamera", "[integration][hands]") {
  TempDir dir;
  // The same hold, long enough for the capture, played in real time by the server; 1.8 m away
  // so that the face is in the picture (the face tracker finds the person, then their hands).
  json scenario = json::parse(kHoldScenario);
  scenario["people"][0]["start"]["x"] = 1.8;
  scenario["duration_s"] = 30;
  scenario["script"][0]["duration_s"] = 29;
  std::ofstream(dir.file("hold.json")) << scenario.dump();
  HriServer server({"--db", dir.file("hri.db"), "--source", "sim:" + dir.file("hold.json")});
  auto templates = [&] {
    return get_json(server.port(), "/api/v1/health")["sensor"]["hands"]["posture_templates"]
        .get<int>();
  };
  const int generic = templates();
  CHECK(generic >= 12);
  auto r = post(server.port(), "/api/v1/users/ann/postures",
                {{"name", "stop"}, {"live", {{"duration_s", 1.5}}}});
  INFO(r.body);
  REQUIRE(r.status == 201);
  json created = json::parse(r.body);
  CHECK(created["taught_from"] == "live");
  CHECK(created["demonstrations"].get<int>() >= 3);
  // The server hands perception the person's new template (generic + ann's).
  for (int i = 0; i < 100 && templates() == generic; ++i) std::this_thread::sleep_for(50ms);
  CHECK(templates() == generic + 1);
  auto says = [&] {  // the teaching's own sentences
    const json said = get_json(server.port(), "/api/v1/events?type=robot.say");
    int n = 0;
    for (const auto& e : said["events"]) n += e.value("source", "") == "teaching";
    return n;
  };
  CHECK(says() == 1);  // "Please show me your stop posture now, and hold it."
  auto bad = post(server.port(), "/api/v1/users/ann/postures",
                  {{"name", "stop"}, {"live", {{"duration_s", 60}}}});
  CHECK(bad.status == 400);
  CHECK(says() == 1);  // a refused request asks nothing
  CHECK(server.stop_with(SIGTERM) == 0);
}
