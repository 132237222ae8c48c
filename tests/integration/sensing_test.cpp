// Perception inside the real `hri serve`, read back over real loopback HTTP: a simulated person
// appears and leaves, the demo fallback writes its own log, an absent Kinect is a lost sensor
// rather than a dead server, and bad sources are clear errors.
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <thread>

#include "tests/integration/hri_process.h"
#include "tests/perception/sources/fakenect_dump.h"
#include "tests/support/api_client.h"
#include "tests/test_util.h"

using namespace hri;
using namespace hri::test;
using namespace std::chrono_literals;

namespace {

nlohmann::json events_of(std::uint16_t port, const std::string& types) {
  auto r = http_request("127.0.0.1", port, "GET", "/api/v1/events?limit=10000&type=" + types);
  REQUIRE(r.status == 200);
  return nlohmann::json::parse(r.body)["events"];
}

// Polls until an event of `type` whose payload field `key` equals `value` is in the log.
bool wait_for(std::uint16_t port, const std::string& type, const std::string& key,
              const std::string& value, std::chrono::seconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    for (const auto& e : events_of(port, type))
      if (key.empty() || e["payload"].value(key, "") == value) return true;
    std::this_thread::sleep_for(100ms);
  }
  return false;
}

}  // namespace

TEST_CASE("SimulatedPersonAppearsAndLeavesInTheServersLog", "[integration][sensing]") {
  TempDir dir;
  std::ofstream(dir.file("cfg.json")) << nlohmann::json{{"source_realtime", false}}.dump();
  HriServer server(
      {"--db", dir.file("hri.db"), "--config", dir.file("cfg.json"), "--source", "sim:presence"});
  REQUIRE(wait_for(server.port(), "sensor.status", "state", "ended", 120s));
  auto appeared = events_of(server.port(), "person.appeared");
  auto left = events_of(server.port(), "person.left");
  REQUIRE(appeared.size() == 1);
  REQUIRE(left.size() == 1);
  CHECK(appeared[0]["mode"] == "simulated");
  CHECK(appeared[0]["payload"]["person_id"] == left[0]["payload"]["person_id"]);
  CHECK(left[0]["payload"]["reason"] == "not_seen");
  CHECK(left[0]["occurred_at"].get<std::int64_t>() >
        appeared[0]["occurred_at"].get<std::int64_t>());
  auto tracked = events_of(server.port(), "face.tracked");
  CHECK(tracked.size() > 10);
  CHECK(server.stop_with(SIGTERM) == 0);
}

TEST_CASE("WithoutAKinectTheDemoPlaysIntoItsOwnLog", "[integration][sensing]") {
  TempDir dir;
  std::ofstream(dir.file("cfg.json"))
      << nlohmann::json{{"db", dir.file("robot.db")}, {"demo_db", dir.file("demo.db")}}.dump();
  HriServer server({"--config", dir.file("cfg.json"), "--source", "auto"});
  if (server.output().find("source kinect") != std::string::npos) {
    WARN("a Kinect is attached: the demo fallback cannot be tested on this machine");
    return;
  }
  CHECK_THAT(server.output(), Catch::Contains("demo"));
  REQUIRE(wait_for(server.port(), "sensor.status", "state", "started", 30s));
  auto started = events_of(server.port(), "sensor.status");
  CHECK(started[0]["payload"]["source"] == "sim:demo");
  CHECK(started[0]["mode"] == "simulated");
  auto health = http_request("127.0.0.1", server.port(), "GET", "/api/v1/health");
  REQUIRE(health.status == 200);
  auto sensor = nlohmann::json::parse(health.body)["sensor"];
  CHECK(sensor["source"] == "sim:demo");
  CHECK(sensor["state"] == "running");
  CHECK(server.stop_with(SIGTERM) == 0);
  CHECK(std::filesystem::exists(dir.file("demo.db")));
  CHECK_FALSE(std::filesystem::exists(dir.file("robot.db")));
}

TEST_CASE("AnAbsentKinectIsALostSensorAndTheServerRunsOn", "[integration][sensing]") {
  TempDir dir;
  HriServer server({"--db", dir.file("hri.db"), "--source", "kinect"});
  if (!wait_for(server.port(), "sensor.status", "state", "lost", 20s)) {
    // Only frames from a real device excuse the missing "lost".
    auto health = http_request("127.0.0.1", server.port(), "GET", "/api/v1/health");
    REQUIRE(health.status == 200);
    if (nlohmann::json::parse(health.body)["sensor"]["frames"].get<std::int64_t>() > 0) {
      WARN("a Kinect is attached and delivering frames: the no-device path cannot be tested");
      return;
    }
    FAIL("no sensor.status lost for an absent Kinect");
  }
  auto lost = events_of(server.port(), "sensor.status");
  CHECK_THAT(lost.back()["payload"]["message"].get<std::string>(), Catch::Contains("Kinect"));
  auto health = http_request("127.0.0.1", server.port(), "GET", "/api/v1/health");
  REQUIRE(health.status == 200);
  CHECK(nlohmann::json::parse(health.body)["sensor"]["state"] == "lost");
  CHECK(server.stop_with(SIGTERM) == 0);
}

TEST_CASE("BadSourcesAreClearStartUpErrors", "[integration][sensing]") {
  TempDir dir;
  auto r = run_hri({"serve", "--port", "0", "--db", dir.file("a.db"), "--source", "webcam"});
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.out, Catch::Contains("unknown source 'webcam'"));
  r = run_hri({"serve", "--port", "0", "--db", dir.file("a.db"), "--source",
               "recorded:" + dir.file("nothing-here")});
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.out, Catch::Contains("nothing-here"));
  std::filesystem::create_directories(dir.file("dump"));
  r = run_hri({"serve", "--port", "0", "--db", dir.file("a.db"), "--source",
               "fakenect:" + dir.file("dump")});
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.out, Catch::Contains("INDEX.txt"));
  std::ofstream(dir.file("bad.json")) << R"({"format": "hri-scenario/1", "script": [)";
  r = run_hri({"serve", "--port", "0", "--db", dir.file("a.db"), "--source",
               "sim:" + dir.file("bad.json")});
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.out, Catch::Contains("bad.json"));
}

TEST_CASE("FakenectDumpReplaysEndToEndIntoTheLog", "[integration][sensing][fakenect]") {
  TempDir dir;
  std::vector<DumpFrame> frames;
  for (int i = 0; i < 12; ++i)
    frames.push_back({i / 30.0, stripe_disparity(600 + i), pattern_rgb(i)});
  write_dump(dir.file("dump"), frames);
  HriServer server({"--db", dir.file("hri.db"), "--source", "fakenect:" + dir.file("dump")});
  REQUIRE(wait_for(server.port(), "sensor.status", "state", "ended", 60s));
  auto statuses = events_of(server.port(), "sensor.status");
  REQUIRE(statuses.size() == 2);
  CHECK(statuses[0]["payload"]["state"] == "started");
  CHECK(statuses[0]["payload"]["source"] == "fakenect:" + dir.file("dump"));
  CHECK(statuses[1]["mode"] == "replay");
  CHECK(statuses[1]["payload"]["frames"] == 12);
  CHECK(statuses[1]["payload"]["width"] == 640);
  CHECK(server.stop_with(SIGTERM) == 0);
}

TEST_CASE("ACorruptFrameInARecordingIsReportedAndTheStreamAndServerGoOn",
          "[integration][sensing]") {
  TempDir dir;
  const std::string rec = dir.file("rec");
  auto made = run_hri({"record", "--source", "sim:presence", "--out", rec, "--frames", "20"});
  REQUIRE(made.exit_code == 0);
  // Frame 5's colour becomes garbage and frame 9's depth disappears.
  std::ofstream(rec + "/color/000005.png", std::ios::trunc) << "not a png";
  std::filesystem::remove(rec + "/depth/000009.png");
  std::ofstream(dir.file("cfg.json")) << nlohmann::json{{"source_realtime", false}}.dump();
  HriServer server({"--db", dir.file("hri.db"), "--config", dir.file("cfg.json"), "--source",
                    "recorded:" + rec});
  REQUIRE(wait_for(server.port(), "sensor.status", "state", "ended", 60s));
  auto statuses = events_of(server.port(), "sensor.status");
  bool named = false;
  for (const auto& s : statuses)
    if (s["payload"]["state"] == "error")
      named = named ||
              s["payload"]["message"].get<std::string>().find("000005.png") != std::string::npos;
  CHECK(named);
  CHECK(statuses.back()["payload"]["state"] == "ended");
  CHECK(statuses.back()["payload"]["frames"] == 18);
  CHECK(statuses.back()["payload"]["bad_frames"] == 2);
  CHECK(http_request("127.0.0.1", server.port(), "GET", "/api/v1/health").status == 200);
  CHECK(server.stop_with(SIGTERM) == 0);
}
