// `hri replay` and the replay API with the real binary: POST/GET /api/v1/replays over loopback
// HTTP, a job's progress over WS /api/v1/replays/{id}/stream, an uploaded export, and the CLI's
// last line and exit code on a log whose recorded decision no reducer re-derives.
#include <catch2/catch.hpp>
#include <fstream>
#include <sstream>

#include "storage/event_log.h"
#include "tests/integration/hri_process.h"
#include "tests/support/api_client.h"
#include "tests/test_util.h"

using namespace hri;
using namespace hri::test;

namespace {

std::string samples_json(int first, int n) {
  nlohmann::json batch = nlohmann::json::array();
  for (int i = first; i < first + n; ++i)
    batch.push_back({{"type", "test.sample"},
                     {"occurred_at", 1'700'000'000'000'000 + i},
                     {"source", "it"},
                     {"session", "it"},
                     {"payload", {{"n", i}}}});
  return batch.dump();
}

nlohmann::json post_replay(std::uint16_t port, const std::string& target, const std::string& body,
                           int want = 202) {
  auto r = http_request("127.0.0.1", port, "POST", target, body);
  INFO(r.body);
  REQUIRE(r.status == want);
  return nlohmann::json::parse(r.body);
}

// Reads a job's stream to its end: every message, parsed.
std::vector<nlohmann::json> read_stream(WsClient& ws) {
  std::vector<nlohmann::json> out;
  while (auto m = ws.read(std::chrono::seconds(60))) out.push_back(nlohmann::json::parse(*m));
  return out;
}

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

TEST_CASE("ReplayJobsRunOverHttpAndStreamTheirProgress", "[integration][replay]") {
  TempDir dir;
  const std::string db = dir.file("hri.db");
  HriServer server({"--db", db, "--schema-dir", schema_dir()});
  const auto port = server.port();
  for (int b = 0; b < 4; ++b) {
    auto r =
        http_request("127.0.0.1", port, "POST", "/api/v1/events", samples_json(1 + b * 5000, 5000));
    REQUIRE(r.status == 201);
  }

  // The first job keeps the worker busy while the second one's stream connects.
  auto first = post_replay(port, "/api/v1/replays", "");
  auto second = post_replay(port, "/api/v1/replays", R"({"from":1,"to":15000})");
  CHECK(second["state"] == "queued");
  const std::string id = second["id"];
  WsClient ws("127.0.0.1", port, "/api/v1/replays/" + id + "/stream");
  auto messages = read_stream(ws);
  CHECK(ws.closed());
  CHECK(ws.close_code() == 1000);
  REQUIRE(messages.size() >= 2);
  CHECK(messages.front()["type"] == "state");
  CHECK(messages.front()["job"]["id"] == id);
  const nlohmann::json& result = messages.back();
  REQUIRE(result["type"] == "result");
  CHECK(result["job"]["state"] == "done");
  CHECK(result["job"]["counts"]["mismatches"] == 0);
  CHECK(result["job"]["result"]["to"] == 15000);
  CHECK(result["job"]["result"]["events"] == 15000);
  CHECK(result["job"]["verify"]["ok"] == true);
  std::int64_t progress = 0, last_applied = 0;
  for (const auto& m : messages) {
    if (m["type"] != "progress") continue;
    ++progress;
    CHECK(m["applied"].get<std::int64_t>() >= last_applied);
    last_applied = m["applied"];
    CHECK(m["total"] == 15000);
  }
  CHECK(progress >= 10);  // about every 1% (or 100 ms) of 15000 events

  auto got = http_request("127.0.0.1", port, "GET", "/api/v1/replays/" + id);
  REQUIRE(got.status == 200);
  auto job = nlohmann::json::parse(got.body);
  CHECK(job["state"] == "done");
  CHECK(job["result"]["differences"] == nlohmann::json::array());
  CHECK(job["result"]["kind"] == "log");

  auto list = http_request("127.0.0.1", port, "GET", "/api/v1/replays");
  REQUIRE(list.status == 200);
  auto jobs = nlohmann::json::parse(list.body)["replays"];
  REQUIRE(jobs.size() == 2);
  CHECK(jobs[0]["id"] == id);  // newest first
  CHECK(jobs[1]["id"] == first["id"]);
  CHECK_FALSE(jobs[0].contains("result"));

  // A finished job's stream gives its state and result at once.
  WsClient again("127.0.0.1", port, "/api/v1/replays/" + id + "/stream");
  auto replayed = read_stream(again);
  REQUIRE(replayed.size() == 2);
  CHECK(replayed[1]["job"]["counts"] == job["counts"]);

  // An uploaded export file.
  auto ex = run_hri({"export", "--db", db, "--to", "1000", "--out", dir.file("part.db")});
  REQUIRE(ex.exit_code == 0);
  auto up = post_replay(port, "/api/v1/replays?upload=1", read_file(dir.file("part.db")));
  WsClient upload_ws("127.0.0.1", port,
                     "/api/v1/replays/" + up["id"].get<std::string>() + "/stream");
  auto up_messages = read_stream(upload_ws);
  REQUIRE_FALSE(up_messages.empty());
  const auto& up_job = up_messages.back()["job"];
  CHECK(up_job["state"] == "done");
  CHECK(up_job["source"] == "upload");
  CHECK(up_job["result"]["kind"] == "export");
  CHECK(up_job["result"]["exported_range"] == "1..1000");
  CHECK(up_job["result"]["path"] == "upload");
  CHECK(up_job["counts"]["events"] == 1000);

  // Bad requests name the problem.
  auto bad = post_replay(port, "/api/v1/replays", R"({"from":50,"to":2})", 400);
  CHECK(bad["error"]["field"] == "/from");
  bad = post_replay(port, "/api/v1/replays", R"({"to":99999999})", 400);
  CHECK(bad["error"]["field"] == "/to");
  bad = post_replay(port, "/api/v1/replays", R"({"since":3})", 400);
  CHECK(bad["error"]["field"] == "/since");
  bad = post_replay(port, "/api/v1/replays?upload=1", "", 400);
  auto garbage = post_replay(port, "/api/v1/replays?upload=1", "not a database, only words");
  WsClient garbage_ws("127.0.0.1", port,
                      "/api/v1/replays/" + garbage["id"].get<std::string>() + "/stream");
  auto g = read_stream(garbage_ws);
  REQUIRE_FALSE(g.empty());
  CHECK(g.back()["job"]["state"] == "failed");
  CHECK_THAT(g.back()["job"]["error"].get<std::string>(), Catch::Contains("the uploaded file"));
  CHECK(http_request("127.0.0.1", port, "GET", "/api/v1/replays/no-such-job").status == 404);
  CHECK(http_request("127.0.0.1", port, "DELETE", "/api/v1/replays").status == 405);
  CHECK(http_request("127.0.0.1", port, "GET", "/api/v1/replays/" + id + "/stream").status == 400);
  CHECK_THROWS_WITH(WsClient("127.0.0.1", port, "/api/v1/replays/no-such-job/stream"),
                    Catch::Contains("404"));
  CHECK(server.stop_with(SIGTERM) == 0);
}

TEST_CASE("ReplayCliPrintsEachDifferenceAndExitsOneWhenADecisionDiffers", "[integration][cli]") {
  TempDir dir;
  const std::string db = dir.file("hri.db");
  {
    HriServer server({"--db", db, "--schema-dir", schema_dir()});
    REQUIRE(http_request("127.0.0.1", server.port(), "POST", "/api/v1/events", samples_json(1, 20))
                .status == 201);
    REQUIRE(server.stop_with(SIGTERM) == 0);
  }
  std::ofstream(dir.file("cfg.json")) << nlohmann::json{{"schema_dir", schema_dir()}}.dump();
  auto same = run_hri({"replay", "--db", db, "--config", dir.file("cfg.json")});
  INFO(same.out);
  CHECK(same.exit_code == 0);
  CHECK(same.last_line() == "replay: 0 decisions, 0 differ");

  // A decision in the log that no reducer derives (as if the log had been written by another
  // reducer set): recorded, not re-derived.
  std::int64_t ghost_seq = 0;
  {
    LogOptions lo;
    lo.path = db;
    auto log = EventLog::open(lo, test::catalogue());
    REQUIRE(log.ok());
    Event d;
    d.type = "test.decision";
    d.source = "reducer:ghost";
    d.session = "it";
    d.occurred_at = 1'700'000'000'000'005;
    d.caused_by = {5};
    d.payload = {{"count", 7}};
    auto r = (*log)->append({d});
    REQUIRE(r.ok());
    ghost_seq = r->seqs.at(0);
  }
  auto differs = run_hri({"replay", "--db", db, "--config", dir.file("cfg.json")});
  INFO(differs.out);
  CHECK(differs.exit_code == 1);
  CHECK(differs.last_line() == "replay: 1 decisions, 1 differ");
  CHECK_THAT(differs.out,
             Catch::Contains("missing seq " + std::to_string(ghost_seq) + "  test.decision"));
  CHECK_THAT(differs.out, Catch::Contains("recorded, not re-derived: payload {\"count\":7}"));

  // --to before it: out of range.
  auto before = run_hri({"replay", "--db", db, "--to", std::to_string(ghost_seq - 1)});
  CHECK(before.exit_code == 0);
  CHECK(before.last_line() == "replay: 0 decisions, 0 differ");

  auto json = run_hri({"replay", "--db", db, "--from", std::to_string(ghost_seq), "--json"});
  CHECK(json.exit_code == 1);
  const std::string body = json.out.substr(0, json.out.rfind("replay:"));
  auto report = nlohmann::json::parse(body);
  CHECK(report["missing"] == 1);
  CHECK(report["differences"][0]["recorded"]["payload"]["count"] == 7);

  auto missing = run_hri({"replay", "--db", dir.file("none.db")});
  CHECK(missing.exit_code == 2);
  CHECK_THAT(missing.out, Catch::Contains(dir.file("none.db")));
  auto usage = run_hri({"replay"});
  CHECK(usage.exit_code == 2);
  CHECK_THAT(usage.out, Catch::Contains("usage: hri replay"));
}
