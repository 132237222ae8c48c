// ApiServer over real HTTP and WebSocket on 127.0.0.1: an in-process EventLog on a temporary
// file, a server on an ephemeral port, and the loopback clients of tests/support.
#include "api/api_server.h"

#include <sqlite3.h>

#include <algorithm>
#include <atomic>
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <future>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "fusion/event_counts.h"
#include "storage/reducer_host.h"
#include "tests/support/api_client.h"
#include "tests/test_util.h"

using namespace hri;
using hri::test::HttpResponse;
using hri::test::WsClient;
using json = nlohmann::json;

namespace {

constexpr Micros kT0 = 1'700'000'000'000'000;

// The suite's catalogue plus a second input type, so type filters have something to tell apart.
const Catalogue& api_catalogue() {
  static const Catalogue cat = [] {
    Catalogue c = test::catalogue();
    Status s = c.add_schema("test.other", 1, json::parse(R"({"type":"object","required":["label"],
                                "properties":{"label":{"type":"string","minLength":1}}})"));
    if (!s.ok()) throw std::runtime_error(s.to_string());
    return c;
  }();
  return cat;
}

json sample_json(std::int64_t n, std::string text = {}) {
  json j = {{"type", "test.sample"},
            {"session", "s1"},
            {"occurred_at", kT0 + n},
            {"payload", {{"n", n}}}};
  if (!text.empty()) j["payload"]["text"] = std::move(text);
  return j;
}

json other_json(const std::string& label, Micros at = kT0) {
  return {{"type", "test.other"},
          {"session", "s1"},
          {"occurred_at", at},
          {"payload", {{"label", label}}}};
}

Event sample_event(std::int64_t n, std::string text = {}) {
  Event e = test::sample(n);
  if (!text.empty()) e.payload["text"] = std::move(text);
  return e;
}

// A log on a fresh temporary file and an ApiServer on an ephemeral port in front of it.
class TestServer {
 public:
  explicit TestServer(ApiOptions api = {}, LogOptions lo = {}, bool with_host = false) {
    lo.path = dir_.file("log.db");
    lo.checkpoint_every = 0;  // only our events in the log (checkpoints only at close)
    auto opened = EventLog::open(lo, api_catalogue());
    REQUIRE(opened.ok());
    log_ = std::move(opened.value());
    if (with_host) {
      host_ = std::make_unique<ReducerHost>(*log_);
      host_->add(std::make_unique<EventCounts>());
      REQUIRE(host_->start().ok());
    }
    api.bind = "127.0.0.1";
    api.port = 0;
    api.version = "test-version";
    server_ = std::make_unique<ApiServer>(api, *log_, host_.get());
    Status s = server_->start();
    INFO(s.to_string());
    REQUIRE(s.ok());
    REQUIRE(server_->port() != 0);
  }
  ~TestServer() {
    server_.reset();
    if (host_) host_->stop();
    host_.reset();
    log_.reset();
  }

  EventLog& log() { return *log_; }
  ApiServer& server() { return *server_; }
  ReducerHost* host() { return host_.get(); }
  std::uint16_t port() const { return server_->port(); }
  const test::TempDir& dir() const { return dir_; }

  HttpResponse get(const std::string& target) {
    return test::http_request("127.0.0.1", port(), "GET", target);
  }
  HttpResponse post(const std::string& target, const std::string& body) {
    return test::http_request("127.0.0.1", port(), "POST", target, body);
  }
  HttpResponse post_events(const json& body) { return post("/api/v1/events", body.dump()); }
  std::unique_ptr<WsClient> stream(const std::string& query, test::WsOptions o = {}) {
    return std::make_unique<WsClient>("127.0.0.1", port(), "/api/v1/stream" + query, o);
  }
  // The server still answers after whatever came before.
  void require_healthy() {
    HttpResponse r = get("/api/v1/health");
    REQUIRE(r.status == 200);
    REQUIRE(json::parse(r.body)["status"] == "ok");
  }

 private:
  test::TempDir dir_;
  std::unique_ptr<EventLog> log_;
  std::unique_ptr<ReducerHost> host_;
  std::unique_ptr<ApiServer> server_;
};

json body_of(const HttpResponse& r) {
  INFO("body: " << r.body);
  REQUIRE(r.header("Content-Type").rfind("application/json", 0) == 0);
  return json::parse(r.body);
}

// Checks the error format and returns the error object.
json error_of(const HttpResponse& r, int status, const std::string& code) {
  INFO("status " << r.status << " body " << r.body);
  REQUIRE(r.status == status);
  json j = body_of(r);
  REQUIRE(j.contains("error"));
  REQUIRE(j["error"]["code"] == code);
  REQUIRE(j["error"]["message"].is_string());
  REQUIRE_FALSE(j["error"]["message"].get<std::string>().empty());
  return j["error"];
}

std::vector<std::int64_t> seqs_of(const HttpResponse& r) {
  INFO("status " << r.status << " body " << r.body);
  REQUIRE(r.status == 201);
  return body_of(r)["seqs"].get<std::vector<std::int64_t>>();
}

std::vector<std::int64_t> seqs_in(const json& events) {
  std::vector<std::int64_t> out;
  for (const auto& e : events) out.push_back(e["seq"].get<std::int64_t>());
  return out;
}

std::vector<std::int64_t> range(std::int64_t from, std::int64_t to) {  // [from, to]
  std::vector<std::int64_t> out;
  for (std::int64_t s = from; s <= to; ++s) out.push_back(s);
  return out;
}

// Reads messages until `n` have arrived (or a read times out); returns their seqs and types.
std::vector<json> read_messages(WsClient& ws, size_t n) {
  std::vector<json> out;
  while (out.size() < n) {
    auto m = ws.read();
    if (!m) break;
    out.push_back(json::parse(*m));
  }
  return out;
}

std::vector<std::int64_t> seqs_of(const std::vector<json>& messages) {
  std::vector<std::int64_t> out;
  for (const auto& m : messages) out.push_back(m["seq"].get<std::int64_t>());
  return out;
}

std::vector<std::int64_t> stored_seqs(EventLog& log, std::vector<std::string> types = {}) {
  Query q;
  q.limit = 1'000'000;
  q.types = std::move(types);
  auto r = log.read(q);
  REQUIRE(r.ok());
  std::vector<std::int64_t> out;
  for (const Event& e : *r) out.push_back(e.seq);
  return out;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Health, posting, errors.

TEST_CASE("HealthReportsVersionAndLastSeq", "[api]") {
  TestServer ts;
  json h = body_of(ts.get("/api/v1/health"));
  CHECK(h["status"] == "ok");
  CHECK(h["version"] == "test-version");
  CHECK(h["last_seq"] == 0);
  REQUIRE(seqs_of(ts.post_events(sample_json(1))) == std::vector<std::int64_t>{1});
  CHECK(body_of(ts.get("/api/v1/health"))["last_seq"] == 1);
}

TEST_CASE("WithAccessControlOffTokensSelfSaysSoAndAllowsEveryRoute", "[api]") {
  TestServer ts;
  CHECK(body_of(ts.get("/api/v1/health"))["auth"] == "off");
  json self = body_of(ts.get("/api/v1/tokens/self"));
  CHECK(self["auth"] == "off");
  CHECK(self["role"].is_null());
  CHECK(self["id"].is_null());
  REQUIRE(self["permissions"].size() > 10);
  for (const auto& [route, may] : self["permissions"].items()) {
    INFO(route);
    CHECK(may == true);
  }
}

TEST_CASE("PostOneEventOrAnArrayReturnsContiguousSeqs", "[api]") {
  TestServer ts;
  REQUIRE(seqs_of(ts.post_events(sample_json(1))) == std::vector<std::int64_t>{1});
  json batch = json::array();
  for (int i = 2; i <= 6; ++i) batch.push_back(sample_json(i));
  REQUIRE(seqs_of(ts.post_events(batch)) == range(2, 6));
  CHECK(ts.log().last_seq() == 6);

  // Stored as sent, with the source defaulted to "api" and the id generated.
  json e = body_of(ts.get("/api/v1/events/4"));
  CHECK(e["seq"] == 4);
  CHECK(e["type"] == "test.sample");
  CHECK(e["payload"]["n"] == 4);
  CHECK(e["occurred_at"] == kT0 + 4);
  CHECK(e["source"] == "api");
  CHECK(e["id"].get<std::string>().size() == 36);
  // A source the client names is kept.
  json named = sample_json(7);
  named["source"] = "asr0";
  REQUIRE(seqs_of(ts.post_events(named)) == std::vector<std::int64_t>{7});
  CHECK(body_of(ts.get("/api/v1/events/7"))["source"] == "asr0");
}

TEST_CASE("RepeatedIdReturnsTheOriginalSeq", "[api]") {
  TestServer ts;
  json e = sample_json(1);
  e["id"] = new_uuid_v7();
  REQUIRE(seqs_of(ts.post_events(e)) == std::vector<std::int64_t>{1});
  REQUIRE(seqs_of(ts.post_events(sample_json(2))) == std::vector<std::int64_t>{2});
  REQUIRE(seqs_of(ts.post_events(e)) == std::vector<std::int64_t>{1});
  REQUIRE(seqs_of(ts.post_events(json::array({sample_json(3), e}))) ==
          std::vector<std::int64_t>{3, 1});
  CHECK(ts.log().last_seq() == 3);
}

TEST_CASE("MalformedJsonIs400NamingTheByteAndIsQuarantined", "[api]") {
  TestServer ts;
  const std::string body = R"({"type": "test.sample", "payload": {)";
  json err = error_of(ts.post("/api/v1/events", body), 400, "invalid_argument");
  const std::string msg = err["message"];
  CHECK(msg.rfind("malformed JSON: ", 0) == 0);
  CHECK(msg.find("byte") != std::string::npos);
  auto q = ts.log().read_quarantine(0, 10);
  REQUIRE(q.ok());
  REQUIRE(q->size() == 1);
  CHECK(q->front().raw == body);
  CHECK(q->front().source.rfind("api:127.0.0.1", 0) == 0);
  CHECK(ts.log().last_seq() == 0);
  ts.require_healthy();
}

TEST_CASE("UnknownTypeIs400NamingType", "[api]") {
  TestServer ts;
  json e = sample_json(1);
  e["type"] = "no.such.type";
  json err = error_of(ts.post_events(e), 400, "invalid_argument");
  CHECK(err["field"] == "/type");
  CHECK(err["message"].get<std::string>().find("no.such.type") != std::string::npos);
  ts.require_healthy();
}

TEST_CASE("EnvelopeErrorsNameTheField", "[api]") {
  TestServer ts;
  json e = sample_json(1);
  e.erase("occurred_at");
  CHECK(error_of(ts.post_events(e), 400, "invalid_argument")["field"] == "/occurred_at");
  CHECK(error_of(ts.post_events(json::array({sample_json(1), e})), 400,
                 "invalid_argument")["field"] == "/1/occurred_at");
  json not_object = error_of(ts.post("/api/v1/events", "[1]"), 400, "invalid_argument");
  CHECK(not_object["field"] == "/0");
  error_of(ts.post("/api/v1/events", "[]"), 400, "invalid_argument");
  CHECK(ts.log().last_seq() == 0);
  ts.require_healthy();
}

TEST_CASE("SchemaViolationIs400NamingThePayloadField", "[api]") {
  TestServer ts;
  json bad = sample_json(1);
  bad["payload"]["n"] = -1;  // minimum 0
  json err = error_of(ts.post_events(bad), 400, "invalid_argument");
  CHECK(err["field"] == "/payload/n");
  json wrong_type = sample_json(1);
  wrong_type["payload"]["text"] = 5;
  CHECK(error_of(ts.post_events(wrong_type), 400, "invalid_argument")["field"] == "/payload/text");
  // Inside an array the field starts with the event's index.
  json batch = json::array({sample_json(1), bad, sample_json(3)});
  json in_array = error_of(ts.post_events(batch), 400, "invalid_argument");
  CHECK(in_array["field"] == "/1/payload/n");
  CHECK(in_array["message"].get<std::string>().find("event 1") != std::string::npos);
  CHECK(ts.log().last_seq() == 0);
  ts.require_healthy();
}

TEST_CASE("DerivedTypesAreRefusedWith403", "[api]") {
  TestServer ts;
  json started = {
      {"type", "server.started"},
      {"session", "s1"},
      {"occurred_at", kT0},
      {"payload", {{"version", "x"}, {"config_hash", std::string(64, 'a')}, {"pid", 1}}}};
  json err = error_of(ts.post_events(started), 403, "permission_denied");
  CHECK(err["message"].get<std::string>().find("server.started is derived") != std::string::npos);
  CHECK(err["field"] == "/type");
  json decision = {{"type", "test.decision"}, {"occurred_at", kT0}, {"payload", {{"count", 1}}}};
  CHECK(error_of(ts.post_events(json::array({sample_json(1), decision})), 403,
                 "permission_denied")["field"] == "/1/type");
  // Refused for being derived, not for its payload.
  json empty = {{"type", "server.started"}, {"occurred_at", kT0}, {"payload", json::object()}};
  CHECK(error_of(ts.post_events(empty), 403, "permission_denied")["field"] == "/type");
  CHECK(ts.log().last_seq() == 0);
  ts.require_healthy();
}

TEST_CASE("ABatchWithOneBadEventAppendsNothingAndIsQuarantined", "[api]") {
  TestServer ts;
  REQUIRE(seqs_of(ts.post_events(sample_json(0))) == std::vector<std::int64_t>{1});
  json batch = json::array();
  for (int i = 1; i <= 5; ++i) batch.push_back(sample_json(i));
  batch[3]["payload"]["unexpected"] = true;  // additionalProperties: false
  const std::string body = batch.dump();
  json err = error_of(ts.post("/api/v1/events", body), 400, "invalid_argument");
  CHECK(err["field"] == "/3/payload/unexpected");
  CHECK(ts.log().last_seq() == 1);
  CHECK(body_of(ts.get("/api/v1/events"))["events"].size() == 1);
  auto q = ts.log().read_quarantine(0, 10);
  REQUIRE(q.ok());
  REQUIRE(q->size() == 1);
  CHECK(q->front().raw == body);
  CHECK(q->front().reason.find("/3/payload/unexpected") != std::string::npos);
  CHECK(q->front().source.rfind("api:127.0.0.1:", 0) == 0);
  ts.require_healthy();
}

TEST_CASE("BodyOverTheLimitIs413", "[api]") {
  ApiOptions o;
  o.body_limit = 1024;
  TestServer ts(o);
  // Just over the limit, and far over it (the server must not buffer it to refuse it).
  for (size_t size : {size_t{1025}, size_t{8} << 20}) {
    json e = sample_json(1, std::string(size, 'x'));
    error_of(ts.post_events(e), 413, "too_large");
    ts.require_healthy();
  }
  REQUIRE(seqs_of(ts.post_events(sample_json(1, std::string(500, 'y')))) ==
          std::vector<std::int64_t>{1});
}

TEST_CASE("ExpectContinueGetsAnInterimResponse", "[api]") {
  ApiOptions o;
  o.body_limit = 1024;
  TestServer ts(o);
  const test::Headers expect = {{"Expect", "100-continue"}};
  test::HttpConnection c("127.0.0.1", ts.port());
  for (int i = 1; i <= 3; ++i) {
    HttpResponse r = c.request("POST", "/api/v1/events", sample_json(i).dump(), expect);
    REQUIRE(seqs_of(r) == std::vector<std::int64_t>{i});
    CHECK(r.interim == std::vector<int>{100});
  }
  CHECK(c.connects() == 1);
  CHECK(c.request("POST", "/api/v1/events", sample_json(4).dump()).interim.empty());
  // Too large is known from the header: refused at once, no 100.
  HttpResponse big = test::http_request("127.0.0.1", ts.port(), "POST", "/api/v1/events",
                                        sample_json(9, std::string(4096, 'z')).dump(), expect);
  error_of(big, 413, "too_large");
  CHECK(big.interim.empty());
  ts.require_healthy();
}

TEST_CASE("MoreThanMaxBatchEventsIs413", "[api]") {
  ApiOptions o;
  o.max_batch = 3;
  TestServer ts(o);
  json batch = json::array({sample_json(1), sample_json(2), sample_json(3), sample_json(4)});
  CHECK(error_of(ts.post_events(batch), 413, "too_large")["message"].get<std::string>().find("3") !=
        std::string::npos);
  CHECK(ts.log().last_seq() == 0);
  batch.erase(3);
  REQUIRE(seqs_of(ts.post_events(batch)) == range(1, 3));
}

TEST_CASE("StorageClosedIs503", "[api]") {
  TestServer ts;
  ts.log().close();
  error_of(ts.post_events(sample_json(1)), 503, "unavailable");
  ts.require_healthy();
}

// ---------------------------------------------------------------------------------------------
// Reading.

TEST_CASE("GetEventsPagesWithAfterAndLimit", "[api]") {
  ApiOptions o;
  o.page_limit = 6;
  TestServer ts(o);
  json batch = json::array();
  for (int i = 1; i <= 10; ++i) batch.push_back(sample_json(i));
  REQUIRE(seqs_of(ts.post_events(batch)) == range(1, 10));

  json p1 = body_of(ts.get("/api/v1/events?limit=4"));
  CHECK(seqs_in(p1["events"]) == range(1, 4));
  CHECK(p1["next_after"] == 4);
  CHECK(p1["last_seq"] == 10);
  CHECK(p1["events"][0]["payload"]["n"] == 1);
  json p2 = body_of(ts.get("/api/v1/events?after=4&limit=4"));
  CHECK(seqs_in(p2["events"]) == range(5, 8));
  json p3 = body_of(ts.get("/api/v1/events?after=8&limit=4"));
  CHECK(seqs_in(p3["events"]) == range(9, 10));
  CHECK(p3["next_after"] == 10);
  json end = body_of(ts.get("/api/v1/events?after=10"));
  CHECK(end["events"].empty());
  CHECK(end["next_after"] == 10);
  // A limit over page_limit is clamped; paging on with next_after still sees everything.
  json big = body_of(ts.get("/api/v1/events?limit=1000"));
  CHECK(seqs_in(big["events"]) == range(1, 6));
  CHECK(big["next_after"] == 6);
}

TEST_CASE("GetEventsFiltersByTypeUserAndTime", "[api]") {
  TestServer ts;
  json batch = json::array();
  for (int i = 1; i <= 6; ++i) {
    json s = sample_json(i);
    s["user_id"] = i % 2 ? "alice" : "bob";
    batch.push_back(s);
    batch.push_back(other_json(std::to_string(i), kT0 + 100 + i));
  }
  REQUIRE(seqs_of(ts.post_events(batch)) == range(1, 12));

  auto types_in = [](const json& events) {
    std::vector<std::string> out;
    for (const auto& e : events) out.push_back(e["type"]);
    return out;
  };
  json others = body_of(ts.get("/api/v1/events?type=test.other"))["events"];
  CHECK(seqs_in(others) == std::vector<std::int64_t>{2, 4, 6, 8, 10, 12});
  CHECK(types_in(others) == std::vector<std::string>(6, "test.other"));
  CHECK(body_of(ts.get("/api/v1/events?type=test.other,test.sample"))["events"].size() == 12);
  CHECK(body_of(ts.get("/api/v1/events?type=test.other&type=test.sample"))["events"].size() == 12);
  CHECK(body_of(ts.get("/api/v1/events?type=test.*"))["events"].size() == 12);

  json alice = body_of(ts.get("/api/v1/events?user=alice"))["events"];
  CHECK(seqs_in(alice) == std::vector<std::int64_t>{1, 5, 9});
  for (const auto& e : alice) CHECK(e["user_id"] == "alice");

  // occurred_at in [from, to): samples are at kT0 + n, others at kT0 + 100 + n.
  const std::string window =
      "/api/v1/events?from=" + std::to_string(kT0 + 2) + "&to=" + std::to_string(kT0 + 5);
  CHECK(seqs_in(body_of(ts.get(window))["events"]) == std::vector<std::int64_t>{3, 5, 7});
  CHECK(seqs_in(body_of(ts.get(window + "&type=test.sample&user=bob&limit=1"))["events"]) ==
        std::vector<std::int64_t>{3});
  CHECK(seqs_in(body_of(ts.get("/api/v1/events?from=" + std::to_string(kT0 + 105)))["events"]) ==
        std::vector<std::int64_t>{10, 12});
}

TEST_CASE("BadQueryParametersAre400NamingTheParameter", "[api]") {
  TestServer ts;
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"limit=abc", "/query/limit"}, {"limit=0", "/query/limit"}, {"limit=5x", "/query/limit"},
      {"after=-1", "/query/after"},  {"after=", "/query/after"},  {"from=1.5", "/query/from"},
      {"to=tomorrow", "/query/to"},  {"type=", "/query/type"},    {"type=a,,b", "/query/type"},
      {"user=", "/query/user"},      {"limti=5", "/query/limti"},
  };
  for (const auto& [query, field] : cases) {
    INFO(query);
    CHECK(error_of(ts.get("/api/v1/events?" + query), 400, "invalid_argument")["field"] == field);
  }
  CHECK(error_of(ts.get("/api/v1/events?type=%zz"), 400, "invalid_argument")["message"]
            .get<std::string>()
            .find("escape") != std::string::npos);
  ts.require_healthy();
}

TEST_CASE("GetOneEventBySeq", "[api]") {
  TestServer ts;
  REQUIRE(seqs_of(ts.post_events(sample_json(1))) == std::vector<std::int64_t>{1});
  json e = body_of(ts.get("/api/v1/events/1"));
  CHECK(e["seq"] == 1);
  CHECK(e["hash"].get<std::string>().size() == 64);
  CHECK(error_of(ts.get("/api/v1/events/2"), 404, "not_found").contains("message"));
  CHECK(error_of(ts.get("/api/v1/events/abc"), 400, "invalid_argument")["field"] == "/path/seq");
  CHECK(error_of(ts.get("/api/v1/events/0"), 400, "invalid_argument")["field"] == "/path/seq");
}

TEST_CASE("SchemaListsEveryTypeWithItsSchema", "[api]") {
  TestServer ts;
  json types = body_of(ts.get("/api/v1/schema"))["types"];
  auto find = [&](const std::string& name) {
    for (const auto& t : types)
      if (t["type"] == name) return t;
    return json();
  };
  json started = find("server.started");
  REQUIRE(started.is_object());
  CHECK(started["derived"] == true);
  CHECK(started["schema"]["type"] == "object");
  json sample = find("test.sample");
  REQUIRE(sample.is_object());
  CHECK(sample["derived"] == false);
  CHECK(sample["version"] == 1);
}

TEST_CASE("ProjectionsListAndSnapshot", "[api]") {
  SECTION("without a reducer host there are none") {
    TestServer ts;
    CHECK(body_of(ts.get("/api/v1/projections"))["projections"] == json::array());
    error_of(ts.get("/api/v1/projections/event_counts"), 404, "not_found");
  }
  SECTION("with a host, its reducers' snapshots") {
    TestServer ts(ApiOptions{}, LogOptions{}, /*with_host=*/true);
    CHECK(body_of(ts.get("/api/v1/projections"))["projections"] == json::array({"event_counts"}));
    auto seqs = seqs_of(ts.post_events(json::array({sample_json(1), sample_json(2)})));
    REQUIRE(ts.host()->wait_applied(seqs.back(), std::chrono::seconds(10)));
    HttpResponse r = ts.get("/api/v1/projections/event_counts");
    REQUIRE(r.status == 200);
    CHECK(r.body.find("test.sample") != std::string::npos);
    error_of(ts.get("/api/v1/projections/nope"), 404, "not_found");
  }
}

TEST_CASE("UnknownRoutesAre404AndWrongMethods405", "[api]") {
  TestServer ts;
  json nf = error_of(ts.get("/api/v1/nothing"), 404, "not_found");
  CHECK(nf["message"].get<std::string>().find("/api/v1/nothing") != std::string::npos);
  // No web_root: other paths are 404 too.
  error_of(ts.get("/index.html"), 404, "not_found");

  HttpResponse r = test::http_request("127.0.0.1", ts.port(), "DELETE", "/api/v1/events");
  json na = error_of(r, 405, "not_supported");
  CHECK(r.header("Allow") == "GET, POST");
  CHECK(na["message"].get<std::string>().find("GET, POST") != std::string::npos);
  CHECK(error_of(ts.post("/api/v1/health", "{}"), 405, "not_supported").is_object());
  // A GET on the stream without an upgrade says what to do.
  CHECK(error_of(ts.get("/api/v1/stream"), 400, "invalid_argument")["message"]
            .get<std::string>()
            .find("WebSocket") != std::string::npos);
  ts.require_healthy();
}

TEST_CASE("KeepAliveServesManyRequestsOnOneConnection", "[api]") {
  TestServer ts;
  test::HttpConnection c("127.0.0.1", ts.port());
  for (int i = 1; i <= 20; ++i) {
    HttpResponse r = c.request("POST", "/api/v1/events", sample_json(i).dump());
    REQUIRE(seqs_of(r) == std::vector<std::int64_t>{i});
    // Errors do not end the connection either.
    REQUIRE(c.request("GET", "/api/v1/events?limit=x").status == 400);
  }
  CHECK(c.request("GET", "/api/v1/health").status == 200);
  CHECK(c.connects() == 1);
}

TEST_CASE("MalformedHttpIs400AndTheServerKeepsServing", "[api]") {
  TestServer ts;
  // A space in the target breaks the request line.
  HttpResponse r = ts.get("/api/v1/health x");
  json err = error_of(r, 400, "invalid_argument");
  CHECK(err["message"].get<std::string>().rfind("malformed HTTP request", 0) == 0);
  CHECK(test::http_request("127.0.0.1", ts.port(), "BREW", "/api/v1/health").status == 405);
  ts.require_healthy();
}

TEST_CASE("StaticFilesAreServedFromWebRoot", "[api]") {
  test::TempDir web;
  std::filesystem::create_directories(web.file("js"));
  std::ofstream(web.file("index.html")) << "<html>hi</html>";
  std::ofstream(web.file("js/app.js")) << "console.log(1)";
  std::ofstream(web.file("style.css")) << "body{}";
  test::TempDir outside;
  std::ofstream(outside.file("secret.txt")) << "secret";
  ApiOptions o;
  o.web_root = web.path();
  TestServer ts(o);

  HttpResponse index = ts.get("/");
  CHECK(index.status == 200);
  CHECK(index.body == "<html>hi</html>");
  CHECK(index.header("Content-Type").rfind("text/html", 0) == 0);
  HttpResponse js = ts.get("/js/app.js");
  CHECK(js.status == 200);
  CHECK(js.body == "console.log(1)");
  CHECK(js.header("Content-Type").rfind("text/javascript", 0) == 0);
  CHECK(ts.get("/style.css").header("Content-Type").rfind("text/css", 0) == 0);
  error_of(ts.get("/missing.html"), 404, "not_found");
  // API paths never fall through to files.
  error_of(ts.get("/api/v1/missing"), 404, "not_found");

  const std::string up =
      "/../" + std::filesystem::path(outside.path()).filename().string() + "/secret.txt";
  for (const std::string& target :
       {up, std::string("/js/../../secret.txt"), std::string("/%2e%2e/secret.txt"),
        std::string("/js/%2E%2E/x")}) {
    INFO(target);
    HttpResponse r = ts.get(target);
    CHECK(r.status == 400);
    CHECK(r.body.find("traversal") != std::string::npos);
  }
  ts.require_healthy();
}

// ---------------------------------------------------------------------------------------------
// The WebSocket stream.

TEST_CASE("StreamDeliversStoredThenLiveEventsWithoutGapOrDuplicate", "[api][stream]") {
  TestServer ts;
  json before = json::array();
  for (int i = 1; i <= 30; ++i) before.push_back(sample_json(i));
  REQUIRE(seqs_of(ts.post_events(before)) == range(1, 30));

  // Appends keep coming while the client connects and catches up, so the switch from the file
  // to the live buffer happens under traffic.
  std::thread writer([&] {
    for (int b = 0; b < 40; ++b) {
      std::vector<Event> batch;
      for (int i = 0; i < 5; ++i) batch.push_back(sample_event(100 + b * 5 + i));
      REQUIRE(ts.log().append(std::move(batch)).ok());
    }
  });
  auto ws = ts.stream("?after=0");
  std::vector<json> got = read_messages(*ws, 60);
  writer.join();
  json after = json::array();
  for (int i = 1; i <= 10; ++i) after.push_back(sample_json(1000 + i));
  REQUIRE(seqs_of(ts.post_events(after)) == range(231, 240));

  auto rest = read_messages(*ws, 240 - got.size());
  got.insert(got.end(), rest.begin(), rest.end());
  REQUIRE(seqs_of(got) == range(1, 240));
  REQUIRE(stored_seqs(ts.log()) == range(1, 240));
  CHECK(got[0]["payload"]["n"] == 1);
  CHECK(got[239]["payload"]["n"] == 1010);
  CHECK(got[100]["type"] == "test.sample");
  CHECK(got[100]["hash"].get<std::string>().size() == 64);
  // Nothing more than the log holds.
  CHECK_FALSE(ws->read(std::chrono::milliseconds(50)).has_value());
  CHECK_FALSE(ws->closed());
}

TEST_CASE("StreamStartsAfterTheGivenSeq", "[api][stream]") {
  TestServer ts;
  json batch = json::array();
  for (int i = 1; i <= 10; ++i) batch.push_back(sample_json(i));
  REQUIRE(seqs_of(ts.post_events(batch)) == range(1, 10));
  auto ws = ts.stream("?after=7");
  REQUIRE(seqs_of(ts.post_events(sample_json(11))) == std::vector<std::int64_t>{11});
  CHECK(seqs_of(read_messages(*ws, 4)) == range(8, 11));
}

TEST_CASE("CatchUpOfALongHistoryIsNotMistakenForASlowClient", "[api][stream]") {
  // History is read from the file at the client's pace: far more stored events than
  // ws_queue_limit, and a client that reads them all.
  ApiOptions o;
  o.ws_queue_limit = 8;
  LogOptions lo;
  lo.subscription_buffer = 16;
  TestServer ts(o, lo);
  for (int b = 0; b < 10; ++b) {
    std::vector<Event> batch;
    for (int i = 0; i < 100; ++i)
      batch.push_back(sample_event(b * 100 + i, std::string(1000, 'h')));
    REQUIRE(ts.log().append(std::move(batch)).ok());
  }
  auto ws = ts.stream("?after=0");
  auto got = read_messages(*ws, 1000);
  INFO("closed: " << ws->closed() << " reason: " << ws->close_reason());
  REQUIRE(seqs_of(got) == range(1, 1000));
  // And then it is live.
  REQUIRE(seqs_of(ts.post_events(sample_json(5))) == std::vector<std::int64_t>{1001});
  CHECK(seqs_of(read_messages(*ws, 1)) == std::vector<std::int64_t>{1001});
}

TEST_CASE("StreamFiltersByTypeAndUser", "[api][stream]") {
  TestServer ts;
  auto mixed = [](int from, int to) {
    json b = json::array();
    for (int i = from; i <= to; ++i) {
      json s = sample_json(i);
      s["user_id"] = i % 3 == 0 ? "carol" : "dave";
      b.push_back(s);
      b.push_back(other_json(std::to_string(i)));
    }
    return b;
  };
  REQUIRE(seqs_of(ts.post_events(mixed(1, 5))) == range(1, 10));
  auto others = ts.stream("?type=test.other");
  auto carol = ts.stream("?user=carol&type=test.sample");
  REQUIRE(seqs_of(ts.post_events(mixed(6, 10))) == range(11, 20));

  auto got = read_messages(*others, 10);
  CHECK(seqs_of(got) == stored_seqs(ts.log(), {"test.other"}));
  CHECK(seqs_of(got) == std::vector<std::int64_t>{2, 4, 6, 8, 10, 12, 14, 16, 18, 20});
  for (const auto& m : got) CHECK(m["type"] == "test.other");
  // samples with n = 3, 6, 9 are carol's: seqs 5, 11, 17.
  auto carols = read_messages(*carol, 3);
  CHECK(seqs_of(carols) == std::vector<std::int64_t>{5, 11, 17});
  CHECK_FALSE(others->read(std::chrono::milliseconds(50)).has_value());
  CHECK_FALSE(carol->read(std::chrono::milliseconds(50)).has_value());
}

TEST_CASE("StreamWithBadParametersIsRefusedBeforeTheUpgrade", "[api][stream]") {
  TestServer ts;
  CHECK_THROWS_WITH(ts.stream("?after=x"),
                    Catch::Contains("400") && Catch::Contains("/query/after"));
  CHECK_THROWS_WITH(ts.stream("?bogus=1"), Catch::Contains("400"));
  CHECK_THROWS_WITH(std::make_unique<WsClient>("127.0.0.1", ts.port(), "/api/v1/elsewhere"),
                    Catch::Contains("404"));
  ts.require_healthy();
}

TEST_CASE("StreamIgnoresClientMessages", "[api][stream]") {
  TestServer ts;
  auto ws = ts.stream("");
  ws->send_text("hello server");
  REQUIRE(seqs_of(ts.post_events(sample_json(1))) == std::vector<std::int64_t>{1});
  auto got = read_messages(*ws, 1);
  REQUIRE(got.size() == 1);
  CHECK(got[0]["seq"] == 1);
}

TEST_CASE("SlowStreamClientIsClosedWhileOthersGetEverything", "[api][stream]") {
  ApiOptions o;
  o.ws_queue_limit = 16;
  LogOptions lo;
  lo.subscription_buffer = 64;
  TestServer ts(o, lo);
  test::WsOptions small;
  small.receive_buffer = 4096;
  auto slow = ts.stream("?after=0", small);  // never reads until the end
  auto fast = ts.stream("?after=0");

  // Lock-step: the next batch is appended only after the fast client has read the previous
  // one, so it is never behind, while the slow one falls further behind with every batch.
  const std::string text(4000, 'x');
  constexpr int kBatches = 500, kPerBatch = 10;  // 20 MB: more than socket buffers hold
  std::int64_t expect = 1;
  for (int b = 0; b < kBatches; ++b) {
    std::vector<Event> batch;
    for (int i = 0; i < kPerBatch; ++i) batch.push_back(sample_event(b * kPerBatch + i, text));
    REQUIRE(ts.log().append(std::move(batch)).ok());
    auto got = read_messages(*fast, kPerBatch);
    REQUIRE(seqs_of(got) == range(expect, expect + kPerBatch - 1));
    expect += kPerBatch;
  }
  auto discarded = slow->read_until_close(std::chrono::seconds(20));
  REQUIRE(discarded.has_value());
  INFO("slow client read " << *discarded << " messages; error: " << slow->error());
  CHECK(slow->close_code() == 1008);  // policy violation
  CHECK(slow->close_reason().find("client too slow: fell more than") != std::string::npos);
  CHECK(*discarded < size_t{kBatches * kPerBatch});
  // The fast client is still served.
  REQUIRE(seqs_of(ts.post_events(sample_json(1))) == std::vector<std::int64_t>{expect});
  CHECK(seqs_of(read_messages(*fast, 1)) == std::vector<std::int64_t>{expect});
  CHECK_FALSE(fast->closed());
  ts.require_healthy();
}

TEST_CASE("StopClosesStreamsWithAReasonAndIsIdempotent", "[api][stream]") {
  TestServer ts;
  auto ws = ts.stream("");
  REQUIRE(seqs_of(ts.post_events(sample_json(1))) == std::vector<std::int64_t>{1});
  REQUIRE(read_messages(*ws, 1).size() == 1);
  test::HttpConnection idle("127.0.0.1", ts.port());
  REQUIRE(idle.request("GET", "/api/v1/health").status == 200);  // then idles in keep-alive
  // The client answers the close handshake while stop() waits for it.
  std::thread stopper([&] { ts.server().stop(); });
  auto n = ws->read_until_close(std::chrono::seconds(10));
  stopper.join();
  REQUIRE(n.has_value());
  INFO("error: " << ws->error());
  CHECK(ws->error().empty());
  CHECK(ws->close_code() == 1001);  // going away
  CHECK(ws->close_reason() == "server shutting down");
  ts.server().stop();
  CHECK_THROWS(test::http_request("127.0.0.1", ts.port(), "GET", "/api/v1/health", {}, {},
                                  std::chrono::milliseconds(2000)));
}

TEST_CASE("ClosingTheLogClosesStreams", "[api][stream]") {
  TestServer ts;
  auto ws = ts.stream("");
  ts.log().close();
  auto n = ws->read_until_close(std::chrono::seconds(10));
  REQUIRE(n.has_value());
  CHECK(ws->close_reason() == "server shutting down");
  ts.require_healthy();
}

TEST_CASE("FullLogQueueGives503WithRetryAfterAndNothingIsLost", "[api][backpressure]") {
  LogOptions lo;
  lo.queue_capacity = 10;
  lo.max_group_events = 10;
  TestServer ts({}, lo);
  // Another connection holds the write lock: the writer stalls (up to its 5 s busy timeout) on
  // the one group it has taken, so at most 10 events sit in the writer and 10 in the queue.
  sqlite3* other = nullptr;
  REQUIRE(sqlite3_open((ts.dir().file("log.db")).c_str(), &other) == SQLITE_OK);
  REQUIRE(sqlite3_exec(other, "BEGIN IMMEDIATE", nullptr, nullptr, nullptr) == SQLITE_OK);

  auto batch = [](int from) {
    json b = json::array();
    for (int i = from; i < from + 10; ++i) b.push_back(sample_json(i));
    return b.dump();
  };
  std::vector<std::future<HttpResponse>> posts;
  for (int t = 0; t < 3; ++t) {
    posts.push_back(std::async(std::launch::async, [&, t] {
      return test::http_request("127.0.0.1", ts.port(), "POST", "/api/v1/events", batch(t * 10));
    }));
  }
  // Three batches of 10 cannot all fit: some POST is answered 503 while the writer is stalled.
  std::vector<HttpResponse> answered(3);
  std::vector<bool> done(3, false);
  bool saw_busy = false;
  for (int spin = 0; spin < 400 && !saw_busy; ++spin) {
    for (int t = 0; t < 3; ++t) {
      if (done[t] || posts[t].wait_for(std::chrono::milliseconds(10)) != std::future_status::ready)
        continue;
      answered[t] = posts[t].get();
      done[t] = true;
      saw_busy = saw_busy || answered[t].status == 503;
    }
  }
  sqlite3_exec(other, "ROLLBACK", nullptr, nullptr, nullptr);
  sqlite3_close(other);
  REQUIRE(saw_busy);
  for (int t = 0; t < 3; ++t)
    if (!done[t]) answered[t] = posts[t].get();

  size_t accepted = 0;
  for (const auto& r : answered) {
    if (r.status == 503) {
      CHECK(r.header("Retry-After") == "1");
      CHECK(json::parse(r.body)["error"]["code"] == "busy");
    } else {
      CHECK(r.status == 201);
      ++accepted;
    }
  }
  CHECK(accepted >= 1);
  // Exactly the accepted batches are in the log.
  CHECK(ts.log().last_seq() == static_cast<std::int64_t>(accepted * 10));
  ts.require_healthy();
}
