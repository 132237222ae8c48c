// Safety of motion on WS /api/v1/commands/stream (api/README.md "Heartbeat and stop
// acknowledgement"): a client that stops answering the heartbeat gets the robot stopped, an
// unacknowledged command.stop is sent again until acknowledged, POST /api/v1/commands/cancel
// cancels the running command (the dialogue's command.cancelled reaches the navigation stream).
#include <catch2/catch.hpp>
#include <chrono>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "api/api_server.h"
#include "fusion/commands.h"
#include "fusion/dialogue.h"
#include "storage/events/dialogue_events.h"
#include "storage/reducer_host.h"
#include "tests/api/loopback_server.h"
#include "tests/support/api_client.h"
#include "tests/test_util.h"

using namespace hri;
using namespace std::chrono_literals;
using json = nlohmann::json;

namespace {

ApiOptions safety_options(std::chrono::milliseconds heartbeat, std::chrono::milliseconds resend) {
  ApiOptions ao;
  ao.nav_heartbeat = heartbeat;
  ao.stop_resend = resend;
  return ao;
}

std::vector<std::unique_ptr<Reducer>> commands_and_dialogue() {
  std::vector<std::unique_ptr<Reducer>> r;
  r.push_back(std::make_unique<CommandsProjection>());
  r.push_back(std::make_unique<Dialogue>());
  return r;
}

// Access control off; the command projection and the dialogue running.
class SafetyServer {
 public:
  SafetyServer(std::chrono::milliseconds heartbeat, std::chrono::milliseconds resend)
      : server_(safety_options(heartbeat, resend), commands_and_dialogue()) {}
  std::uint16_t port() const { return server_.port(); }
  EventLog& log() { return server_.log(); }
  test::HttpResponse post(const std::string& target, const std::string& body = "{}") {
    return test::http_request("127.0.0.1", port(), "POST", target, body,
                              {{"Content-Type", "application/json"}});
  }
  void settle() { REQUIRE(server_.host().wait_applied(log().last_seq(), 5s)); }
  // Events of `type` in the log now.
  std::vector<Event> of(const std::string& type) {
    Query q;
    q.types = {type};
    auto r = log().read(q);
    REQUIRE(r.ok());
    return *r;
  }
  bool wait_for(const std::string& type, std::chrono::milliseconds timeout) {
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < until) {
      if (!of(type).empty()) return true;
      std::this_thread::sleep_for(20ms);
    }
    return false;
  }

 private:
  test::LoopbackServer server_;
};

Event utterance(std::vector<std::string> words) {
  Event e;
  e.type = "speech.utterance";
  e.session = "s1";
  e.occurred_at = now_micros();
  json w = json::array();
  for (const auto& t : words)
    w.push_back(
        {{"text", t}, {"confidence", 0.9}, {"start", e.occurred_at}, {"end", e.occurred_at}});
  e.payload = {
      {"words", w}, {"start", e.occurred_at}, {"end", e.occurred_at}, {"source", "external"}};
  return e;
}

}  // namespace

TEST_CASE("A navigation client that misses the heartbeat gets the robot stopped", "[safety]") {
  SafetyServer s(400ms, 0ms);
  {
    // WsClient answers pings only while it reads: not reading is missing the heartbeat.
    test::WsClient silent("127.0.0.1", s.port(), "/api/v1/commands/stream");
    REQUIRE(s.wait_for("command.stop", 5s));
  }
  auto requests = s.of("operator.request");
  REQUIRE(requests.size() == 1);
  CHECK(requests[0].payload["by"] == "watchdog");
  CHECK(requests[0].payload["reason"].get<std::string>().find("heartbeat") != std::string::npos);
  auto stops = s.of("command.stop");
  REQUIRE(stops.size() == 1);
  CHECK(stops[0].caused_by == std::vector<std::int64_t>{requests[0].seq});
}

TEST_CASE("A client that keeps reading answers the heartbeat and nothing is stopped", "[safety]") {
  SafetyServer s(400ms, 0ms);
  {
    test::WsClient reader("127.0.0.1", s.port(), "/api/v1/commands/stream");
    const auto until = std::chrono::steady_clock::now() + 1500ms;
    while (std::chrono::steady_clock::now() < until) (void)reader.read(100ms);
    CHECK_FALSE(reader.closed());
    CHECK(s.of("operator.request").empty());
  }  // closed politely: a client that says goodbye stops nothing either
  std::this_thread::sleep_for(600ms);
  CHECK(s.of("operator.request").empty());
  // A simulated-only client moves no real robot: losing it stops nothing.
  test::WsClient sim("127.0.0.1", s.port(), "/api/v1/commands/stream?mode=simulated");
  std::this_thread::sleep_for(1200ms);
  CHECK(s.of("operator.request").empty());
}

TEST_CASE("An unacknowledged stop is sent again until it is acknowledged", "[safety]") {
  SafetyServer s(0ms, 200ms);
  test::WsClient nav("127.0.0.1", s.port(), "/api/v1/commands/stream");
  REQUIRE(s.post("/api/v1/commands/stop", R"({"by":"test"})").status == 202);
  auto first = nav.read(5s);
  REQUIRE(first);
  const json stop = json::parse(*first);
  REQUIRE(stop["type"] == "command.stop");
  const std::string id = stop["payload"]["command_id"];
  auto again = nav.read(3s);
  REQUIRE(again);
  CHECK(json::parse(*again)["seq"] == stop["seq"]);
  // The dashboard sees it unacknowledged.
  auto c = test::http_request("127.0.0.1", s.port(), "GET", "/api/v1/commands/" + id);
  REQUIRE(c.status == 200);
  CHECK(json::parse(c.body)["status"] == "issued");

  REQUIRE(s.post("/api/v1/commands/" + id + "/accepted").status == 201);
  s.settle();
  // At most one re-send already in flight; then none.
  (void)nav.read(400ms);
  CHECK_FALSE(nav.read(1000ms));
}

TEST_CASE("POST /commands/cancel cancels the running command and the stream carries it",
          "[safety]") {
  SafetyServer s(0ms, 0ms);
  test::WsClient nav("127.0.0.1", s.port(), "/api/v1/commands/stream");
  REQUIRE(s.log().append({utterance({"turn", "left"})}).ok());
  auto issued = nav.read(5s);
  REQUIRE(issued);
  const json cmd = json::parse(*issued);
  REQUIRE(cmd["type"] == "command.issued");
  const std::string id = cmd["payload"]["command_id"];
  REQUIRE(s.post("/api/v1/commands/" + id + "/accepted").status == 201);
  REQUIRE(s.post("/api/v1/commands/cancel", R"({"by":"carer:jo"})").status == 202);
  auto msg = nav.read(5s);
  REQUIRE(msg);
  const json cancelled = json::parse(*msg);
  CHECK(cancelled["type"] == "command.cancelled");
  CHECK(cancelled["payload"]["command_id"] == id);
  CHECK(s.of("command.stop").empty());
  s.settle();
  auto c = test::http_request("127.0.0.1", s.port(), "GET", "/api/v1/commands/" + id);
  CHECK(json::parse(c.body)["status"] == "cancelled");
  // A report after the cancellation is refused (the command is final).
  CHECK(s.post("/api/v1/commands/" + id + "/done").status == 409);
}
