// The server's perception wiring for attention and the moving camera, with real logs, the real
// simulator and a real in-process API: the camera_mount option; frames from a fixed camera on a
// robot that moved give room positions moved by the robot's pose; gaze.sample events posted
// through POST /api/v1/events reach the attention stage and come back as an attention.vector,
// and a sample the stage refuses is counted, not dropped silently.
#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <thread>

#include "api/api_server.h"
#include "perception/pipeline.h"
#include "perception/source.h"
#include "server/config.h"
#include "server/sensing.h"
#include "storage/event_log.h"
#include "storage/events/pointing_events.h"
#include "storage/events/sensing_events.h"
#include "tests/support/api_client.h"
#include "tests/test_util.h"

using namespace hri;
using namespace std::chrono_literals;
using nlohmann::json;

namespace {

std::unique_ptr<EventLog> open_log(const test::TempDir& dir, const std::string& name) {
  LogOptions lo;
  lo.path = dir.file(name);
  lo.checkpoint_every = 0;
  auto log = EventLog::open(lo);
  REQUIRE(log.ok());
  return std::move(*log);
}

std::vector<Event> read_all(EventLog& log, const std::string& type) {
  Query q;
  q.types = {type};
  q.limit = 1000000;
  auto r = log.read(q);
  REQUIRE(r.ok());
  return *r;
}

// Waits until the log holds an event of `type` matching `pred`.
template <typename Pred>
bool wait_for(EventLog& log, const std::string& type, Pred pred, std::chrono::seconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    for (const Event& e : read_all(log, type))
      if (pred(e)) return true;
    std::this_thread::sleep_for(100ms);
  }
  return false;
}

std::unique_ptr<FrameSource> sim(const std::string& scenario, bool realtime, bool loop) {
  SourceOptions so;
  so.realtime = realtime;
  so.loop = loop;
  so.fast_speech = true;
  so.seed = 1;
  auto s = open_source("sim:" + scenario, so);
  REQUIRE(s.ok());
  return std::move(*s);
}

PerceptionOptions quiet_options() {
  PerceptionOptions po;
  po.session = "test";
  po.presence.id_seed = 1;
  po.hands.enabled = false;  // not needed here; keeps the runs short
  return po;
}

}  // namespace

TEST_CASE("camera_mount is null by default, takes partial objects and names bad keys",
          "[server][config]") {
  auto c = Config::from_json(json::object());
  REQUIRE(c.ok());
  CHECK_FALSE(c->camera_mount);
  CHECK(c->to_json()["camera_mount"].is_null());
  c = Config::from_json({{"camera_mount", {{"x", 0.1}, {"yaw_deg", 180}, {"tilt_deg", 10}}}});
  REQUIRE(c.ok());
  REQUIRE(c->camera_mount);
  CHECK(c->camera_mount->x == 0.1);
  CHECK(c->camera_mount->height_m == 1.0);  // CameraMount's default
  CHECK(c->camera_mount->yaw_deg == 180);
  auto again = Config::from_json(c->to_json());
  REQUIRE(again.ok());
  CHECK(again->to_json() == c->to_json());
  auto bad = Config::from_json({{"camera_mount", {{"z", 1}}}});
  CHECK(bad.status().field() == "/camera_mount/z");
  bad = Config::from_json({{"camera_mount", {{"height_m", "high"}}}});
  CHECK(bad.status().field() == "/camera_mount/height_m");
  bad = Config::from_json({{"camera_mount", 3}});
  CHECK(bad.status().field() == "/camera_mount");
  CHECK(Config::from_json({{"camera_mount", nullptr}}).ok());
}

TEST_CASE("RobotPoses composes the robot's pose at the frame time with the mount",
          "[server][camera]") {
  CameraMount m;
  m.x = 0.2;
  m.height_m = 1.2;
  m.yaw_deg = 10;
  m.tilt_deg = 15;
  RobotPoses poses(m);
  auto pose = [](Micros at, double x, double y, double yaw) {
    Event e;
    e.type = kRobotPose;
    e.occurred_at = at;
    e.payload = RobotPose{x, y, yaw};
    return e;
  };
  poses.apply(pose(1000, 1.0, 2.0, 90));
  poses.apply(pose(2000, 3.0, 0.0, 0));
  CameraModel cam;
  REQUIRE(poses.camera_at(1500, &cam));
  // The mount's 0.2 m forward, turned by the robot's 90°: +y.
  CHECK(cam.x == Approx(1.0).margin(1e-9));
  CHECK(cam.y == Approx(2.2));
  CHECK(cam.height_m == Approx(1.2));
  CHECK(cam.yaw == Approx(100 * M_PI / 180));
  CHECK(cam.tilt == Approx(15 * M_PI / 180));
  REQUIRE(poses.camera_at(2500, &cam));
  CHECK(cam.x == Approx(3.2));
  CHECK(cam.fx == 525.0);  // intrinsics untouched
  CHECK(poses.poses() == 2);
}

TEST_CASE("A robot that moved moves the room positions of what a fixed camera sees",
          "[server][camera][sim]") {
  test::TempDir dir;
  // Without a mount: the simulator's own camera (room origin, 1.0 m up, level).
  auto plain_log = open_log(dir, "plain.db");
  {
    Sensing plain(*plain_log);
    REQUIRE(plain.start(sim("presence", false, false), quiet_options()).ok());
    REQUIRE(wait_for(
        *plain_log, kSensorStatus,
        [](const Event& e) { return e.payload.value("state", "") == "ended"; }, 120s));
    plain.stop();
  }
  // The same camera on a robot at (1.0, 0.5) turned 90°, posted before perception starts.
  auto moved_log = open_log(dir, "moved.db");
  Event p;
  p.type = kRobotPose;
  p.source = "nav";
  p.session = "test";
  p.occurred_at = 1;  // before every frame
  p.payload = RobotPose{1.0, 0.5, 90};
  REQUIRE(moved_log->append({p}).ok());
  {
    Sensing moved(*moved_log);
    REQUIRE(moved.start(sim("presence", false, false), quiet_options(), CameraMount{}).ok());
    REQUIRE(wait_for(
        *moved_log, kSensorStatus,
        [](const Event& e) { return e.payload.value("state", "") == "ended"; }, 120s));
    CHECK(moved.status_json()["camera"]["frames_posed"].get<std::int64_t>() > 100);
    moved.stop();
  }
  const auto a = read_all(*plain_log, kFaceTracked), b = read_all(*moved_log, kFaceTracked);
  REQUIRE(a.size() > 10);
  REQUIRE(a.size() == b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    const auto fa = a[i].payload.get<FaceTracked>(), fb = b[i].payload.get<FaceTracked>();
    INFO("face.tracked " << i << " frame " << fa.frame);
    REQUIRE(fa.frame == fb.frame);
    // Rotated by 90° about z ((x, y) → (−y, x)) and shifted by (1.0, 0.5); height unchanged.
    CHECK(fb.position.x == Approx(1.0 - fa.position.y).margin(0.002));
    CHECK(fb.position.y == Approx(0.5 + fa.position.x).margin(0.002));
    CHECK(fb.position.z == Approx(fa.position.z).margin(0.002));
    CHECK(fb.camera_position.z == Approx(fa.camera_position.z).margin(0.002));
  }
}

TEST_CASE("gaze.sample posted through the API becomes an attention.vector",
          "[server][attention][sim]") {
  test::TempDir dir;
  auto log = open_log(dir, "hri.db");
  Sensing sensing(*log);
  // The scenario loops in real time, so frames (and with them the stage) keep coming.
  REQUIRE(sensing.start(sim("presence", true, true), quiet_options()).ok());
  ApiOptions ao;
  ao.bind = "127.0.0.1";
  ao.port = 0;
  ao.version = "test";
  ApiServer api(ao, *log, nullptr);
  REQUIRE(api.start().ok());

  // 1.5 s looking one way at 30 Hz, then 0.3 s another way: one group, ended by the turn.
  const Micros t0 = now_micros() - 3'000'000;
  auto gaze_json = [&](int i, double y) {
    GazeSample g;
    g.person_id = "tracked-1";
    g.tracker = "facelab";
    g.head_position = {2.0, 0.0, 1.6};
    g.eye_position = {1.93, 0.0, 1.62};
    g.head_direction = {-1, y, -0.2};
    g.head_confidence = 0.9;
    g.gaze_direction = {-1, y, -0.25};
    g.gaze_confidence = 0.7;
    g.delay_ms = 60;
    return json{{"type", kGazeSample},
                {"session", "tracker"},
                {"source", "facelab"},
                {"occurred_at", t0 + i * 33333},
                {"payload", g}};
  };
  json batch = json::array();
  for (int i = 0; i < 45; ++i) batch.push_back(gaze_json(i, 0.1));
  for (int i = 45; i < 54; ++i) batch.push_back(gaze_json(i, -0.5));
  // Valid for the schema, refused by the stage: both directions are zero vectors.
  json zero = gaze_json(60, 0);
  zero["payload"]["head_direction"] = {{"x", 0}, {"y", 0}, {"z", 0}};
  zero["payload"]["gaze_direction"] = {{"x", 0}, {"y", 0}, {"z", 0}};
  batch.push_back(zero);
  auto r = test::http_request("127.0.0.1", api.port(), "POST", "/api/v1/events", batch.dump());
  INFO(r.body);
  REQUIRE(r.status == 201);

  REQUIRE(wait_for(
      *log, kAttentionVector,
      [](const Event& e) { return e.payload.value("source", "") == "gaze_tracker"; }, 30s));
  Event got;
  for (const Event& e : read_all(*log, kAttentionVector))
    if (e.payload.value("source", "") == "gaze_tracker") got = e;
  const auto v = got.payload.get<AttentionVector>();
  CHECK(v.person_id == "tracked-1");
  CHECK(v.duration_s == Approx(46 * 0.033333).margin(0.001));
  CHECK(v.output_at == t0 + 47 * 33333);
  CHECK(got.occurred_at == v.output_at - std::llround(v.duration_s * 1e6));
  CHECK(got.mode == Mode::kSimulated);  // stamped with perception's session and mode
  const json st = sensing.status_json();
  INFO(st.dump());
  CHECK(st["gaze"]["samples"] == 54);
  CHECK(st["gaze"]["refused"] == 1);
  api.stop();
  sensing.stop();
}
