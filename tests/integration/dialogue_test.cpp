// The dialogue reducer inside the real `hri serve`, driven over real loopback HTTP with posted
// input events (the Pointing and Speech issues' recognisers are not needed for this): the host's
// live clock.tick ends the wait for a late gesture, a question is asked, a pointing answers it, a
// yes issues the command; derived types stay unwritable through the API.
#include <sys/wait.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <fstream>
#include <thread>

#include "storage/events/event.h"
#include "tests/integration/hri_process.h"
#include "tests/support/api_client.h"
#include "tests/test_util.h"

using namespace hri;
using namespace hri::test;

namespace {

nlohmann::json event(const std::string& type, Micros at, nlohmann::json payload) {
  return {{"type", type},
          {"occurred_at", at},
          {"source", "it"},
          {"session", "it"},
          {"payload", std::move(payload)}};
}

nlohmann::json utterance(Micros start, const std::vector<std::string>& words) {
  nlohmann::json w = nlohmann::json::array();
  Micros t = start;
  for (const auto& text : words) {
    w.push_back({{"text", text}, {"confidence", 0.9}, {"start", t}, {"end", t + 280000}});
    t += 300000;
  }
  return event(
      "speech.utterance", start,
      {{"words", w}, {"start", start}, {"end", t}, {"source", "external"}, {"person_id", "p1"}});
}

int post(std::uint16_t port, const nlohmann::json& e) {
  return http_request("127.0.0.1", port, "POST", "/api/v1/events", e.dump()).status;
}

// Waits for the next event of `type` on the stream; its payload, or null on timeout.
nlohmann::json next_of(WsClient& ws, const std::string& type,
                       std::chrono::milliseconds timeout = std::chrono::seconds(10)) {
  const auto until = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < until) {
    auto m = ws.read(std::chrono::milliseconds(200));
    if (!m) continue;
    auto e = nlohmann::json::parse(*m);
    if (e.value("type", "") == type) return e;
  }
  return nullptr;
}

}  // namespace

TEST_CASE("AskWhichThenPointThenYesIssuesTheCommandOverHttp", "[integration][dialogue]") {
  TempDir dir;
  HriServer server({"--db", dir.file("hri.db")});
  const std::uint16_t port = server.port();
  WsClient ws("127.0.0.1", port, "/api/v1/stream?after=0");

  const Micros now = now_micros();
  for (auto [id, y] : {std::pair{"cup1", 0.5}, std::pair{"cup2", -0.5}})
    REQUIRE(post(port, event("object.registered", now - 5'000'000,
                             {{"object_id", id},
                              {"type", "cup"},
                              {"colour", "red"},
                              {"position", {{"x", 1.0}, {"y", y}, {"z", 0.72}}}})) == 201);
  // "pick up the cup" ended 0.3 s ago: the reducer waits 1.5 s of event time for a gesture, and
  // the host's clock.tick ends the wait when nothing else arrives.
  REQUIRE(post(port, utterance(now - 1'500'000, {"pick", "up", "the", "cup"})) == 201);
  auto tick = next_of(ws, "clock.tick");
  REQUIRE_FALSE(tick.is_null());
  auto ask = next_of(ws, "dialogue.prompt");
  REQUIRE_FALSE(ask.is_null());
  CHECK(ask["payload"]["kind"] == "ask_which");
  CHECK(ask["payload"]["text"] == "Which cup do you want me to pick up?");
  CHECK(ask["payload"]["candidates"] == nlohmann::json::array({"cup1", "cup2"}));
  CHECK(ask["source"] == "reducer:dialogue");
  auto asked = next_of(ws, "robot.say");  // the question, spoken
  REQUIRE_FALSE(asked.is_null());
  CHECK(asked["payload"]["kind"] == "question");

  // Point at cup1 (from the eyes at 2.3, 0, 1.6 to its centre).
  const double dx = 1.0 - 2.3, dy = 0.5, dz = 0.77 - 1.6;
  const double n = std::sqrt(dx * dx + dy * dy + dz * dz);
  const Micros pointed = now_micros();
  REQUIRE(post(port, event("pointing.vector", pointed,
                           {{"person_id", "p1"},
                            {"method", "eye_hand"},
                            {"hand", "right"},
                            {"origin", {{"x", 1.95}, {"y", 0.13}, {"z", 1.38}}},
                            {"eye", {{"x", 2.3}, {"y", 0.0}, {"z", 1.6}}},
                            {"direction", {{"x", dx / n}, {"y", dy / n}, {"z", dz / n}}},
                            {"duration_s", 1.2},
                            {"quality", 0.9},
                            {"output_at", pointed + 1'200'000}})) == 201);
  auto confirm = next_of(ws, "robot.say");
  REQUIRE_FALSE(confirm.is_null());
  CHECK(confirm["payload"]["text"] == "Do you want me to pick up the red cup number 1?");

  // The reference navigation stack, as its own process: it performs the first command it gets.
  int fds[2];
  REQUIRE(pipe(fds) == 0);
  const pid_t nav =
      detail::spawn({"nav-client", "--url", "http://127.0.0.1:" + std::to_string(port), "--once",
                     "--step-ms", "50"},
                    fds[1]);
  close(fds[1]);
  std::string nav_out;
  detail::read_some(fds[0], &nav_out, std::chrono::milliseconds(500));  // let it connect

  REQUIRE(post(port, utterance(now_micros(), {"yes"})) == 201);
  auto issued = next_of(ws, "command.issued");
  REQUIRE_FALSE(issued.is_null());
  CHECK(issued["payload"]["action"] == "pick_up");
  CHECK(issued["payload"]["targets"][0]["id"] == "cup1");
  CHECK(issued["payload"]["confirmed"] == true);
  CHECK_FALSE(issued["caused_by"].empty());

  // It reports accepted, a progress per step, done; the robot holds the cup afterwards.
  auto done = next_of(ws, "command.done");
  REQUIRE_FALSE(done.is_null());
  CHECK(done["payload"]["command_id"] == issued["payload"]["command_id"]);
  nlohmann::json finished;
  for (int i = 0; i < 5 && finished.is_null(); ++i) {
    auto st = next_of(ws, "robot.status");
    if (!st.is_null() && st["payload"]["state"] == "finished") finished = st;
  }
  REQUIRE_FALSE(finished.is_null());
  CHECK(finished["payload"]["holding"] == "cup1");
  int status = 0;
  for (int i = 0; i < 100 && waitpid(nav, &status, WNOHANG) == 0; ++i)
    detail::read_some(fds[0], &nav_out, std::chrono::milliseconds(100));
  while (detail::read_some(fds[0], &nav_out, std::chrono::milliseconds(50))) {
  }
  close(fds[0]);
  INFO(nav_out);
  CHECK(WIFEXITED(status));
  CHECK(nav_out.find("done") != std::string::npos);
  auto cmd = http_request("127.0.0.1", port, "GET",
                          "/api/v1/commands/" + issued["payload"]["command_id"].get<std::string>());
  REQUIRE(cmd.status == 200);
  CHECK(nlohmann::json::parse(cmd.body)["status"] == "done");

  // The decision explains itself.
  auto why = http_request("127.0.0.1", port, "GET",
                          "/api/v1/decisions/" + std::to_string(ask["seq"].get<std::int64_t>()));
  REQUIRE(why.status == 200);
  CHECK(why.body.find("Which cup") != std::string::npos);

  // The decisions are derived: nobody may post them.
  auto forged = issued;
  forged.erase("seq");
  forged.erase("id");
  forged.erase("hash");
  forged.erase("recorded_at");
  CHECK(post(port, forged) == 403);
  CHECK(server.stop_with(SIGTERM) == 0);

  // Replaying the recorded session re-derives every decision byte for byte.
  auto replay = run_hri({"replay", "--db", dir.file("hri.db")});
  INFO(replay.out);
  CHECK(replay.exit_code == 0);
  const std::string last = replay.last_line();
  CHECK(last.rfind("replay: ", 0) == 0);
  CHECK(last.find(" decisions, 0 differ") != std::string::npos);
  CHECK(std::stoi(last.substr(8)) >= 10);
}

TEST_CASE("TheStopRouteStopsAtOnceAndRecordsWhoPressedIt", "[integration][dialogue][stop]") {
  TempDir dir;
  HriServer server({"--db", dir.file("hri.db")});
  const std::uint16_t port = server.port();
  WsClient ws("127.0.0.1", port, "/api/v1/commands/stream?after=0");
  auto r = http_request("127.0.0.1", port, "POST", "/api/v1/commands/stop",
                        nlohmann::json{{"by", "carer:jo"}}.dump());
  REQUIRE(r.status == 202);
  auto stop = next_of(ws, "command.stop");
  REQUIRE_FALSE(stop.is_null());
  CHECK(stop["payload"]["mode"] == "api");
  CHECK(stop["payload"]["trigger"] == "carer:jo");
  CHECK(stop["caused_by"][0] == nlohmann::json::parse(r.body)["seq"]);
  CHECK(http_request("127.0.0.1", port, "POST", "/api/v1/commands/stop", "{\"by\": 3}").status ==
        400);
  CHECK(http_request("127.0.0.1", port, "GET", "/api/v1/commands/stop", "").status == 405);
}

TEST_CASE("ServeRefusesACommandTableNamingAnUnknownClass", "[integration][dialogue][cli]") {
  TempDir dir;
  const std::string table = dir.file("table.json");
  {
    std::ofstream out(table);
    out << R"({"format":"hri-command-table/1","actions":[{"name":"fly","words":["fly"],"needs":["sky"]}]})";
  }
  const std::string config = dir.file("config.json");
  {
    std::ofstream out(config);
    out << nlohmann::json{{"command_table", table}}.dump();
  }
  auto r = run_hri(
      {"serve", "--db", dir.file("hri.db"), "--source", "none", "--port", "0", "--config", config},
      std::chrono::seconds(30));
  CHECK(r.exit_code == 1);
  CHECK(r.out.find("/actions/0/needs/0") != std::string::npos);
  CHECK(r.out.find("unknown class") != std::string::npos);
  CHECK(r.out.find("table.json") != std::string::npos);
}
