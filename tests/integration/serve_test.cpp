// The real `hri` binary over real loopback HTTP: start-up and shutdown records, the CLI's
// verify/export/eval contracts, bad input, and a kill -9 crash test.
#include <sqlite3.h>
#include <sys/stat.h>

#include <atomic>
#include <catch2/catch.hpp>
#include <cstdlib>
#include <fstream>
#include <map>
#include <mutex>
#include <thread>

#include "server/memory_status.h"
#include "storage/event_log.h"
#include "tests/integration/hri_process.h"
#include "tests/support/api_client.h"
#include "tests/test_util.h"

using namespace hri;
using namespace hri::test;

namespace {

std::string sample_json(int n, const std::string& text = "") {
  nlohmann::json e = {{"type", "test.sample"},
                      {"occurred_at", 1'700'000'000'000'000 + n},
                      {"source", "it"},
                      {"session", "it"},
                      {"payload", {{"n", n}}}};
  if (!text.empty()) e["payload"]["text"] = text;
  return e.dump();
}

std::vector<std::string> serve_args(const TempDir& dir) {
  return {"--db", dir.file("hri.db"), "--schema-dir", schema_dir()};
}

std::vector<Event> read_all(const std::string& path) {
  LogOptions o;
  o.path = path;
  o.read_only = true;
  auto log = EventLog::open(o, test::catalogue());
  REQUIRE(log.ok());
  std::vector<Event> out;
  Query q;
  q.limit = 1000000;
  auto r = (*log)->read(q);
  REQUIRE(r.ok());
  return *r;
}

// Every test.sample in the server's log, through GET /events pages: seq -> payload n.
std::map<std::int64_t, int> stored_samples(std::uint16_t port) {
  std::map<std::int64_t, int> stored;
  std::int64_t after = 0;
  for (;;) {
    auto r =
        http_request("127.0.0.1", port, "GET",
                     "/api/v1/events?type=test.sample&limit=5000&after=" + std::to_string(after));
    REQUIRE(r.status == 200);
    auto page = nlohmann::json::parse(r.body)["events"];
    if (page.empty()) return stored;
    for (const auto& e : page) stored[e["seq"].get<std::int64_t>()] = e["payload"]["n"].get<int>();
    after = page.back()["seq"].get<std::int64_t>();
  }
}

}  // namespace

TEST_CASE("ServeRecordsItsLifeAndStopsCleanlyOnSigterm", "[integration]") {
  TempDir dir;
  std::string db = dir.file("hri.db");
  {
    HriServer server(serve_args(dir));
    auto h = http_request("127.0.0.1", server.port(), "GET", "/api/v1/health");
    REQUIRE(h.status == 200);
    auto health = nlohmann::json::parse(h.body);
    CHECK(health["status"] == "ok");
    // server.started, and the dialogue's robot.status "waiting" derived from it (any moment).
    CHECK(health["last_seq"].get<std::int64_t>() >= 1);
    // Where the memory goes (issue 12's soak reads it): the process, glibc's heap, SQLite.
    const nlohmann::json& m = health["memory"];
    CHECK(m["rss_kb"].get<std::int64_t>() > 1000);
    CHECK(m["heap_in_use_bytes"].get<std::int64_t>() > 0);
    CHECK(m["heap_in_use_bytes"].get<std::int64_t>() < m["rss_kb"].get<std::int64_t>() * 1024 * 4);
    CHECK(m["sqlite_memory_used_bytes"].get<std::int64_t>() > 0);
    CHECK(m["sqlite_writer_cache_bytes"].get<std::int64_t>() > 0);  // server.started was written
    CHECK(m["sqlite_writer_cache_bytes"].get<std::int64_t>() <=
          m["sqlite_writer_cache_limit_bytes"].get<std::int64_t>());
    CHECK(m["sqlite_cache_limit_bytes"].get<std::int64_t>() >=
          m["sqlite_writer_cache_limit_bytes"].get<std::int64_t>());
    // glibc's arenas limited before any thread started (memory_status.h), unless the environment
    // set its own limit.
    const char* arenas = std::getenv("MALLOC_ARENA_MAX");
    CHECK(m["malloc_arena_max"].get<int>() == (arenas ? std::atoi(arenas) : kMallocArenas));

    auto r = http_request("127.0.0.1", server.port(), "POST", "/api/v1/events",
                          "[" + sample_json(1) + "," + sample_json(2) + "]",
                          {{"Content-Type", "application/json"}});
    REQUIRE(r.status == 201);
    auto seqs = nlohmann::json::parse(r.body)["seqs"];
    REQUIRE(seqs.size() == 2);
    CHECK(seqs[1].get<std::int64_t>() == seqs[0].get<std::int64_t>() + 1);
    CHECK(server.stop_with(SIGTERM) == 0);
    CHECK_THAT(server.output(), Catch::Contains("SIGTERM received"));
  }
  auto all = read_all(db);
  REQUIRE(all.size() == 6);
  std::vector<Event> events;  // the server's own and the inputs; the one derived event apart
  int derived = 0;
  for (const auto& e : all) {
    if (e.source.rfind("reducer:", 0) == 0) {
      CHECK(e.type == "robot.status");
      ++derived;
    } else {
      events.push_back(e);
    }
  }
  CHECK(derived == 1);
  REQUIRE(events.size() == 5);
  CHECK(events[0].type == "server.started");
  CHECK(events[0].payload["config_hash"].get<std::string>().size() == 64);
  CHECK(events[0].payload["config"]["db"] == db);
  CHECK(events[0].payload["version"] == "0.1.0");
  CHECK(events[3].type == "server.stopped");
  CHECK(events[3].payload["reason"] == "SIGTERM");
  CHECK(events[4].type == "log.checkpoint");

  auto v = run_hri({"verify", "--db", db, "--key", db + ".signing-key.pub"});
  CHECK(v.exit_code == 0);
  CHECK(v.last_line() == "verified 6 events");
}

TEST_CASE("ServeKeepsServingAfterEveryKindOfBadInput", "[integration]") {
  TempDir dir;
  HriServer server(serve_args(dir));
  const auto port = server.port();
  auto post = [&](const std::string& body) {
    return http_request("127.0.0.1", port, "POST", "/api/v1/events", body);
  };
  struct Case {
    std::string body;
    int status;
    std::string field;
  };
  std::vector<Case> cases = {
      {"{not json", 400, ""},
      {"{\"type\":\"no.such\",\"occurred_at\":1}", 400, "/type"},
      {"{\"type\":\"test.sample\",\"occurred_at\":1,\"payload\":{\"n\":-1}}", 400, "/payload/n"},
      {"{\"type\":\"server.started\",\"occurred_at\":1,\"payload\":{}}", 403, ""},
      {"[" + sample_json(1) + ",{\"type\":\"test.sample\"}]", 400, "/1/occurred_at"},
      {"\"just a string\"", 400, ""},
  };
  for (const auto& c : cases) {
    auto r = post(c.body);
    INFO(c.body);
    CHECK(r.status == c.status);
    auto j = nlohmann::json::parse(r.body);
    CHECK(j["error"]["message"].get<std::string>().size() > 0);
    if (!c.field.empty()) CHECK(j["error"]["field"] == c.field);
  }
  auto big = post(sample_json(1, std::string(5 << 20, 'x')));
  CHECK(big.status == 413);
  auto h = http_request("127.0.0.1", port, "GET", "/api/v1/health");
  REQUIRE(h.status == 200);
  // Nothing bad was appended: the log holds server.started and the dialogue's robot.status only.
  CHECK(nlohmann::json::parse(h.body)["last_seq"].get<std::int64_t>() <= 2);
  CHECK(stored_samples(port).empty());
  CHECK(post(sample_json(5)).status == 201);
}

TEST_CASE("KillNineLosesNoAcknowledgedAppend", "[integration][crash]") {
  TempDir dir;
  std::string db = dir.file("hri.db");
  std::map<std::int64_t, int> acked;  // seq -> n it was acknowledged for
  {
    HriServer server(serve_args(dir));
    const auto port = server.port();
    std::atomic<bool> stop{false};
    std::mutex mu;
    std::vector<std::thread> clients;
    std::atomic<int> next_n{0};
    for (int c = 0; c < 3; ++c) {
      clients.emplace_back([&] {
        try {
          HttpConnection conn("127.0.0.1", port, std::chrono::seconds(5));
          while (!stop) {
            std::string body = "[";
            std::vector<int> ns;
            for (int k = 0; k < 10; ++k) {
              int n = next_n++;
              ns.push_back(n);
              body += (k ? "," : "") + sample_json(n);
            }
            body += "]";
            auto r = conn.request("POST", "/api/v1/events", body);
            if (r.status != 201) continue;
            auto seqs = nlohmann::json::parse(r.body)["seqs"];
            std::lock_guard<std::mutex> l(mu);
            for (size_t k = 0; k < ns.size(); ++k) acked[seqs[k].get<std::int64_t>()] = ns[k];
          }
        } catch (const std::exception&) {
          // The server died mid-request: that request was never acknowledged.
        }
      });
    }
    // Let appends flow, then kill the server without warning.
    for (int i = 0; i < 500; ++i) {
      {
        std::lock_guard<std::mutex> l(mu);
        if (acked.size() >= 3000) break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    CHECK(server.stop_with(SIGKILL) == -1);
    stop = true;
    for (auto& t : clients) t.join();
  }
  REQUIRE(acked.size() > 100);

  // Restart on the same file: every acknowledged event is there with its content.
  {
    HriServer server(serve_args(dir));
    std::map<std::int64_t, int> stored = stored_samples(server.port());
    size_t missing = 0;
    for (const auto& [seq, n] : acked) {
      auto it = stored.find(seq);
      if (it == stored.end() || it->second != n) ++missing;
    }
    CHECK(missing == 0);
    CHECK(server.stop_with(SIGTERM) == 0);
  }
  auto v = run_hri({"verify", "--db", db, "--key", db + ".signing-key.pub"});
  INFO(v.out);
  CHECK(v.exit_code == 0);
  CHECK_THAT(v.last_line(), Catch::StartsWith("verified "));
}

TEST_CASE("VerifyCliNamesTheFirstBadSeqAndExitsOne", "[integration][cli]") {
  TempDir dir;
  std::string db = dir.file("hri.db");
  {
    HriServer server(serve_args(dir));
    std::string body = "[";
    for (int i = 0; i < 20; ++i) body += (i ? "," : "") + sample_json(i);
    REQUIRE(http_request("127.0.0.1", server.port(), "POST", "/api/v1/events", body + "]").status ==
            201);
    REQUIRE(server.stop_with(SIGINT) == 0);
  }
  auto good = run_hri({"verify", "--db", db});
  CHECK(good.exit_code == 0);
  // 20 samples, server.started and .stopped, the final checkpoint, the dialogue's robot.status.
  CHECK(good.last_line() == "verified 24 events");

  // Export a range and verify it on its own.
  auto ex =
      run_hri({"export", "--db", db, "--from", "5", "--to", "15", "--out", dir.file("part.db")});
  CHECK(ex.exit_code == 0);
  auto vp = run_hri({"verify", "--db", dir.file("part.db"), "--key", db + ".signing-key.pub"});
  CHECK(vp.exit_code != 0);  // the range 5..15 holds no checkpoint signed by the key
  CHECK_THAT(vp.out, Catch::Contains("no checkpoint signed by the trusted key"));
  auto vp2 = run_hri({"verify", "--db", dir.file("part.db")});
  CHECK(vp2.exit_code == 0);
  CHECK(vp2.last_line() == "verified 11 events");
  auto full = run_hri({"export", "--db", db, "--out", dir.file("all.db")});
  CHECK(full.exit_code == 0);
  CHECK(
      run_hri({"verify", "--db", dir.file("all.db"), "--key", db + ".signing-key.pub"}).exit_code ==
      0);

  sqlite3* raw = nullptr;
  sqlite3_open(db.c_str(), &raw);
  REQUIRE(sqlite3_exec(
              raw,
              "DROP TRIGGER events_no_update; UPDATE events SET occurred_at = occurred_at + 1 "
              "WHERE seq = 9; "
              "CREATE TRIGGER events_no_update BEFORE UPDATE ON events BEGIN SELECT RAISE(ABORT, "
              "'events are append-only: UPDATE refused'); END;",
              nullptr, nullptr, nullptr) == SQLITE_OK);
  sqlite3_close(raw);
  auto bad = run_hri({"verify", "--db", db});
  CHECK(bad.exit_code == 1);
  CHECK_THAT(bad.out, Catch::Contains("FAILED at seq 9"));

  auto missing = run_hri({"verify", "--db", dir.file("nothing.db")});
  CHECK(missing.exit_code == 1);
  CHECK_THAT(missing.out, Catch::Contains("no log at"));
}

TEST_CASE("CliRefusesBadUsageWithAMessage", "[integration][cli]") {
  TempDir dir;
  auto r = run_hri({"serve", "--port", "99999"});
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.out, Catch::Contains("--port"));
  std::ofstream(dir.file("cfg.json")) << "{\"db\": \"x.db\", \"colour\": \"blue\"}";
  r = run_hri({"serve", "--config", dir.file("cfg.json")});
  CHECK(r.exit_code == 1);
  CHECK_THAT(r.out, Catch::Contains("unknown config option 'colour'"));
  r = run_hri({"frobnicate"});
  CHECK(r.exit_code == 2);
  r = run_hri({"eval", "no-such-task"});
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.out, Catch::Contains("unknown task 'no-such-task'"));
  r = run_hri({"eval", "list"});
  CHECK(r.exit_code == 0);
  r = run_hri({"export", "--db", dir.file("x.db")});
  CHECK(r.exit_code == 2);
  CHECK_THAT(r.out, Catch::Contains("--out"));
}

TEST_CASE("ConfigFileSetsOptionsAndAnotherServerOnTheSameLogIsRefused", "[integration][cli]") {
  TempDir dir;
  std::string db = dir.file("cfg.db");
  std::ofstream(dir.file("cfg.json"))
      << nlohmann::json{{"db", db}, {"checkpoint_every", 5}, {"schema_dir", schema_dir()}}.dump();
  HriServer server({"--config", dir.file("cfg.json")});
  std::string body = "[";
  for (int i = 0; i < 12; ++i) body += (i ? "," : "") + sample_json(i);
  REQUIRE(http_request("127.0.0.1", server.port(), "POST", "/api/v1/events", body + "]").status ==
          201);
  auto r = http_request("127.0.0.1", server.port(), "GET", "/api/v1/events?type=log.checkpoint");
  REQUIRE(r.status == 200);
  CHECK(nlohmann::json::parse(r.body)["events"].size() >= 1);
  auto p = http_request("127.0.0.1", server.port(), "GET", "/api/v1/projections/event_counts");
  REQUIRE(p.status == 200);
  auto second =
      run_hri({"serve", "--port", "0", "--source", "none", "--config", dir.file("cfg.json")});
  CHECK(second.exit_code == 1);
  CHECK_THAT(second.out, Catch::Contains("another process"));
  CHECK(server.stop_with(SIGTERM) == 0);
}

TEST_CASE("FullDiskFailsTheAppendClearlyAndLeavesNothingHalfWritten", "[integration][disk]") {
  TempDir dir;
  std::string db = dir.file("hri.db");
  // The server runs under a file-size limit: the log (or its WAL) hits it like a full disk.
  std::vector<std::string> args = serve_args(dir);
  HriServer server(args, {"/usr/bin/prlimit", "--fsize=3000000", "--"});
  const auto port = server.port();
  std::map<std::int64_t, int> acked;
  int failures = 0, n = 0;
  std::string failure_message;
  HttpConnection conn("127.0.0.1", port, std::chrono::seconds(20));
  for (int round = 0; round < 200 && failures < 3; ++round) {
    std::string body = "[";
    std::vector<int> ns;
    for (int k = 0; k < 50; ++k) {
      ns.push_back(n);
      body += (k ? "," : "") + sample_json(n++, std::string(900, 'a' + k % 26));
    }
    auto r = conn.request("POST", "/api/v1/events", body + "]");
    if (r.status == 201) {
      auto seqs = nlohmann::json::parse(r.body)["seqs"];
      for (size_t k = 0; k < ns.size(); ++k) acked[seqs[k].get<std::int64_t>()] = ns[k];
    } else {
      ++failures;
      CHECK(r.status == 500);
      failure_message = nlohmann::json::parse(r.body)["error"]["message"];
    }
  }
  REQUIRE(failures > 0);
  INFO(failure_message);
  CHECK((failure_message.find("disk full") != std::string::npos ||
         failure_message.find("I/O error") != std::string::npos));
  // Still serving reads.
  auto h = http_request("127.0.0.1", port, "GET", "/api/v1/health");
  CHECK(h.status == 200);
  server.stop_with(SIGKILL);

  // Without the limit: every acknowledged event is there, and nothing half-written is.
  HriServer again(args);
  std::map<std::int64_t, int> stored = stored_samples(again.port());
  for (const auto& [seq, v] : acked) CHECK(stored.count(seq) == 1);
  CHECK(stored.size() >= acked.size());
  CHECK(again.stop_with(SIGTERM) == 0);
  auto v = run_hri({"verify", "--db", db});
  INFO(v.out);
  CHECK(v.exit_code == 0);
}

TEST_CASE("ServeWithAuthMakesAnOwnerOnlyAdminTokenAndRefusesRequestsWithoutOne",
          "[integration][auth]") {
  TempDir dir;
  const std::string db = dir.file("hri.db");
  std::string secret;
  {
    HriServer server({"--db", db, "--auth", "on"});
    CHECK_THAT(server.output(), Catch::Contains(db + ".admin-token"));
    struct stat st {};
    REQUIRE(::stat((db + ".admin-token").c_str(), &st) == 0);
    CHECK((st.st_mode & 0777) == 0600);
    REQUIRE(::stat((db + ".tokens.json").c_str(), &st) == 0);
    CHECK((st.st_mode & 0777) == 0600);
    std::ifstream(db + ".admin-token") >> secret;
    REQUIRE(secret.rfind("hri_", 0) == 0);
    CHECK(http_request("127.0.0.1", server.port(), "GET", "/api/v1/health").status == 200);
    CHECK(http_request("127.0.0.1", server.port(), "GET", "/api/v1/events").status == 401);
    auto ok = http_request("127.0.0.1", server.port(), "GET", "/api/v1/tokens", "",
                           {{"Authorization", "Bearer " + secret}});
    CHECK(ok.status == 200);
    CHECK(server.stop_with(SIGTERM) == 0);
  }
  // A restart keeps the tokens and makes no second admin token.
  HriServer again({"--db", db, "--auth", "on"});
  CHECK_THAT(again.output(), !Catch::Contains("admin token written"));
  CHECK(http_request("127.0.0.1", again.port(), "GET", "/api/v1/events", "",
                     {{"Authorization", "Bearer " + secret}})
            .status == 200);
  CHECK(again.stop_with(SIGTERM) == 0);
}

TEST_CASE("ServeRefusesANonLoopbackBindWithoutTlsUnlessOverridden", "[integration][auth]") {
  TempDir dir;
  auto r = run_hri(
      {"serve", "--port", "0", "--source", "none", "--db", dir.file("a.db"), "--bind", "0.0.0.0"},
      std::chrono::seconds(30));
  CHECK(r.exit_code != 0);
  CHECK_THAT(r.out, Catch::Contains("needs TLS"));
}
