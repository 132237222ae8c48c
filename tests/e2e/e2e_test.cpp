// The demo scenarios of issue 12, each played end to end through the real server in real time
// (tests/e2e/demo_run.h): the commands the navigation stack received, the robot's questions, and
// that `hri replay` reproduces every decision and `hri verify` passes. The scenarios are bundled
// (perception/sim/scenarios/demo_*.json) and described in tests/e2e/README.md.
#include <algorithm>
#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <fstream>
#include <string>
#include <thread>

#include "tests/e2e/demo_run.h"

using namespace hri;
using namespace hri::test;
using json = nlohmann::json;
using namespace std::chrono_literals;

namespace {

std::string said(const std::vector<std::string>& lines) {
  std::string out;
  for (const auto& l : lines) out += "  robot: " + l + "\n";
  return out;
}

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

// The navigation client's first delivery of `type`, or none.
const NavDelivery* first_delivery(const std::vector<NavDelivery>& ds, const std::string& type) {
  for (const auto& d : ds)
    if (d.type == type) return &d;
  return nullptr;
}

}  // namespace

TEST_CASE("Demo1BringMeThatCupPointedAtAmongTwoIdenticalCups", "[e2e]") {
  DemoRun run("demo_point_cup");
  const json issued = run.first("command.issued", 45s);
  INFO(said(run.robot_said()));
  REQUIRE_FALSE(issued.is_null());
  const json& p = issued["payload"];
  CHECK(p["action"] == "bring");
  REQUIRE(p["targets"].size() >= 1);
  CHECK(p["targets"][0]["id"] == "cup1");
  CHECK(p["confirmed"] == true);
  CHECK(p["steps"].size() >= 2);
  // The robot confirmed with the cup's id before acting.
  bool confirmed_id = false;
  for (const auto& s : run.robot_said())
    if (contains(s, "Do you want me to bring") && contains(s, "number 1")) confirmed_id = true;
  CHECK(confirmed_id);
  // The navigation stack received the command and its steps, and performed it.
  const json done = run.done_of(issued, 20s);
  CHECK_FALSE(done.is_null());
  const auto ds = run.deliveries();
  const NavDelivery* d = first_delivery(ds, "command.issued");
  REQUIRE(d != nullptr);
  CHECK(d->command_id == p["command_id"]);
  CHECK(d->envelope["payload"]["steps"] == p["steps"]);
  CHECK(run.finish() >= 3);
}

TEST_CASE("Demo2PickUpTheCupAsksWhichThenThePersonPoints", "[e2e]") {
  DemoRun run("demo_which_cup");
  const json issued = run.first("command.issued", 45s);
  const auto lines = run.robot_said();
  INFO(said(lines));
  REQUIRE_FALSE(issued.is_null());
  CHECK(issued["payload"]["action"] == "pick_up");
  CHECK(issued["payload"]["targets"][0]["id"] == "cup2");
  // The robot asked which cup before anything was pointed at, then confirmed the one shown.
  const json asks = run.events("dialogue.prompt");
  bool asked_which = false;
  for (const auto& a : asks)
    if (a["payload"]["kind"] == "ask_which" &&
        a["payload"]["candidates"] == json::array({"cup1", "cup2"}))
      asked_which = true;
  CHECK(asked_which);
  CHECK(std::count(lines.begin(), lines.end(), "Which cup do you want me to pick up?") == 1);
  CHECK(std::count(lines.begin(), lines.end(),
                   "Do you want me to pick up the white cup number 2?") == 1);
  CHECK_FALSE(run.done_of(issued, 20s).is_null());
  REQUIRE(first_delivery(run.deliveries(), "command.issued") != nullptr);
  CHECK(run.deliveries().size() == 1);
  CHECK(run.finish() >= 4);
}

TEST_CASE("Demo3TurnLeftWithTheVerbMissedIsInferredAndConfirmed", "[e2e]") {
  DemoRun run("demo_turn_left");
  const json issued = run.first("command.issued", 40s);
  const auto lines = run.robot_said();
  INFO(said(lines));
  REQUIRE_FALSE(issued.is_null());
  CHECK(issued["payload"]["action"] == "turn");
  CHECK(issued["payload"]["targets"][0]["id"] == "left");
  CHECK(issued["payload"]["confirmed"] == true);
  // The recogniser did not hear the mumbled verb: the words that reached fusion lack it, the
  // action was inferred from the direction and the robot asked before turning.
  const json heard = run.events("speech.utterance");
  REQUIRE_FALSE(heard.empty());
  std::string words;
  for (const auto& w : heard[0]["payload"]["words"]) words += w["text"].get<std::string>() + " ";
  INFO("heard: " << words);
  CHECK(contains(words, "left"));
  CHECK_FALSE(contains(words, "turn"));
  const json results = run.events("fusion.result");
  bool inferred = false;
  for (const auto& r : results)
    if (r["payload"]["action"]["how"] == "inferred" && r["payload"]["action"]["value"] == "turn")
      inferred = true;
  CHECK(inferred);
  CHECK(std::count(lines.begin(), lines.end(), "Do you want me to turn left?") == 1);
  CHECK_FALSE(run.done_of(issued, 20s).is_null());
  CHECK(run.finish() >= 3);
}

TEST_CASE("Demo4GoThereToAPointedFloorSpotThenGoToTheKitchen", "[e2e]") {
  DemoRun run("demo_go_there");
  json spot, kitchen;
  const auto deadline = std::chrono::steady_clock::now() + 60s;
  while ((spot.is_null() || kitchen.is_null()) && std::chrono::steady_clock::now() < deadline) {
    for (const auto& e : run.events("command.issued")) {
      const json& t = e["payload"]["targets"];
      if (t.empty()) continue;
      if (t[0]["kind"] == "spot") spot = e;
      if (t[0]["kind"] == "place" && t[0]["id"] == "kitchen") kitchen = e;
    }
    std::this_thread::sleep_for(250ms);
  }
  const auto lines = run.robot_said();
  INFO(said(lines));
  REQUIRE_FALSE(spot.is_null());
  REQUIRE_FALSE(kitchen.is_null());
  CHECK(spot["payload"]["action"] == "go_to");
  // The spot pointed at is (1.2, -1.6) on the floor, 1.9 m from the person.
  const double dx = spot["payload"]["targets"][0]["x"].get<double>() - 1.2;
  const double dy = spot["payload"]["targets"][0]["y"].get<double>() + 1.6;
  INFO("spot off by " << std::hypot(dx, dy) << " m");
  CHECK(std::hypot(dx, dy) < 0.6);
  CHECK(kitchen["payload"]["action"] == "go_to");
  CHECK(std::count(lines.begin(), lines.end(), "Do you want me to go to that spot?") == 1);
  CHECK(std::count(lines.begin(), lines.end(), "Do you want me to go to the kitchen?") == 1);
  CHECK_FALSE(run.done_of(kitchen, 20s).is_null());
  std::vector<std::string> delivered;
  for (const auto& d : run.deliveries()) delivered.push_back(d.command_id);
  CHECK(delivered == std::vector<std::string>{spot["payload"]["command_id"].get<std::string>(),
                                              kitchen["payload"]["command_id"].get<std::string>()});
  CHECK(run.finish() >= 6);
}

TEST_CASE("Demo5StopWhileACommandRunsReachesTheNavigationStackFirst", "[e2e]") {
  // Steps of 2 s: the command still runs when the person says "stop" and shows the stop hand.
  DemoRun run("demo_stop", 2000ms);
  const json stop = run.first("command.stop", 45s);
  const auto lines = run.robot_said();
  INFO(said(lines));
  REQUIRE_FALSE(stop.is_null());
  const json issued = run.events("command.issued");
  REQUIRE_FALSE(issued.empty());
  const std::string running = issued[0]["payload"]["command_id"];
  CHECK(issued[0]["payload"]["action"] == "bring");
  CHECK(stop["payload"]["stops"] == json::array({running}));
  const std::string mode = stop["payload"]["mode"];
  CHECK((mode == "speech" || mode == "posture"));
  // The running command was cancelled by the navigation stack, and nothing issued after the
  // stop is an ordinary command "stop".
  CHECK_FALSE(run.wait_for(
                     "command.cancelled",
                     [&](const json& e) { return e["payload"]["command_id"] == running; }, 10s)
                  .is_null());
  std::this_thread::sleep_for(4s);  // the stop hand is still held: no second command from it
  for (const auto& e : run.events("command.issued")) CHECK(e["payload"]["action"] != "stop");
  // The stop reached the navigation stack; its latency from the trigger's arrival in the log.
  const auto ds = run.deliveries();
  const NavDelivery* d = first_delivery(ds, "command.stop");
  REQUIRE(d != nullptr);
  const json trigger = run.events(mode == "speech" ? "speech.utterance" : "gesture.posture");
  std::int64_t trigger_recorded = 0;
  for (const auto& t : trigger)
    if (t["seq"].get<std::int64_t>() < stop["seq"].get<std::int64_t>())
      trigger_recorded = t["recorded_at"].get<std::int64_t>();
  const double latency_ms = (d->received_at_us - trigger_recorded) / 1000.0;
  const double stream_ms = (d->received_at_us - stop["recorded_at"].get<std::int64_t>()) / 1000.0;
  WARN("demo 5: stop by " << mode << ", trigger logged -> navigation stack " << latency_ms
                          << " ms (command.stop logged -> navigation stack " << stream_ms
                          << " ms)");
  CHECK(latency_ms < 500);
  CHECK(run.finish() >= 4);
}

TEST_CASE("Demo6AStrangerIsEnrolledByDialogueAndGreetedByNameOnReturn", "[e2e]") {
  // Steps of 5 s: her command still runs when she raises her own "stop".
  DemoRun run("demo_new_person", 5000ms);
  // Anna is offered enrolment and says yes and her name, heard in name mode; the robot repeats
  // the name it heard and keeps it only once she confirms (a misheard name is denied and said
  // again by the script).
  const json enrolled = run.first("user.enrolled", 60s);
  INFO(said(run.robot_said()));
  REQUIRE_FALSE(enrolled.is_null());
  CHECK(enrolled["payload"]["name"] == "Anna");
  CHECK(enrolled["payload"]["source"] == "dialogue");
  CHECK(enrolled["payload"]["height_m"].get<double>() == Approx(1.64).margin(0.1));
  const std::string anna = enrolled["user_id"];
  bool heard_in_name_mode = false;
  for (const auto& u : run.events("speech.utterance"))
    heard_in_name_mode |= u["payload"].value("mode", "") == "name";
  CHECK(heard_in_name_mode);
  bool confirmed = false;
  for (const auto& line : run.robot_said()) confirmed |= line == "Is your name Anna?";
  CHECK(confirmed);
  // Her face is learned while she looks at the robot.
  auto faces_of = [&](const std::string& user) {
    int n = 0;
    for (const auto& f : run.events("profile.face")) n += f.value("user_id", "") == user;
    return n;
  };
  for (int i = 0; i < 100 && faces_of(anna) < 5; ++i) std::this_thread::sleep_for(250ms);
  REQUIRE(faces_of(anna) >= 5);
  // A caregiver asks to teach her own "stop" live; the robot asks her to show it and she holds a
  // fist. The capture starts at her raised hand (it waits up to 10 s) and keeps shots of it; her
  // template reaches perception as a profile.postures event of hers.
  auto taught = http_request("127.0.0.1", run.port(), "POST", "/api/v1/users/" + anna + "/postures",
                             R"({"name": "stop", "live": {"duration_s": 4}})", {}, 30s);
  INFO(taught.body);
  REQUIRE(taught.status == 201);
  const json lesson = json::parse(taught.body);
  CHECK(lesson["taught_from"] == "live");
  CHECK(lesson["demonstrations"].get<int>() >= 3);
  bool her_stop = false;
  for (const auto& p : run.events("profile.postures"))
    her_stop |= p["seq"] == lesson["seq"] && p.value("user_id", "") == anna &&
                p["payload"].value("name", "") == "stop" &&
                p["payload"].value("taught_from", "") == "live";
  CHECK(her_stop);
  // Bob, a stranger, says no and nothing is kept; he holds up a fist, which is no stop of his;
  // then Anna comes back and is greeted by name.
  const json greeting = run.wait_for(
      "robot.say", [](const json& e) { return e["payload"]["text"] == "Hello, Anna."; }, 70s);
  REQUIRE_FALSE(greeting.is_null());
  CHECK(run.events("user.enrolled").size() == 1);
  bool declined = false;
  for (const auto& line : run.robot_said())
    declined |= contains(line, "I will not keep anything about you");
  CHECK(declined);
  // Her command is hers and reaches the navigation stack.
  const json go = run.wait_for(
      "command.issued", [](const json& e) { return e["payload"]["action"] == "go_to"; }, 30s);
  REQUIRE_FALSE(go.is_null());
  const std::string going = go["payload"]["command_id"];
  CHECK(go.value("user_id", "") == anna);
  CHECK(go["seq"].get<std::int64_t>() > greeting["seq"].get<std::int64_t>());
  // While it runs she raises her fist: her own "stop" stops it, and the stop reaches the
  // navigation stack, which cancels the command.
  const json stop = run.wait_for(
      "command.stop", [&](const json& e) { return e["payload"]["stops"] == json::array({going}); },
      30s);
  REQUIRE_FALSE(stop.is_null());
  CHECK(stop["payload"]["mode"] == "posture");
  CHECK(stop["payload"]["trigger"] == "stop");
  const json postures = run.events("gesture.posture");
  REQUIRE(stop["caused_by"].size() == 1);
  const json* by = nullptr;
  for (const auto& p : postures)
    if (p["seq"] == stop["caused_by"][0]) by = &p;
  REQUIRE(by != nullptr);
  CHECK((*by)["payload"]["name"] == "stop");
  CHECK((*by)["payload"]["owner"] == anna);
  CHECK(by->value("user_id", "") == anna);
  CHECK_FALSE(run.wait_for(
                     "command.cancelled",
                     [&](const json& e) { return e["payload"]["command_id"] == going; }, 15s)
                  .is_null());
  bool stop_delivered = false, go_delivered = false;
  for (const auto& d : run.deliveries()) {
    stop_delivered |= d.type == "command.stop" && d.seq == stop["seq"].get<std::int64_t>();
    go_delivered |= d.type == "command.issued" && d.command_id == going;
  }
  CHECK(stop_delivered);
  CHECK(go_delivered);
  // Any posture matched with a template of hers was on her hands; Bob's fist stopped nothing
  // (no stop between his arrival and her greeting).
  for (const auto& p : postures)
    if (p["payload"].value("owner", "") == anna) CHECK(p.value("user_id", "") == anna);
  std::int64_t bob_came = 0;
  for (const auto& a : run.events("person.appeared"))  // the first after her lesson
    if (a["seq"].get<std::int64_t>() > lesson["seq"].get<std::int64_t>()) {
      bob_came = a["seq"].get<std::int64_t>();
      break;
    }
  CHECK(bob_came > 0);
  bool bob_fist = false;
  for (const auto& p : postures) {
    const std::int64_t q = p["seq"];
    bob_fist |=
        q > bob_came && q < greeting["seq"].get<std::int64_t>() && p["payload"]["name"] == "fist";
  }
  CHECK(bob_fist);
  for (const auto& e : run.events("command.stop")) {
    const std::int64_t q = e["seq"];
    CHECK_FALSE((q > bob_came && q < greeting["seq"].get<std::int64_t>()));
  }
  CHECK(run.finish() >= 8);
}

TEST_CASE("TheLoopServeItselfPerformsTheSimulatedCommandsWithAccessControlOn", "[e2e]") {
  // No navigation client of the test's: serve's own reference client (config sim_navigation,
  // on by default for a sim: source) performs the scene's command under a navigation token.
  TempDir dir;
  const std::string db = dir.file("hri.db");
  HriServer server({"--db", db, "--source", "sim:demo_turn_left", "--auth", "on"});
  CHECK_THAT(server.output(), Catch::Contains("reference navigation client"));
  std::string admin;
  std::ifstream(db + ".admin-token") >> admin;
  REQUIRE_FALSE(admin.empty());
  const Headers auth = {{"Authorization", "Bearer " + admin}};
  json done;
  for (int i = 0; i < 160 && (done.is_null() || done.empty()); ++i) {
    auto r = http_request("127.0.0.1", server.port(), "GET",
                          "/api/v1/events?type=command.done&limit=10", "", auth);
    REQUIRE(r.status == 200);
    done = json::parse(r.body)["events"];
    std::this_thread::sleep_for(250ms);
  }
  REQUIRE_FALSE(done.empty());
  // Reported by a navigation principal, not by anyone else.
  CHECK(done[0]["source"].get<std::string>().rfind("token:", 0) == 0);
  auto tokens = http_request("127.0.0.1", server.port(), "GET", "/api/v1/tokens", "", auth);
  REQUIRE(tokens.status == 200);
  INFO(tokens.body);
  const json listed = json::parse(tokens.body);
  bool navigation = false;
  for (const auto& t : listed["tokens"])
    if (t["role"] == "navigation" && t["revoked"] == false) navigation = true;
  CHECK(navigation);
  CHECK(server.stop_with(SIGTERM) == 0);
}
